// Seed 000 section 4.1: the pose of a recognized street view in the VO frame. The keyframe's
// VO map points (point_in_vo + its pixel in the keyframe) are associated with the verified
// keyframe <-> street-view correspondences of the place recognizer (nearest observation within
// association_radius_px of the keyframe pixel, one map point per correspondence and vice
// versa); PnP-RANSAC of the map points against the street-view pixels gives vo_from_sv in VO
// units. The street view's known geodetic pose then anchors the VO frame (rotation, and with
// two or more such street views, the scale: seed 000 section 4.2).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"

namespace geoloc::streetview {

struct MapPointObservation {
  uint64_t point_id = 0;
  Eigen::Vector3d point_in_vo;
  cv::Point2f pixel;  // in the keyframe
};

struct StreetViewPnpOptions {
  double association_radius_px = 2.0;
  double reprojection_px = 3.0;  // PnP-RANSAC threshold in the street view
  int iterations = 500;
  double confidence = 0.999;
  int min_inliers = 8;
  uint32_t seed = 0;             // USAC's random state (results reproducible)
  // LocateStreetViewInVoInterpolated: the interpolation_neighbours nearest map points within
  // this radius of a keyframe pixel give its depth (at least interpolation_min_points, their
  // inverse depth fitted by a plane, the fit within interpolation_max_residual relative).
  double interpolation_radius_px = 100;
  int interpolation_min_points = 4;
  int interpolation_neighbours = 6;
  double interpolation_max_residual = 0.03;
  absl::Status Validate() const;
};

struct StreetViewPnp {
  Rigid3d vo_from_sv;           // street-view (or keyframe) camera in the VO frame (VO units)
  int associated = 0;           // correspondences with a map point
  int inliers = 0;
  double rms_px = 0;            // reprojection RMS of the inliers in the street view
};

// `keyframe_px` / `street_view_px`: the verified correspondences (same length); `K_sv`: the
// street view's intrinsics (undistorted pixels). NOT_FOUND when fewer than min_inliers map
// points associate or survive RANSAC; INVALID_ARGUMENT for inconsistent input.
absl::StatusOr<StreetViewPnp> LocateStreetViewInVo(
    const std::vector<cv::Point2f>& keyframe_px, const std::vector<cv::Point2f>& street_view_px,
    const std::vector<MapPointObservation>& map_points, const cv::Matx33d& K_sv,
    const StreetViewPnpOptions& options);

// The keyframe's own pose in the VO frame from its map points (point_in_vo against `pixel`,
// undistorted pixels of intrinsics K): seeded PnP-RANSAC (USAC) + LM refinement, threshold
// options.reprojection_px. NOT_FOUND under options.min_inliers.
absl::StatusOr<StreetViewPnp> LocateKeyframeInVo(const std::vector<MapPointObservation>& map_points,
                                                 const cv::Matx33d& K,
                                                 const StreetViewPnpOptions& options);

// As LocateStreetViewInVo, for map points sparser than the recognizer's keypoints (a VO's
// corners are rarely the SIFT keypoints): each correspondence's keyframe pixel gets a depth
// from the map points around it (inverse depth is affine in the normalized image coordinates on
// a plane: fitted to the neighbours in the keyframe's camera, `vo_from_kf` from
// LocateKeyframeInVo; rejected at a depth edge, where the fit's residual is large), then the
// 3-D point in VO on that ray. All pixels undistorted: keyframe pixels of K_kf, street-view
// pixels of K_sv. `associated` counts the correspondences that got a point.
absl::StatusOr<StreetViewPnp> LocateStreetViewInVoInterpolated(
    const std::vector<cv::Point2f>& keyframe_px, const std::vector<cv::Point2f>& street_view_px,
    const std::vector<MapPointObservation>& map_points, const cv::Matx33d& K_kf,
    const Rigid3d& vo_from_kf, const cv::Matx33d& K_sv, const StreetViewPnpOptions& options);

}  // namespace geoloc::streetview
