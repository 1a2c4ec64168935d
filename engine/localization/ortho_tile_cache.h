// The registrar's view of the map store: ortho tiles (decoded grey image, affine georeference,
// features with ENU positions and matchable descriptors) and DEM tiles near a query box, loaded
// on demand through the footprint R*Tree and kept in a small thread-safe LRU cache.
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/feature_extractor.h"
#include "engine/localization/terrain.h"
#include "common/map/reference_store.h"

namespace geoloc {

struct OrthoTileData {
  int64_t id = 0;
  std::string name;
  EnuBox footprint;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();  // of the footprint, ENU
  double gsd_m = 0;
  cv::Mat gray;  // CV_8UC1 tile image
  // Affine (east, north) from OpenCV pixel coordinates (pixel centres at integers).
  Eigen::Matrix<double, 2, 3> enu_from_pixel = Eigen::Matrix<double, 2, 3>::Zero();
  std::vector<Eigen::Vector2d> keypoints_enu;  // strongest first
  cv::Mat descriptors;                         // matchable rows (MatchableDescriptors)
  bool features_from_store = false;            // false: extracted from the image here
  size_t bytes() const;
};

struct OrthoTileCacheOptions {
  FeatureOptions tile_features;  // detector key for stored features; extraction fallback
  bool root_sift = true;
  int capacity_tiles = 128;  // 0 = no caching
  // And at most this many bytes of decoded tiles (OrthoTileData::bytes): the least recently
  // used go first, so server memory stays bounded whatever the tiles' size. 0 = no byte cap.
  size_t capacity_bytes = size_t{1} << 30;
};

class OrthoTileCache {
 public:
  OrthoTileCache(ReferenceStore* store, const LocalFrame& frame, OrthoTileCacheOptions options)
      : store_(store), frame_(frame), options_(std::move(options)) {}

  // Tiles whose footprint intersects `box`, nearest centre to `near` first, at most max_tiles.
  // Store errors pass through; a tile that cannot be decoded is DATA_LOSS naming it.
  absl::StatusOr<std::vector<std::shared_ptr<const OrthoTileData>>> Tiles(
      const EnuBox& box, const Eigen::Vector2d& near, int max_tiles) const;
  // DEM tiles intersecting `box` (at most 64).
  absl::StatusOr<std::vector<std::shared_ptr<const DemRaster>>> Dems(const EnuBox& box) const;

  uint64_t hits() const;
  uint64_t misses() const;
  size_t cached_tiles() const;
  size_t cached_bytes() const;  // sum of the cached tiles' bytes()

 private:
  absl::StatusOr<std::shared_ptr<const OrthoTileData>> LoadTile(int64_t id) const;

  ReferenceStore* store_;
  LocalFrame frame_;
  OrthoTileCacheOptions options_;
  mutable std::mutex mutex_;
  mutable std::list<int64_t> lru_;  // most recent first
  mutable std::unordered_map<
      int64_t, std::pair<std::shared_ptr<const OrthoTileData>, std::list<int64_t>::iterator>>
      tiles_;
  mutable std::unordered_map<int64_t, std::shared_ptr<const DemRaster>> dems_;
  mutable uint64_t hits_ = 0, misses_ = 0;
  mutable size_t bytes_ = 0;  // of the tiles in tiles_
};

}  // namespace geoloc

namespace geoloc {

// A north-up grid in the map's ENU frame: OpenCV pixel (x, y) has its centre at
// east = min_east_m + (x + 0.5) * gsd_m, north = max_north_m - (y + 0.5) * gsd_m.
struct EnuGrid {
  double min_east_m = 0, max_north_m = 0, gsd_m = 1;
  int width = 0, height = 0;
  // 3x3 affine (x, y, 1) -> (east, north, 1) and its inverse.
  cv::Matx33d EnuFromPixel() const;
  cv::Matx33d PixelFromEnu() const;
};

// The grey orthophoto over `grid` from `tiles` (first tile wins where they overlap) and the mask
// of covered pixels (255).
void RenderOrtho(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                 const EnuGrid& grid, cv::Mat* gray, cv::Mat* mask);

}  // namespace geoloc
