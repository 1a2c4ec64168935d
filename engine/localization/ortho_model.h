// Pieces of ortho registration: gathering the map-side features of the search region without
// tile-overlap duplicates, the seeded robust fit (USAC presets as in OpenCV's own flags, or
// classic RANSAC) of a homography or affine model, and the edge-correlation verification.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/image/feature_extractor.h"
#include "engine/localization/keyframe_view.h"
#include "engine/localization/ortho_registrar_options.h"
#include "engine/localization/ortho_tile_cache.h"
#include "common/map/reference_store.h"

namespace geoloc {

struct ReferenceSet {
  std::vector<Eigen::Vector2d> enu;  // feature positions, ENU metres
  cv::Mat descriptors;               // matchable rows
};

// Features of `tiles` inside `box`, each kept only by the tile with the nearest footprint centre
// among those containing it (overlapping tiles would otherwise duplicate features and defeat
// the ratio test); the strongest of each tile first when more than `max_features`.
ReferenceSet GatherReference(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                             const EnuBox& box, int max_features);

// Features extracted from the orthophoto of `tiles` rendered over `grid` (typically finer than
// the tiles: upsampled so a detailed keyframe is not shrunk to a coarse ortho), at most
// `features.max_features`, positions in ENU, matchable descriptors. Pixels near the coverage
// border are masked (no features on the rim). Extraction errors pass through.
absl::StatusOr<ReferenceSet> RenderedReference(
    const std::vector<std::shared_ptr<const OrthoTileData>>& tiles, const EnuGrid& grid,
    const FeatureOptions& features, bool root_sift);

// OpenCV USAC parameters as OpenCV's own flag presets set them (usac/ransac_solvers.cpp) for
// `usac_method` (cv::USAC_MAGSAC, ACCURATE, FAST, PROSAC, else DEFAULT), seeded, single-threaded.
cv::UsacParams UsacPreset(int usac_method, double threshold_px, double confidence,
                          int max_iterations, uint32_t seed, bool homography);

// Robust model from `from` to `to` (3x3, affine models with a last row 0 0 1; empty on
// failure) and the inlier mask, seeded with options.rng_seed. May throw cv::Exception.
cv::Mat FitModel(const std::vector<cv::Point2f>& from, const std::vector<cv::Point2f>& to,
                 const OrthoRegistrarOptions& options, std::vector<uchar>* mask);

// Normalized edge correlation (seed 003's guard) of the keyframe view warped by
// `enu_from_model` (view pixels taken as model pixels) and the orthophoto of `tiles` under the
// footprint of ground_from_image (clipped to `box`), at the ortho's GSD (coarser for large
// footprints, at most 768 px a side); 0 when the footprint misses the box.
double ViewEdgeCorrelation(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                           const EnuBox& box, double ortho_gsd, const cv::Matx33d& enu_from_model,
                           const cv::Matx33d& ground_from_image, const CameraModel& camera,
                           const KeyframeView& view);

}  // namespace geoloc
