// Georeferencing of a query frame through a recognized landmark (seed 003 sec. 2.2-2.3): the
// template's GCPs are carried into the query by the recognized transform, the query's pixel ->
// ENU affine (or homography) is fitted from them with conditioning checks, and the frame's
// corners, any pixel's ENU / WGS84 position, the UAV position (nadir: the image centre) and,
// with intrinsics and a ground height, a 6-DoF pose by PnP are derived, each with a covariance.
#pragma once

#include <array>
#include <optional>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/camera_model.h"
#include "engine/localization/ground_pose.h"
#include "engine/localization/terrain.h"
#include "engine/localization/landmarks/gcp_fit.h"
#include "engine/localization/landmarks/landmark_recognizer.h"
#include "engine/localization/landmarks/landmark_template.h"

namespace geoloc {

struct LandmarkGeoreferenceOptions {
  GcpFitOptions fit;                // query pixel -> ENU (affine, or homography)
  double gsd_floor_factor = 0.5;    // sigma floor = factor * template GSD (metres)
  GroundPoseOptions pose;           // PnP on the inliers (when a camera is given)

  absl::Status Validate() const;
};

struct FrameGeoreference {
  GcpFit enu_from_query;                    // query pixel (centres at integers) -> east, north
  double ground_up_m = 0;                   // ENU up of the ground the GCPs lie on
  std::array<Eigen::Vector2d, 4> corners_enu;  // (0,0), (w-1,0), (w-1,h-1), (0,h-1)
  Eigen::Vector2d centre_enu = Eigen::Vector2d::Zero();  // UAV position for a nadir frame
  Eigen::Matrix2d centre_covariance = Eigen::Matrix2d::Zero();  // m^2, east/north
  double sigma_m = 0;                       // per-axis sigma used (residuals, floored)
  std::optional<GroundPose> pose;           // 6-DoF, when a camera was given and PnP held

  // ENU (east, north, ground up) of query pixel (u, v).
  Eigen::Vector3d EnuAt(double u, double v) const;
  // WGS84 of query pixel (u, v) on the ground.
  GeodeticPoint GeodeticAt(double u, double v, const LocalFrame& frame) const;
  // 2x2 covariance (m^2) of pixel (u, v)'s ground position: residual sigma^2 times leverage
  // (growing away from the landmark), plus the registration's, floored at sigma_floor^2.
  Eigen::Matrix2d CovarianceAt(double u, double v) const;

  double registration_sigma_m = 0;  // inlier transfer RMS in metres
  double floor_sigma_m = 0;
  GcpFit registration;              // query pixel -> template pixel, from the inliers
  double template_gsd_m = 0;
};

// Georeferences a query of `query_size` through `match` (recognized) of `landmark`. With
// `camera` (intrinsics of the query) the pose is also estimated by PnP on the inliers' ground
// points (east/north from the template's fit, up from `terrain` (a DEM) where given and known,
// else the GCPs' mean). INVALID_ARGUMENT when the match is not recognized or the GCP fit in
// the query is refused (collinear, ill-conditioned).
absl::StatusOr<FrameGeoreference> GeoreferenceFrame(const LandmarkMatch& match,
                                                    const LandmarkTemplate& landmark,
                                                    const cv::Size& query_size,
                                                    const LandmarkGeoreferenceOptions& options,
                                                    const CameraModel* camera = nullptr,
                                                    const Terrain* terrain = nullptr);

}  // namespace geoloc
