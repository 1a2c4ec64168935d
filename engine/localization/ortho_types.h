// Inputs and result of orthophoto registration (OrthoRegistrar): the keyframe's camera model,
// the prior that bounds the search, object detections (for the vehicle keypoint filter and
// object geolocation), and the registration with the camera pose, its covariance and timings.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "common/geometry/rigid3.h"
#include "common/image/camera_model.h"

namespace geoloc {

// Where the keyframe is believed to be, in the map's ENU frame.
struct OrthoPrior {
  Eigen::Vector3d position_in_enu = Eigen::Vector3d::Zero();  // camera; z used if height_known
  double horizontal_sigma_m = 30;  // 1-sigma; the search radius is a multiple of it
  bool height_known = false;       // position_in_enu.z() is the camera's ENU up
  double vertical_sigma_m = 0;     // 1-sigma of that height; 0 = not given (2x horizontal)
  std::optional<double> agl_m;     // camera height above ground (rangefinder), preferred
  std::optional<Eigen::Quaterniond> enu_from_cam;  // attitude prior (camera axes in ENU)
  double attitude_sigma_deg = 5;   // 1-sigma of the tilt (roll / pitch of the optical axis)
  double yaw_sigma_deg = 0;        // 1-sigma of the heading; 0 = attitude_sigma_deg; >= 180 =
                                   // heading unknown (consumer gimbal yaw can be 180 deg off)

  absl::Status Validate() const;
};

enum class OrthoStatus {
  kOk = 0,
  kNoCoverage,      // no ortho tile near the prior
  kTooFewFeatures,  // keyframe or map side has too few features
  kTooFewMatches,   // ratio / mutual test left too few pairs
  kModelFailed,     // RANSAC found no model
  kTooFewInliers,
  kLowInlierRatio,
  kIllConditioned,      // homography degenerate, flips, or implies an impossible footprint
  kLowEdgeCorrelation,  // warped keyframe's edges do not match the ortho's (seed 003 guard)
  kPoseFailed,          // PnP on the ground points failed or put the camera below ground
};
const char* OrthoStatusName(OrthoStatus status);

// Wall time of each stage, milliseconds.
struct OrthoTimings {
  double decode_ms = 0;    // JPEG decode (RegisterJpeg only)
  double map_ms = 0;       // tile / DEM lookup, cache, reference feature gathering
  double features_ms = 0;  // keyframe features (all scale hypotheses)
  double matching_ms = 0;
  double model_ms = 0;   // robust homography / affine
  double verify_ms = 0;  // conditioning + edge correlation
  double pose_ms = 0;    // PnP + covariance
  double total_ms = 0;
};

struct OrthoRegistration {
  bool success = false;
  OrthoStatus status = OrthoStatus::kNoCoverage;
  std::string reason;    // human-readable, also on success (summary)
  // Every hypothesis tried before the answer (view kind, working resolution, why it failed),
  // in order: what a user reads to see why a frame was refused.
  std::vector<std::string> attempts;
  Rigid3d enu_from_cam;  // camera pose in the map's ENU frame
  // Covariance of [east, north, up, rot_east, rot_north, rot_up] (metres, radians; rotation
  // as a small left perturbation of enu_from_cam in ENU): the full 6-DoF inverse of the PnP
  // information (inliers + attitude prior, so the tilt-position coupling is in it), inflated by
  // the reduced chi-square, plus the ortho's own error on the horizontal position.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e6;
  int matches = 0;       // after ratio + mutual tests
  int inliers = 0;       // of the robust model
  int pose_inliers = 0;  // kept by the PnP refinement
  double inlier_ratio = 0;
  // log10 of the inlier set's number of false alarms (registration_checks.h LogNfa): about how
  // many inlier sets this good a wrong place would give by chance; more negative = stronger.
  double log_nfa = 0;
  double working_gsd_m = 0;        // ground resolution the keyframe was matched at
  bool ortho_upsampled = false;    // map features from the ortho rendered finer than stored
  double edge_correlation = 0;     // normalized edge correlation, [-1, 1]
  double reprojection_rms_px = 0;  // of the PnP inliers
  int refined_points = 0;          // sub-pixel refined correspondences the pose used (0: none)
  // Raised surface (options raised_surface_*): how far the inliers were lifted above the DEM
  // because the PnP camera sat that far below the prior height (roofs on a terrain-only DEM,
  // or a DEM on another vertical datum); 0 when not lifted. The height is then the prior's.
  double surface_lift_m = 0;
  // Undistorted full-resolution pixel (u, v, 1) -> ground (east, north, 1), ENU metres.
  cv::Matx33d ground_from_image = cv::Matx33d::eye();
  double ground_up_m = 0;     // ENU up of the ground under the footprint centre
  double keyframe_gsd_m = 0;  // metres per keyframe pixel at the image centre
  double ortho_gsd_m = 0;
  double search_radius_m = 0;
  int tiles_used = 0;
  int reference_features = 0;
  // PnP inliers: raw keyframe pixels and their ENU ground points (for fusion or debugging).
  std::vector<cv::Point2d> inlier_pixels;
  std::vector<Eigen::Vector3d> inlier_points_enu;
  OrthoTimings timings;
};

}  // namespace geoloc
