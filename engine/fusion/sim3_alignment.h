// Similarity alignment of a VO segment to ENU from point correspondences: weighted Umeyama
// (closed form, reflection-safe), and a RANSAC wrapper that rejects gross outliers and resolves
// the roll about the track when the fixes are collinear (from fix orientations or IMU gravity).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

// Weighted Umeyama (1991): the Sim3 `dst_from_src` minimising sum w_i |dst_i - (s R src_i + t)|^2.
// INVALID_ARGUMENT for size mismatch or < 3 points, FAILED_PRECONDITION when the source points
// are all (nearly) the same point.
absl::StatusOr<Sim3d> UmeyamaAlignment(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const std::vector<double>& weights = {});

struct AlignmentCorrespondence {
  Eigen::Vector3d point_in_vo = Eigen::Vector3d::Zero();   // camera centre, VO units
  Eigen::Vector3d point_in_enu = Eigen::Vector3d::Zero();  // measured centre, m
  double sigma_m = 1;                                      // horizontal 1-sigma of the fix
  // enu_from_vo rotation implied by a measured orientation (enu_from_cam * cam_from_vo).
  std::optional<Eigen::Quaterniond> enu_from_vo_rotation;
};

struct RobustAlignmentOptions {
  int max_iterations = 300;
  double inlier_threshold_m = 10;  // residual after alignment; max(threshold, 3 sigma_i)
  int min_inliers = 3;
  double min_spread_m = 10;         // RMS distance of the inlier fixes from their centroid
  double min_lateral_spread_m = 4;  // RMS distance from their best line; below: collinear
  // Collinear without orientations or gravity: succeed with an arbitrary roll about the track
  // (result.roll_unobserved) instead of FAILED_PRECONDITION; the positions are determined.
  bool allow_unobserved_roll = false;
  uint64_t seed = 1;
};

struct RobustAlignmentResult {
  Sim3d enu_from_vo;
  std::vector<bool> inliers;
  int num_inliers = 0;
  double rms_m = 0;        // RMS residual of the inliers
  bool collinear = false;  // roll about the track came from orientations / gravity
  bool roll_unobserved = false;  // collinear and nothing fixed the roll (allow_unobserved_roll)
};

// RANSAC over triples + Umeyama refit on the consensus set. `down_in_vo` are gravity directions
// expressed in the VO frame (from IMU attitude), used only when the inliers are collinear and
// none carries an orientation. FAILED_PRECONDITION when there are too few inliers, too little
// spread, or collinear fixes without any rotation information (a normal "not yet" answer).
absl::StatusOr<RobustAlignmentResult> RobustSim3Alignment(
    const std::vector<AlignmentCorrespondence>& correspondences,
    const std::vector<Eigen::Vector3d>& down_in_vo, const RobustAlignmentOptions& options);

// Chordal L2 mean of unit quaternions (sign-consistent); identity for an empty input.
Eigen::Quaterniond MeanRotation(const std::vector<Eigen::Quaterniond>& rotations);

}  // namespace geoloc
