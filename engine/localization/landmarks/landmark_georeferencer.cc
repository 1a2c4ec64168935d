// Frame georeferencing through a landmark (engine/localization/landmarks/landmark_georeferencer.h).
#include "engine/localization/landmarks/landmark_georeferencer.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace geoloc {

absl::Status LandmarkGeoreferenceOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(fit.Validate());
  if (!(gsd_floor_factor >= 0)) return absl::InvalidArgumentError("gsd_floor_factor >= 0");
  return absl::OkStatus();
}

Eigen::Vector3d FrameGeoreference::EnuAt(double u, double v) const {
  const Eigen::Vector2d en = enu_from_query.Map({u, v});
  return {en.x(), en.y(), ground_up_m};
}

GeodeticPoint FrameGeoreference::GeodeticAt(double u, double v, const LocalFrame& frame) const {
  return frame.ToGeodetic(EnuAt(u, v));
}

Eigen::Matrix2d FrameGeoreference::CovarianceAt(double u, double v) const {
  const double gcp = sigma_m * sigma_m * std::max(enu_from_query.Leverage({u, v}), 0.0);
  const double reg = registration_sigma_m * registration_sigma_m *
                     std::max(registration.Leverage({u, v}), 0.0);
  const double var = std::max(gcp + reg, floor_sigma_m * floor_sigma_m);
  return Eigen::Matrix2d::Identity() * var;
}

absl::StatusOr<FrameGeoreference> GeoreferenceFrame(const LandmarkMatch& match,
                                                    const LandmarkTemplate& landmark,
                                                    const cv::Size& query_size,
                                                    const LandmarkGeoreferenceOptions& options,
                                                    const CameraModel* camera,
                                                    const Terrain* terrain) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  if (!match.recognized()) {
    return absl::InvalidArgumentError(
        absl::StrCat("landmark '", landmark.name, "' was not recognized: ", match.reason));
  }
  FrameGeoreference g;
  g.ground_up_m = landmark.ground_up_m;
  g.template_gsd_m = landmark.gsd_m;
  // Seed eq. 2: the GCPs through the recognized transform K into the query.
  std::vector<Eigen::Vector2d> query_px, en;
  for (size_t i = 0; i < landmark.gcp_px.size(); ++i) {
    query_px.push_back((match.query_from_template * landmark.gcp_px[i].homogeneous()).hnormalized());
    en.push_back(landmark.gcp_enu[i].head<2>());
  }
  absl::StatusOr<GcpFit> fit = FitGcps(query_px, en, options.fit);
  if (!fit.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "landmark '", landmark.name, "': GCPs in the query: ", fit.status().message()));
  }
  g.enu_from_query = *std::move(fit);
  // Registration uncertainty: the inliers' query -> template affine and its residual, in m.
  absl::StatusOr<GcpFit> reg = FitGcps(match.query_px, match.template_px, GcpFitOptions());
  if (reg.ok()) {
    g.registration = *std::move(reg);
    g.registration_sigma_m = g.registration.sigma * landmark.gsd_m;
  }
  // GCP residual sigma: the template's own fit (a perfect affine of the query otherwise).
  g.sigma_m = std::max(landmark.enu_from_px.sigma, g.enu_from_query.sigma);
  g.floor_sigma_m = options.gsd_floor_factor * landmark.gsd_m;
  const double w = query_size.width - 1.0, h = query_size.height - 1.0;
  const Eigen::Vector2d corners[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  for (int i = 0; i < 4; ++i) g.corners_enu[i] = g.enu_from_query.Map(corners[i]);
  g.centre_enu = g.enu_from_query.Map({w / 2, h / 2});
  g.centre_covariance = g.CovarianceAt(w / 2, h / 2);
  if (camera != nullptr) {
    std::vector<cv::Point2d> pixels;
    std::vector<Eigen::Vector3d> points;
    for (size_t i = 0; i < match.query_px.size(); ++i) {
      pixels.emplace_back(match.query_px[i].x(), match.query_px[i].y());
      const Eigen::Vector2d p = landmark.enu_from_px.Map(match.template_px[i]);
      const std::optional<double> up =
          terrain != nullptr ? terrain->UpAt(p.x(), p.y()) : std::nullopt;
      points.emplace_back(p.x(), p.y(), up.value_or(landmark.ground_up_m));
    }
    absl::StatusOr<GroundPose> pose = EstimateGroundPose(pixels, points, *camera, options.pose);
    if (pose.ok()) g.pose = *std::move(pose);
  }
  return g;
}

}  // namespace geoloc
