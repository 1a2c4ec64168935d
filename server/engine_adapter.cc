// Conversions for the localization engines and the engine loop.
#include "server/engine_adapter.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/geo/attitude.h"
#include "server/pose_convert.h"

namespace geoloc {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;

const char* KindName(ReferenceKind kind) {
  switch (kind) {
    case ReferenceKind::kOrthoTile: return "ortho tile";
    case ReferenceKind::kStreetView: return "street-view";
    case ReferenceKind::kLandmark: return "landmark";
    case ReferenceKind::kMarker: return "marker";
    case ReferenceKind::kUnspecified: break;
  }
  return "reference";
}

std::optional<double> AglOf(const v1::AltitudeObservation& a, bool present) {
  if (present && a.has_agl() && std::isfinite(a.agl_m()) && a.agl_m() > 0) return a.agl_m();
  return std::nullopt;
}

}  // namespace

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

std::vector<engine::MapPointObservation> ToMapPointObservations(const v1::Keyframe& k) {
  std::vector<engine::MapPointObservation> points;
  points.reserve(k.map_points_size());
  for (const auto& m : k.map_points()) {
    points.push_back({m.point_id(),
                      Eigen::Vector3d(m.point_in_vo().x(), m.point_in_vo().y(), m.point_in_vo().z()),
                      Eigen::Vector2d(m.u_px(), m.v_px())});
  }
  return points;
}

std::optional<Eigen::Quaterniond> BodyFromCam(const v1::SessionStart& start) {
  if (!start.has_body_from_cam()) return std::nullopt;
  const v1::Quaternion& q = start.body_from_cam();
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized();
}

std::optional<engine::CameraAttitudePrior> SensorCameraAttitude(
    const MapContext& map, const v1::CameraAttitude* camera, const v1::AttitudePrior* body,
    const std::optional<Eigen::Quaterniond>& body_from_cam, const GeodeticPoint& at) {
  Eigen::Matrix3d local_enu_from_cam;
  engine::CameraAttitudePrior prior;
  if (camera != nullptr) {
    local_enu_from_cam =
        EnuFromGimbalCam(camera->roll_deg(), camera->pitch_deg(), camera->yaw_deg());
    prior.tilt_sigma_deg = camera->tilt_sigma_deg();
    prior.yaw_sigma_deg = camera->yaw_sigma_deg();
  } else if (body != nullptr && body_from_cam) {
    local_enu_from_cam = EnuFromBody(body->roll_deg(), body->pitch_deg(), body->yaw_deg()) *
                         body_from_cam->toRotationMatrix();
    prior.tilt_sigma_deg = body->sigma_deg();
    prior.yaw_sigma_deg = body->sigma_deg();
  } else {
    return std::nullopt;
  }
  prior.enu_from_cam =
      Eigen::Quaterniond(map.frame.ThisEnuFromEnuAt(at) * local_enu_from_cam).normalized();
  return prior;
}

AttitudeObservation ToAttitudeObservation(const engine::CameraAttitudePrior& a) {
  AttitudeObservation out;
  out.enu_from_cam = a.enu_from_cam;
  out.tilt_sigma_rad = a.tilt_sigma_deg * kRadPerDeg;
  out.yaw_sigma_rad = a.yaw_sigma_deg >= 180 ? 0.0 : a.yaw_sigma_deg * kRadPerDeg;
  return out;
}

void SetKeyframePriors(const MapContext& map, const v1::Keyframe& k, const FusedPose& fused,
                       const std::optional<engine::CameraAttitudePrior>& sensor,
                       engine::KeyframeInput* input) {
  input->position.reset();
  input->attitude.reset();
  if (k.has_gnss()) {
    engine::PositionPrior p;
    const auto& g = k.gnss().position();
    p.position_in_enu = map.frame.ToEnu({g.latitude_deg(), g.longitude_deg(), g.height_m()});
    p.horizontal_sigma_m = k.gnss().horizontal_sigma_m();
    p.height_known = true;
    p.vertical_sigma_m = std::max(0.0, k.gnss().vertical_sigma_m());
    input->position = p;
  }
  if (fused.state != PoseState::kNotInitialized) {
    const double sigma = std::sqrt(std::max(fused.position_covariance(0, 0),
                                            fused.position_covariance(1, 1)));
    if (!input->position || sigma < input->position->horizontal_sigma_m) {
      engine::PositionPrior p;
      p.position_in_enu = fused.enu_from_cam.translation;
      p.horizontal_sigma_m = std::max(sigma, 0.5);
      p.height_known = true;
      p.vertical_sigma_m = std::sqrt(std::max(fused.position_covariance(2, 2), 0.25));
      input->position = p;
      engine::CameraAttitudePrior a;
      a.enu_from_cam = fused.enu_from_cam.rotation;
      a.tilt_sigma_deg = std::max(1.0, fused.heading_sigma_deg);
      a.yaw_sigma_deg = a.tilt_sigma_deg;
      input->attitude = a;
    }
  }
  // The sensors measure this keyframe's attitude; the fused rotation is a prediction.
  if (sensor) input->attitude = sensor;
  input->vo_metres_per_unit.reset();
  if (fused.state != PoseState::kNotInitialized && fused.metric_scale > 0 &&
      std::isfinite(fused.metric_scale)) {
    input->vo_metres_per_unit = fused.metric_scale;
  }
  input->agl_m = input->position ? AglOf(k.altitude(), k.has_altitude()) : std::nullopt;
}

void SetRequestPriors(const MapContext& map, const v1::LocalizeFrameRequest& r,
                      engine::KeyframeInput* input) {
  input->position.reset();
  input->attitude.reset();
  GeodeticPoint at = map.frame.origin();
  if (r.has_prior()) {
    engine::PositionPrior p;
    const auto& g = r.prior().position();
    at = {g.latitude_deg(), g.longitude_deg(), g.height_m()};
    p.position_in_enu = map.frame.ToEnu(at);
    p.horizontal_sigma_m = r.prior().horizontal_sigma_m();
    p.height_known = true;
    p.vertical_sigma_m = std::max(0.0, r.prior().vertical_sigma_m());
    input->position = p;
  }
  if (r.has_camera_attitude()) {
    input->attitude = SensorCameraAttitude(map, &r.camera_attitude(), nullptr, std::nullopt, at);
  }
  input->agl_m = input->position ? AglOf(r.altitude(), r.has_altitude()) : std::nullopt;
}

FixSource ToFixSource(ReferenceKind kind) {
  switch (kind) {
    case ReferenceKind::kOrthoTile: return FixSource::kOrtho;
    case ReferenceKind::kStreetView: return FixSource::kStreetView;
    case ReferenceKind::kLandmark: return FixSource::kLandmark;
    case ReferenceKind::kMarker: return FixSource::kMarker;
    case ReferenceKind::kUnspecified: break;
  }
  return FixSource::kNone;
}

Fix ToFix(uint64_t seq, const engine::FixCandidate& candidate) {
  Fix fix;
  fix.seq = seq;
  fix.position_in_enu = candidate.enu_from_cam.translation;
  fix.covariance = candidate.covariance.topLeftCorner<3, 3>();
  fix.covariance = 0.5 * (fix.covariance + fix.covariance.transpose()).eval();
  fix.enu_from_cam = candidate.enu_from_cam.rotation;
  const Eigen::Vector3d rot_var = candidate.covariance.bottomRightCorner<3, 3>().diagonal();
  fix.rotation_sigma_rad = std::sqrt(std::max(rot_var.maxCoeff(), 1e-8));
  fix.source = ToFixSource(candidate.source);
  return fix;
}

v1::KeyframePose FixToWirePose(const MapContext& map, const engine::FixCandidate& fix) {
  FusedPose pose;
  pose.state = PoseState::kLocalized;
  pose.enu_from_cam = fix.enu_from_cam;
  pose.position_covariance = fix.covariance.topLeftCorner<3, 3>();
  pose.heading_sigma_deg = std::sqrt(std::max(fix.covariance(5, 5), 0.0)) / kRadPerDeg;
  pose.last_fix_source = ToFixSource(fix.source);
  pose.fix_count = 1;
  v1::KeyframePose out = ToWirePose(map, pose);
  out.set_reason(fix.summary);
  return out;
}

EnginesOutcome RunEngines(const MapContext& map, const std::string& encoded,
                          engine::KeyframeInput* input) {
  EnginesOutcome out;
  auto fail = [&out](const engine::Engine* engine, const absl::Status& status) {
    out.notes.push_back(absl::StrCat(engine ? engine->name() : "image", ": ", status.message()));
    if (out.first_error.ok()) out.first_error = status;
  };
  std::vector<const engine::Engine*> selected;
  for (const std::unique_ptr<engine::Engine>& engine : map.engines) {
    absl::StatusOr<bool> has_data = engine->HasDataNear(*input);
    if (!has_data.ok()) {
      fail(engine.get(), has_data.status());
    } else if (*has_data) {
      selected.push_back(engine.get());
    } else {
      out.notes.push_back(absl::StrCat(
          engine->name(), ": ",
          input->position ? absl::StrCat("no ", KindName(engine->kind()), " data near the prior")
                          : std::string("no prior position to search around")));
    }
  }
  if (selected.empty()) return out;
  if (!input->image) {
    absl::StatusOr<std::shared_ptr<const engine::KeyframeImage>> image =
        engine::KeyframeImage::Decode(encoded);
    if (!image.ok()) {
      fail(nullptr, image.status());
      return out;
    }
    input->image = *std::move(image);
  }
  for (const engine::Engine* engine : selected) {
    ++out.engines_run;
    absl::StatusOr<engine::EngineResult> result = engine->Localize(*input);
    if (result.ok()) {
      for (engine::MarkerSighting& m : result->markers) out.markers.push_back(std::move(m));
    }
    if (!result.ok()) {
      fail(engine, result.status());
    } else if (result->fixes.empty()) {
      out.notes.push_back(absl::StrCat(engine->name(), ": ", result->reason));
    } else {
      for (engine::FixCandidate& fix : result->fixes) {
        out.fixes.push_back({engine, std::move(fix)});
      }
    }
  }
  return out;
}

const EnginesOutcome::Found* BestFix(const EnginesOutcome& outcome) {
  const EnginesOutcome::Found* best = nullptr;
  double best_var = 0;
  for (const EnginesOutcome::Found& found : outcome.fixes) {
    const double var = found.fix.covariance(0, 0) + found.fix.covariance(1, 1);
    if (best == nullptr || var < best_var) {
      best = &found;
      best_var = var;
    }
  }
  return best;
}

}  // namespace geoloc
