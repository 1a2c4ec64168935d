// Validation of fusion inputs (never CHECKs: every value here comes from a client).
#include "engine/fusion/fusion_types.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace geoloc {

const char* FixSourceName(FixSource source) {
  switch (source) {
    case FixSource::kNone:
      return "none";
    case FixSource::kOrtho:
      return "ortho";
    case FixSource::kStreetView:
      return "street_view";
    case FixSource::kLandmark:
      return "landmark";
    case FixSource::kMarker:
      return "marker";
    case FixSource::kGnss:
      return "gnss";
  }
  return "unknown";
}

const char* PoseStateName(PoseState state) {
  switch (state) {
    case PoseState::kNotInitialized:
      return "NOT_INITIALIZED";
    case PoseState::kPredicted:
      return "PREDICTED";
    case PoseState::kLocalized:
      return "LOCALIZED";
  }
  return "UNKNOWN";
}

namespace {
bool PositiveFinite(double x) { return std::isfinite(x) && x > 0; }
}  // namespace

absl::Status ValidateKeyframeInput(const KeyframeInput& keyframe) {
  if (!IsValidRotation(keyframe.vo_from_cam.rotation) ||
      !keyframe.vo_from_cam.translation.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("keyframe ", keyframe.seq, ": vo_from_cam is not a valid rigid pose"));
  }
  if (!std::isfinite(keyframe.timestamp_s)) {
    return absl::InvalidArgumentError(absl::StrCat("keyframe ", keyframe.seq, ": bad timestamp"));
  }
  if (keyframe.gnss.has_value()) {
    const GnssObservation& g = *keyframe.gnss;
    if (!g.position_in_enu.allFinite() || !PositiveFinite(g.horizontal_sigma_m) ||
        !PositiveFinite(g.vertical_sigma_m)) {
      return absl::InvalidArgumentError(absl::StrCat("keyframe ", keyframe.seq, ": bad GNSS"));
    }
  }
  if (keyframe.attitude.has_value()) {
    const AttitudeObservation& a = *keyframe.attitude;
    if (!IsValidRotation(a.enu_from_cam) || !PositiveFinite(a.tilt_sigma_rad) ||
        !std::isfinite(a.yaw_sigma_rad)) {
      return absl::InvalidArgumentError(absl::StrCat("keyframe ", keyframe.seq, ": bad attitude"));
    }
  }
  if (keyframe.height.has_value() &&
      (!std::isfinite(keyframe.height->up_m) || !PositiveFinite(keyframe.height->sigma_m))) {
    return absl::InvalidArgumentError(absl::StrCat("keyframe ", keyframe.seq, ": bad height"));
  }
  return absl::OkStatus();
}

absl::Status ValidateFix(const Fix& fix) {
  if (!fix.position_in_enu.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat("fix for ", fix.seq, ": position not finite"));
  }
  const Eigen::Matrix3d& c = fix.covariance;
  if (!c.allFinite() || (c - c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1 + c.norm())) {
    return absl::InvalidArgumentError(
        absl::StrCat("fix for ", fix.seq, ": covariance not finite or not symmetric"));
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(c);
  const double min_ev = eig.eigenvalues().minCoeff(), max_ev = eig.eigenvalues().maxCoeff();
  if (!(min_ev > 1e-8) || !(max_ev < 1e10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("fix for ", fix.seq,
                     ": covariance must be positive definite with sigmas in "
                     "(1e-4 m, 1e5 m), eigenvalues ",
                     min_ev, "..", max_ev));
  }
  if (fix.enu_from_cam.has_value() &&
      (!IsValidRotation(*fix.enu_from_cam) || !PositiveFinite(fix.rotation_sigma_rad))) {
    return absl::InvalidArgumentError(
        absl::StrCat("fix for ", fix.seq, ": bad orientation or rotation_sigma_rad"));
  }
  if (fix.source == FixSource::kNone) {
    return absl::InvalidArgumentError(absl::StrCat("fix for ", fix.seq, ": source is kNone"));
  }
  return absl::OkStatus();
}

}  // namespace geoloc
