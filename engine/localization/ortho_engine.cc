// OrthoEngine: KeyframeInput -> OrthoPrior -> OrthoRegistrar::Register -> FixCandidate.
#include "engine/localization/ortho_engine.h"

#include <algorithm>
#include <chrono>

#include "absl/strings/str_format.h"

namespace geoloc {
namespace {

// Outer radius of the registrar's tile query (OrthoRegistrar::Register: search radius plus the
// footprint radius, which never exceeds max_footprint_radius_m).
double MaxReachM(const OrthoRegistrarOptions& o, double horizontal_sigma_m) {
  return std::clamp(o.search_sigma_factor * horizontal_sigma_m, o.min_search_radius_m,
                    o.max_search_radius_m) +
         o.max_footprint_radius_m;
}

}  // namespace

OrthoPrior ToOrthoPrior(const engine::KeyframeInput& input) {
  OrthoPrior prior;
  prior.position_in_enu = input.position->position_in_enu;
  prior.horizontal_sigma_m = input.position->horizontal_sigma_m;
  prior.height_known = input.position->height_known;
  prior.vertical_sigma_m = input.position->vertical_sigma_m;
  prior.agl_m = input.agl_m;
  if (input.attitude) {
    prior.enu_from_cam = input.attitude->enu_from_cam.normalized();
    prior.attitude_sigma_deg = input.attitude->tilt_sigma_deg;
    prior.yaw_sigma_deg = input.attitude->yaw_sigma_deg;
  }
  return prior;
}

absl::StatusOr<bool> OrthoEngine::HasDataNear(const engine::KeyframeInput& input) const {
  if (!input.position) return false;
  const Eigen::Vector3d& c = input.position->position_in_enu;
  const double reach = MaxReachM(registrar_->options(), input.position->horizontal_sigma_m);
  absl::StatusOr<std::vector<ReferenceFootprint>> found = store_->QueryFootprints(
      {c.x() - reach, c.y() - reach, c.x() + reach, c.y() + reach}, ReferenceKind::kOrthoTile, 1);
  if (!found.ok()) return found.status();
  return !found->empty();
}

absl::StatusOr<engine::EngineResult> OrthoEngine::Localize(
    const engine::KeyframeInput& input) const {
  const auto start = std::chrono::steady_clock::now();
  if (!input.image) return absl::InvalidArgumentError("ortho engine: keyframe has no image");
  engine::EngineResult result;
  if (!input.position) {
    result.reason = "needs a position prior to search around (no global ortho search)";
    return result;
  }
  absl::StatusOr<OrthoRegistration> registration = registrar_->Register(
      input.image->grey(), input.camera, ToOrthoPrior(input), input.detections);
  if (!registration.ok()) return registration.status();
  // As RegisterEncoded reports it: the decode is part of this registration's cost.
  registration->timings.decode_ms = input.image->decode_ms();
  registration->timings.total_ms += input.image->decode_ms();
  if (!registration->success) {
    result.reason = registration->reason;
  } else {
    engine::FixCandidate fix;
    fix.source = ReferenceKind::kOrthoTile;
    fix.reference_id = 0;  // a fix from the tile mosaic, not from one reference
    fix.enu_from_cam = registration->enu_from_cam;
    fix.covariance = registration->covariance;
    fix.inliers = registration->pose_inliers;
    fix.score = registration->inlier_ratio;
    fix.summary = registration->reason;
    fix.detail = *std::move(registration);
    result.fixes.push_back(std::move(fix));
  }
  result.elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace geoloc
