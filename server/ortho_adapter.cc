// Conversions for the ortho registrar.
#include "server/ortho_adapter.h"

#include <algorithm>
#include <cmath>

#include "server/pose_convert.h"

namespace geoloc {

CameraModel ToCameraModel(const v1::CameraIntrinsics& c) {
  CameraModel model;
  model.K = cv::Matx33d(c.fx_px(), 0, c.cx_px(), 0, c.fy_px(), c.cy_px(), 0, 0, 1);
  if (c.distortion_size() > 0) {
    model.dist = cv::Mat(1, c.distortion_size(), CV_64F);
    for (int i = 0; i < c.distortion_size(); ++i) model.dist.at<double>(0, i) = c.distortion(i);
  }
  model.width = static_cast<int>(c.width_px());
  model.height = static_cast<int>(c.height_px());
  return model;
}

std::vector<DetectionBox> ToDetectionBoxes(const v1::Keyframe& k) {
  std::vector<DetectionBox> boxes;
  boxes.reserve(k.detections_size());
  for (const auto& d : k.detections()) {
    boxes.push_back(DetectionBox{d.track_id(), d.class_name(), d.x_min_px(), d.y_min_px(),
                                 d.x_max_px(), d.y_max_px(), d.score()});
  }
  return boxes;
}

namespace {
void AddAltitude(const v1::AltitudeObservation& a, bool present, OrthoPrior* prior) {
  if (present && a.has_agl() && std::isfinite(a.agl_m()) && a.agl_m() > 0) prior->agl_m = a.agl_m();
}
}  // namespace

std::optional<OrthoPrior> SearchPrior(const MapContext& map, const v1::Keyframe& k,
                                      const FusedPose& fused) {
  std::optional<OrthoPrior> prior;
  if (k.has_gnss()) {
    OrthoPrior p;
    const auto& g = k.gnss().position();
    p.position_in_enu = map.frame.ToEnu({g.latitude_deg(), g.longitude_deg(), g.height_m()});
    p.horizontal_sigma_m = k.gnss().horizontal_sigma_m();
    p.height_known = true;
    prior = p;
  }
  if (fused.state != PoseState::kNotInitialized) {
    const double sigma = std::sqrt(std::max(fused.position_covariance(0, 0),
                                            fused.position_covariance(1, 1)));
    if (!prior || sigma < prior->horizontal_sigma_m) {
      OrthoPrior p;
      p.position_in_enu = fused.enu_from_cam.translation;
      p.horizontal_sigma_m = std::max(sigma, 0.5);
      p.height_known = true;
      p.enu_from_cam = fused.enu_from_cam.rotation;
      p.attitude_sigma_deg = std::max(1.0, fused.heading_sigma_deg);
      prior = p;
    }
  }
  if (prior) AddAltitude(k.altitude(), k.has_altitude(), &*prior);
  return prior;
}

std::optional<OrthoPrior> SearchPrior(const MapContext& map, const v1::LocalizeFrameRequest& r) {
  if (!r.has_prior()) return std::nullopt;
  OrthoPrior p;
  const auto& g = r.prior().position();
  p.position_in_enu = map.frame.ToEnu({g.latitude_deg(), g.longitude_deg(), g.height_m()});
  p.horizontal_sigma_m = r.prior().horizontal_sigma_m();
  p.height_known = true;
  AddAltitude(r.altitude(), r.has_altitude(), &p);
  return p;
}

Fix ToFix(uint64_t seq, const OrthoRegistration& reg) {
  Fix fix;
  fix.seq = seq;
  fix.position_in_enu = reg.enu_from_cam.translation;
  fix.covariance = reg.covariance.topLeftCorner<3, 3>();
  fix.covariance = 0.5 * (fix.covariance + fix.covariance.transpose()).eval();
  fix.enu_from_cam = reg.enu_from_cam.rotation;
  const Eigen::Vector3d rot_var = reg.covariance.bottomRightCorner<3, 3>().diagonal();
  fix.rotation_sigma_rad = std::sqrt(std::max(rot_var.maxCoeff(), 1e-8));
  fix.source = FixSource::kOrtho;
  return fix;
}

v1::KeyframePose RegistrationToWirePose(const MapContext& map, const OrthoRegistration& reg) {
  FusedPose pose;
  pose.state = PoseState::kLocalized;
  pose.enu_from_cam = reg.enu_from_cam;
  pose.position_covariance = reg.covariance.topLeftCorner<3, 3>();
  pose.heading_sigma_deg = std::sqrt(std::max(reg.covariance(5, 5), 0.0)) * 180.0 / M_PI;
  pose.last_fix_source = FixSource::kOrtho;
  pose.fix_count = 1;
  v1::KeyframePose out = ToWirePose(map, pose);
  out.set_reason(reg.reason);
  return out;
}

}  // namespace geoloc
