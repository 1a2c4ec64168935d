// Sub-pixel refinement of a registration's correspondences (issue 9 item 5): where each inlier
// keyframe point's ground content lies in the orthophoto, found by dense local alignment
// instead of the two feature detectors' keypoint positions. The keyframe view is warped into a
// north-up ENU crop by the fitted model; around each inlier, a patch of its gradient magnitude
// is matched (normalised cross-correlation, sub-pixel by a parabola through the peak) against
// the ortho's gradient magnitude within a few pixels. The ortho position so found is exact for
// the ortho's own planimetry (the warp and the ortho share the model), so relief does not bias
// it the way transferring points through the homography would.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "engine/localization/keyframe_view.h"
#include "engine/localization/ortho_tile_cache.h"

namespace geoloc {

struct PointRefinementOptions {
  int patch_radius_px = 8;  // template half side, crop pixels
  int search_px = 3;        // half width of the shift search, crop pixels
  double min_zncc = 0.6;    // peak normalised cross-correlation a refined point needs
  // Weakest / strongest curvature of the correlation peak: below it the peak is a ridge (an
  // edge, whose position along itself is undetermined) and the point is left alone.
  double min_curvature_ratio = 0.05;
  int max_crop_px = 2048;   // crop side cap (the crop's GSD grows beyond)
  absl::Status Validate() const;
};

struct RefinedPoints {
  std::vector<Eigen::Vector2d> enu;  // per input point: refined ENU, else the input's
  std::vector<bool> refined;         // per input point
  int refined_count = 0;
  double median_shift_m = 0;         // median |refined - input| over the refined points
  double crop_gsd_m = 0;
};

// `view_px`: inlier points in view pixels; `ortho_enu`: their matched ortho positions (ENU);
// `enu_from_view`: the model (view pixels -> ENU on the ortho). The crop is rendered at
// max(view.gsd_m, crop extent / max_crop_px) over the view's footprint clipped to `box`.
RefinedPoints RefineOrthoPositions(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                                   const EnuBox& box, const KeyframeView& view,
                                   const cv::Matx33d& enu_from_view,
                                   const std::vector<cv::Point2f>& view_px,
                                   const std::vector<Eigen::Vector2d>& ortho_enu,
                                   const PointRefinementOptions& options);

}  // namespace geoloc
