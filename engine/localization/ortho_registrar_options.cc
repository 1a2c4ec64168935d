// OrthoRegistrarOptions::Validate and the small value types of ortho_types.h.
#include "engine/localization/ortho_registrar_options.h"

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"
#include "engine/localization/ortho_types.h"

namespace geoloc {
namespace {

absl::Status Positive(double value, const char* name) {
  if (!(value > 0) || !std::isfinite(value)) {
    return absl::InvalidArgumentError(absl::StrCat(name, " must be positive, got ", value));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status OrthoRegistrarOptions::Validate() const {
  if (absl::Status s = features.Validate(); !s.ok()) return s;
  if (absl::Status s = matching.Validate(); !s.ok()) return s;
  if (absl::Status s = refinement.Validate(); !s.ok()) return s;
  if (tile_max_features < 0) return absl::InvalidArgumentError("tile_max_features must be >= 0");
  if (usac_method != cv::RANSAC && usac_method != cv::USAC_DEFAULT &&
      usac_method != cv::USAC_MAGSAC && usac_method != cv::USAC_ACCURATE &&
      usac_method != cv::USAC_PROSAC && usac_method != cv::USAC_FAST) {
    return absl::InvalidArgumentError(absl::StrCat("unsupported usac_method ", usac_method));
  }
  for (auto [value, name] : {std::pair{ransac_threshold_px, "ransac_threshold_px"},
                             {max_anisotropy, "max_anisotropy"},
                             {max_scale_error, "max_scale_error"},
                             {search_sigma_factor, "search_sigma_factor"},
                             {min_search_radius_m, "min_search_radius_m"},
                             {max_search_radius_m, "max_search_radius_m"},
                             {default_footprint_radius_m, "default_footprint_radius_m"},
                             {max_footprint_radius_m, "max_footprint_radius_m"},
                             {matching_gsd_ratio, "matching_gsd_ratio"},
                             {min_reprojection_sigma_px, "min_reprojection_sigma_px"},
                             {guided_min_radius_m, "guided_min_radius_m"},
                             {recentre_radius_m, "recentre_radius_m"},
                             {max_attitude_deviation_deg, "max_attitude_deviation_deg"},
                             {min_view_px, "min_view_px"},
                             {max_guided_yaw_sigma_deg, "max_guided_yaw_sigma_deg"}}) {
    if (absl::Status s = Positive(value, name); !s.ok()) return s;
  }
  if (ransac_max_iterations < 1) return absl::InvalidArgumentError("ransac_max_iterations < 1");
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    return absl::InvalidArgumentError("ransac_confidence must be in (0, 1)");
  }
  if (!(guided_ratio > 0 && guided_ratio <= 1)) {
    return absl::InvalidArgumentError("guided_ratio must be in (0, 1]");
  }
  if (min_inliers_guided < 6) {
    return absl::InvalidArgumentError("min_inliers_guided must be >= 6 (PnP)");
  }
  if (rendered_cache_cells < 0) return absl::InvalidArgumentError("rendered_cache_cells < 0");
  if (rendered_cache_mib < 0 || rendered_cache_mib > (1 << 20)) {
    return absl::InvalidArgumentError(
        "rendered_cache_mib must be in [0, 1048576] (0: no byte cap)");
  }
  if (min_inliers < 6) return absl::InvalidArgumentError("min_inliers must be >= 6 (PnP)");
  if (!(max_log_nfa <= 0) || !std::isfinite(max_log_nfa)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_log_nfa must be <= 0 (at most one chance registration), got ",
                     max_log_nfa));
  }
  if (!(max_ortho_upsample >= 1) || !std::isfinite(max_ortho_upsample)) {
    return absl::InvalidArgumentError("max_ortho_upsample must be >= 1 (1 = never upsample)");
  }
  if (upsampled_max_features < 100) {
    return absl::InvalidArgumentError("upsampled_max_features must be >= 100");
  }
  if (!(ortho_georeference_sigma_m >= 0) || !std::isfinite(ortho_georeference_sigma_m) ||
      !(ortho_gsd_sigma_fraction >= 0) || !std::isfinite(ortho_gsd_sigma_fraction)) {
    return absl::InvalidArgumentError(
        "ortho_georeference_sigma_m and ortho_gsd_sigma_fraction must be finite and >= 0");
  }
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1)) {
    return absl::InvalidArgumentError("min_inlier_ratio must be in [0, 1]");
  }
  if (!(min_edge_correlation >= -1 && min_edge_correlation <= 1)) {
    return absl::InvalidArgumentError("min_edge_correlation must be in [-1, 1]");
  }
  if (max_scale_error < 1 || max_anisotropy < 1) {
    return absl::InvalidArgumentError("max_scale_error and max_anisotropy must be >= 1");
  }
  if (min_search_radius_m > max_search_radius_m) {
    return absl::InvalidArgumentError("min_search_radius_m > max_search_radius_m");
  }
  if (scale_search_agl_m.empty()) {
    return absl::InvalidArgumentError("scale_search_agl_m needs at least one altitude");
  }
  for (double agl : scale_search_agl_m) {
    if (absl::Status s = Positive(agl, "scale_search_agl_m entry"); !s.ok()) return s;
  }
  if (filter_roads || filter_buildings) {
    return absl::InvalidArgumentError(
        "road / building keypoint filters need semantic map layers, which no importer writes "
        "yet; leave filter_roads and filter_buildings off");
  }
  if (min_pose_points < 6) return absl::InvalidArgumentError("min_pose_points must be >= 6");
  if (!(raised_surface_sigmas >= 0) || !std::isfinite(raised_surface_sigmas) ||
      !(raised_surface_min_m >= 0) || !std::isfinite(raised_surface_min_m)) {
    return absl::InvalidArgumentError(
        "raised_surface_sigmas and raised_surface_min_m must be finite and >= 0");
  }
  if (vehicle_margin_px < 0) return absl::InvalidArgumentError("vehicle_margin_px < 0");
  if (max_tiles < 1 || max_reference_features < 1 || cache_tiles < 0) {
    return absl::InvalidArgumentError("max_tiles / max_reference_features >= 1, cache >= 0");
  }
  if (cache_mib < 0 || cache_mib > (1 << 20)) {
    return absl::InvalidArgumentError("cache_mib must be in [0, 1048576] (0: no byte cap)");
  }
  if (!std::isfinite(flat_ground_up_m)) return absl::InvalidArgumentError("flat_ground_up_m");
  return absl::OkStatus();
}

absl::Status OrthoPrior::Validate() const {
  if (!position_in_enu.allFinite()) return absl::InvalidArgumentError("prior is not finite");
  if (!(horizontal_sigma_m > 0) || !std::isfinite(horizontal_sigma_m)) {
    return absl::InvalidArgumentError("prior horizontal_sigma_m must be positive");
  }
  if (!(vertical_sigma_m >= 0) || !std::isfinite(vertical_sigma_m)) {
    return absl::InvalidArgumentError("prior vertical_sigma_m must be finite and >= 0");
  }
  if (agl_m && (!(*agl_m > 0) || !std::isfinite(*agl_m))) {
    return absl::InvalidArgumentError("prior agl_m must be positive");
  }
  if (enu_from_cam &&
      (!enu_from_cam->coeffs().allFinite() || std::abs(enu_from_cam->norm() - 1) > 1e-3)) {
    return absl::InvalidArgumentError("prior attitude must be a unit quaternion");
  }
  if (!(attitude_sigma_deg > 0) || !std::isfinite(attitude_sigma_deg)) {
    return absl::InvalidArgumentError("prior attitude_sigma_deg must be positive");
  }
  if (!(yaw_sigma_deg >= 0) || !std::isfinite(yaw_sigma_deg)) {
    return absl::InvalidArgumentError(
        "prior yaw_sigma_deg must be >= 0 (0 = attitude_sigma_deg, >= 180 = heading unknown)");
  }
  return absl::OkStatus();
}

const char* OrthoStatusName(OrthoStatus status) {
  switch (status) {
    case OrthoStatus::kOk:
      return "ok";
    case OrthoStatus::kNoCoverage:
      return "no_coverage";
    case OrthoStatus::kTooFewFeatures:
      return "too_few_features";
    case OrthoStatus::kTooFewMatches:
      return "too_few_matches";
    case OrthoStatus::kModelFailed:
      return "model_failed";
    case OrthoStatus::kTooFewInliers:
      return "too_few_inliers";
    case OrthoStatus::kLowInlierRatio:
      return "low_inlier_ratio";
    case OrthoStatus::kIllConditioned:
      return "ill_conditioned";
    case OrthoStatus::kLowEdgeCorrelation:
      return "low_edge_correlation";
    case OrthoStatus::kPoseFailed:
      return "pose_failed";
  }
  return "unknown";
}

}  // namespace geoloc
