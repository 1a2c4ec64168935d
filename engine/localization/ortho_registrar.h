// OrthoRegistrar: registers a drone keyframe to the georectified orthophoto mosaic around its
// prior (seed 001 OML, seed 003 nadir georeferencing) and returns the absolute camera pose in
// the map's ENU frame. Pipeline: search region from the prior sigma -> nearby tiles (R*Tree,
// LRU cache) -> keyframe resampled to the ortho's ground resolution (altitude known) or a
// small scale search -> features, ratio + mutual matching -> USAC homography / affine ->
// verification (inliers, ratio, conditioning, edge correlation) -> PnP on DEM / flat ground.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "engine/localization/ortho_registrar_options.h"
#include "engine/localization/ortho_tile_cache.h"
#include "engine/localization/rendered_reference_cache.h"
#include "engine/localization/ortho_types.h"
#include "engine/localization/terrain.h"
#include "common/map/reference_store.h"

namespace geoloc {

class OrthoRegistrar {
 public:
  // INVALID_ARGUMENT when the options do not validate. `db` must outlive the registrar.
  static absl::StatusOr<std::unique_ptr<OrthoRegistrar>> Create(
      ReferenceStore* store, const LocalFrame& frame, const OrthoRegistrarOptions& options);

  // Registers an 8-bit grey or BGR image of the camera's size. "Could not localize" is an OK
  // status with success == false and the reason; errors are INVALID_ARGUMENT (bad image,
  // camera or prior) or store failures. Thread-safe (concurrent calls share only the cache).
  absl::StatusOr<OrthoRegistration> Register(const cv::Mat& image, const CameraModel& camera,
                                             const OrthoPrior& prior,
                                             const std::vector<DetectionBox>& detections) const;
  // As Register, decoding JPEG (or PNG) bytes first (timings.decode_ms). INVALID_ARGUMENT when
  // the bytes do not decode.
  absl::StatusOr<OrthoRegistration> RegisterEncoded(
      const std::string& bytes, const CameraModel& camera, const OrthoPrior& prior,
      const std::vector<DetectionBox>& detections) const;

  // Terrain within `radius_m` of (east, north): the map's DEM tiles there, else flat ground at
  // `fallback_up_m` (e.g. a registration's ground_up_m). For object ground points and the ODL
  // baseline. Store errors pass through.
  absl::StatusOr<std::shared_ptr<const Terrain>> TerrainAround(const Eigen::Vector2d& east_north,
                                                               double radius_m,
                                                               double fallback_up_m) const;

  const OrthoRegistrarOptions& options() const { return options_; }
  const OrthoTileCache& cache() const { return cache_; }
  const RenderedReferenceCache& rendered_cache() const { return rendered_; }

 private:
  OrthoRegistrar(ReferenceStore* store, const LocalFrame& frame, const OrthoRegistrarOptions& options);

  ReferenceStore* store_;
  LocalFrame frame_;
  OrthoRegistrarOptions options_;
  OrthoTileCache cache_;
  RenderedReferenceCache rendered_;  // upsampled-ortho features by cell (after cache_)
};

}  // namespace geoloc
