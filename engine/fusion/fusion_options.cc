// FusionOptions::Validate: every threshold positive and finite, counts in usable ranges.
#include "engine/fusion/fusion_options.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

absl::Status Positive(const char* name, double value) {
  if (!std::isfinite(value) || value <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("FusionOptions.", name, " must be > 0, got ", value));
  }
  return absl::OkStatus();
}

absl::Status NonNegative(const char* name, double value) {
  if (!std::isfinite(value) || value < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("FusionOptions.", name, " must be >= 0, got ", value));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status PaperScaleOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(Positive("paper.r_in", r_in));
  GEOLOC_RETURN_IF_ERROR(Positive("paper.r_out", r_out));
  GEOLOC_RETURN_IF_ERROR(Positive("paper.sigma_s", sigma_s));
  GEOLOC_RETURN_IF_ERROR(Positive("paper.sigma_g_m", sigma_g_m));
  GEOLOC_RETURN_IF_ERROR(NonNegative("paper.min_pair_distance_m", min_pair_distance_m));
  GEOLOC_RETURN_IF_ERROR(Positive("paper.edge_sigma", edge_sigma));
  return absl::OkStatus();
}

absl::Status AltitudeInputOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(Positive("altitude.barometric_sigma_m", barometric_sigma_m));
  GEOLOC_RETURN_IF_ERROR(Positive("altitude.agl_sigma_m", agl_sigma_m));
  GEOLOC_RETURN_IF_ERROR(Positive("altitude.dem_sigma_m", dem_sigma_m));
  GEOLOC_RETURN_IF_ERROR(NonNegative("altitude.agl_motion_sigma_m", agl_motion_sigma_m));
  return absl::OkStatus();
}

absl::Status FusionOptions::Validate() const {
  if (robust_loss != RobustLoss::kNone) {
    GEOLOC_RETURN_IF_ERROR(Positive("robust_loss_scale", robust_loss_scale));
  }
  GEOLOC_RETURN_IF_ERROR(Positive("outlier_gate_sigma", outlier_gate_sigma));
  GEOLOC_RETURN_IF_ERROR(
      NonNegative("vo_rotation_sigma_deg_per_sqrt_100m", vo_rotation_sigma_deg_per_sqrt_100m));
  GEOLOC_RETURN_IF_ERROR(Positive("vo_rotation_sigma_floor_deg", vo_rotation_sigma_floor_deg));
  GEOLOC_RETURN_IF_ERROR(
      NonNegative("vo_translation_sigma_fraction", vo_translation_sigma_fraction));
  GEOLOC_RETURN_IF_ERROR(Positive("vo_translation_sigma_floor_m", vo_translation_sigma_floor_m));
  GEOLOC_RETURN_IF_ERROR(
      Positive("scale_walk_sigma_per_sqrt_100m", scale_walk_sigma_per_sqrt_100m));
  GEOLOC_RETURN_IF_ERROR(
      Positive("scale_walk_learning_stretch_m", scale_walk_learning_stretch_m));
  GEOLOC_RETURN_IF_ERROR(Positive("scale_walk_prior_weight_100m", scale_walk_prior_weight_100m));
  GEOLOC_RETURN_IF_ERROR(
      Positive("scale_walk_learned_min_factor", scale_walk_learned_min_factor));
  GEOLOC_RETURN_IF_ERROR(Positive("scale_walk_live_inflation", scale_walk_live_inflation));
  if (scale_walk_learned_max_factor < scale_walk_learned_min_factor) {
    return absl::InvalidArgumentError(
        "FusionOptions.scale_walk_learned_max_factor must be >= scale_walk_learned_min_factor");
  }
  if (min_fixes_to_initialize < 2) {
    return absl::InvalidArgumentError("FusionOptions.min_fixes_to_initialize must be >= 2");
  }
  GEOLOC_RETURN_IF_ERROR(Positive("init_inlier_threshold_m", init_inlier_threshold_m));
  GEOLOC_RETURN_IF_ERROR(Positive("init_min_spread_m", init_min_spread_m));
  GEOLOC_RETURN_IF_ERROR(NonNegative("init_min_lateral_spread_m", init_min_lateral_spread_m));
  if (init_ransac_iterations < 1) {
    return absl::InvalidArgumentError("FusionOptions.init_ransac_iterations must be >= 1");
  }
  if (sliding_window_keyframes < 2 || sliding_window_keyframes > 1000) {
    return absl::InvalidArgumentError(
        "FusionOptions.sliding_window_keyframes must be in [2, 1000]");
  }
  if (max_window_extension < 0) {
    return absl::InvalidArgumentError("FusionOptions.max_window_extension must be >= 0");
  }
  if (window_max_iterations < 1 || full_max_iterations < 1) {
    return absl::InvalidArgumentError("FusionOptions.*_max_iterations must be >= 1");
  }
  if (full_max_keyframes != 0 && full_max_keyframes < sliding_window_keyframes) {
    return absl::InvalidArgumentError(
        "FusionOptions.full_max_keyframes must be 0 (all) or >= sliding_window_keyframes");
  }
  if (full_optimization_min_interval < 1 || full_optimization_lag_keyframes < 0) {
    return absl::InvalidArgumentError(
        "FusionOptions.full_optimization_min_interval must be >= 1, lag_keyframes >= 0");
  }
  GEOLOC_RETURN_IF_ERROR(NonNegative("full_optimization_interval_fraction",
                                     full_optimization_interval_fraction));
  GEOLOC_RETURN_IF_ERROR(NonNegative("changed_pose_threshold_m", changed_pose_threshold_m));
  GEOLOC_RETURN_IF_ERROR(NonNegative("changed_pose_threshold_deg", changed_pose_threshold_deg));
  if (gnss_full_optimization_interval < 1) {
    return absl::InvalidArgumentError("FusionOptions.gnss_full_optimization_interval must be >= 1");
  }
  GEOLOC_RETURN_IF_ERROR(Positive("bridge_max_speed_mps", bridge_max_speed_mps));
  GEOLOC_RETURN_IF_ERROR(Positive("bridge_rotation_sigma_deg", bridge_rotation_sigma_deg));
  GEOLOC_RETURN_IF_ERROR(Positive("localized_max_time_from_fix_s", localized_max_time_from_fix_s));
  GEOLOC_RETURN_IF_ERROR(Positive("localized_max_sigma_m", localized_max_sigma_m));
  GEOLOC_RETURN_IF_ERROR(altitude.Validate());
  return paper.Validate();
}

}  // namespace geoloc
