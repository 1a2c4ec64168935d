// The plain baseline of issue 9, the yardstick every engine figure is a ratio against: OpenCV
// SIFT on the photo downscaled to the working resolution, SIFT on the ortho crop around the
// prior resampled (upsampled) to the same resolution, Lowe ratio 0.75, RANSAC homography,
// accepted at >= 10 inliers. Deliberately nothing more (no undistortion, no attitude, no
// verification), so it stays the simple script a new user would write.
#pragma once

#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/map/reference_store.h"

namespace geoloc {

struct BaselineOptions {
  double working_gsd_m = 0.125;  // target metres per pixel for both images ...
  double max_ortho_upsample = 4;  // ... but never finer than ortho GSD / this
  double ratio = 0.75;
  double ransac_px = 3.0;
  int min_inliers = 10;
  int max_photo_px = 2000;  // photo side cap at working resolution (SIFT cost)
};

struct BaselineResult {
  bool success = false;
  std::string reason;
  int matches = 0, inliers = 0;
  double working_gsd_m = 0;
  Eigen::Vector2d centre_ground_enu = Eigen::Vector2d::Zero();  // image centre on the ground
  double total_ms = 0;
};

// `photo_gsd_m`: metres per photo pixel at its centre (from the prior's height above ground);
// `search_radius_m`: crop half-side beyond the footprint radius. Errors only for store
// failures or a bad image; "not registered" is success == false with the reason.
absl::StatusOr<BaselineResult> RegisterSiftBaseline(ReferenceStore* store,
                                                    const LocalFrame& frame, const cv::Mat& photo,
                                                    const Eigen::Vector2d& prior_enu,
                                                    double photo_gsd_m, double search_radius_m,
                                                    const BaselineOptions& options);

}  // namespace geoloc
