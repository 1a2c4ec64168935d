// Plane alignment (seed 002 sec. 2.5, eq. 15-20): a seeded RANSAC plane on the VO map points
// around the origin marker, and the rotation U = F^-1 G F taking the marker's normal A onto
// the plane normal B, applied on the left of the marker's rotation, so the rotation error of a
// single PnP does not tilt the axes of the local frame.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

struct PlaneFitOptions {
  double inlier_threshold = 0.02;  // point-to-plane distance, frame units
  int iterations = 300;
  uint64_t seed = 1;
  int min_inliers = 10;

  // INVALID_ARGUMENT for a non-positive threshold, iterations < 1 or min_inliers < 3.
  absl::Status Validate() const;
};

struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit; normal . x + offset = 0
  double offset = 0;
  std::vector<int> inliers;  // indices into the input
  double rms = 0;            // inlier point-to-plane RMS, frame units
};

// RANSAC over point triples (MSAC score), then a least-squares refit of the inliers.
// INVALID_ARGUMENT for bad options or non-finite points; FAILED_PRECONDITION when fewer than
// min_inliers support the best plane.
absl::StatusOr<Plane> FitPlaneRansac(const std::vector<Eigen::Vector3d>& points,
                                     const PlaneFitOptions& options = {});

// The seed's U (eq. 15-20): the rotation about A x B taking unit vector A onto unit vector B.
// Identity when A and B are (nearly) equal; for opposite vectors a half turn about an axis
// orthogonal to A.
Eigen::Matrix3d NormalAlignmentRotation(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

struct PlaneAlignmentOptions {
  double radius = 1.0;  // map points within this distance of the marker centre (frame units)
  PlaneFitOptions plane;
  // Refuse (FAILED_PRECONDITION) a correction larger than this (a wrong plane, e.g. a wall).
  double max_correction_deg = 30;

  absl::Status Validate() const;
};

struct PlaneAlignment {
  Rigid3d frame_from_marker;     // corrected: rotation U * R, same centre
  Plane plane;                   // of the local points (normal towards the marker's z)
  Eigen::Matrix3d u = Eigen::Matrix3d::Identity();
  double correction_deg = 0;     // angle between the marker normal and the plane normal
  int local_points = 0;          // points within radius
};

// Aligns the marker's z axis (frame_from_marker's rotation applied to +z) with the plane of the
// map points within options.radius of its centre. Errors: those of FitPlaneRansac, and
// FAILED_PRECONDITION when the correction exceeds max_correction_deg.
absl::StatusOr<PlaneAlignment> AlignMarkerToPlane(const Rigid3d& frame_from_marker,
                                                  const std::vector<Eigen::Vector3d>& map_points,
                                                  const PlaneAlignmentOptions& options = {});

}  // namespace geoloc
