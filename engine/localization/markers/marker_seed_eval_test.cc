// Seed 002's evaluation in its own form (issue 13 item 5): repetitions of the markers scenario
// (rendered, detected, VO-drifted; marker_seed_scenario_test_util.h) per camera attitude, 20 in
// CTest, the seed's 80 with GEOLOC_MARKER_EVAL_RUNS=80 (the README's table): the target's
// error table (mean, std, RMSE per axis and distance, RMSE_xy, RMSE_z), its split into a
// superior and a lower cluster, and horizon vs floor (their VO noise differs by the feature
// depth: SeedScenarioOptions::depth_dependent_vo_noise). Ablations:
// GEOLOC_MARKER_EVAL_ONE_SCALE (the seed's one VO scale, no path correction),
// GEOLOC_MARKER_EVAL_UNIFORM_VO (the same VO noise at both attitudes),
// GEOLOC_MARKER_EVAL_GROUND_PLANE=0 (no ground-plane scale), GEOLOC_MARKER_EVAL_GROUND_TILT=0 (the
// tilt from the two markers' floor planes only), GEOLOC_MARKER_EVAL_HEIGHT_STATE=0 (ground
// observations independent, no height state), GEOLOC_MARKER_EVAL_HEIGHT_WANDER_M (the simulated
// slow height wander, default 0.04), GEOLOC_MARKER_EVAL_HEIGHT_SIGMA_M /
// GEOLOC_MARKER_EVAL_HEIGHT_CORRELATION_M (the estimator's height model),
// GEOLOC_MARKER_EVAL_FLOOR_UNDULATION_M (a non-planar floor); with GROUND_PLANE=0 also
// GEOLOC_MARKER_EVAL_SMOOTH (the markers' scale smoothed over every detection, SmoothLogScale)
// and GEOLOC_MARKER_EVAL_ORACLE_SCALE (diagnostic: the true scale at the two marker knots).
// Each attitude also prints the Brownian-bridge floor: what the scale walk between the markers
// leaves even with the scale known exactly at both (SeedRunResult::bridge_error_m). Goals:
// RMSE_xy <= 0.20 m, RMSE_z <= 0.05 m (seed Table 4: 0.410 m, 0.064 m).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <gtest/gtest.h>

#include "engine/localization/markers/marker_seed_scenario_test_util.h"

namespace geoloc {
namespace {

// Repetitions per attitude: 20 in CTest; GEOLOC_MARKER_EVAL_RUNS=80 gives the seed's table
// (README's figures; its own bounds). Other counts print the table and assert only the
// failures and the ray counts.
int Repetitions() {
  const char* env = std::getenv("GEOLOC_MARKER_EVAL_RUNS");
  if (!env) env = std::getenv("GEOLOC_MARKER_EVAL_REPS");  // the earlier name
  return env ? std::max(1, std::atoi(env)) : 20;
}

struct Table {
  int n = 0;
  double mean[4] = {}, std[4] = {}, rmse[4] = {};  // |x|, |y|, |z|, |distance| (seed: absolute)
  double rmse_xy = 0, rmse_z = 0;
};

Table Summarize(const std::vector<testing::SeedRunResult>& runs) {
  Table t;
  t.n = static_cast<int>(runs.size());
  if (t.n == 0) return t;
  for (int axis = 0; axis < 4; ++axis) {
    double sum = 0, sum2 = 0;
    for (const auto& r : runs) {
      const double e = std::abs(axis < 3 ? r.error[axis] : r.distance_error_m);
      sum += e;
      sum2 += e * e;
    }
    t.mean[axis] = sum / t.n;
    t.rmse[axis] = std::sqrt(sum2 / t.n);
    t.std[axis] = std::sqrt(std::max(0.0, sum2 / t.n - t.mean[axis] * t.mean[axis]));
  }
  t.rmse_xy = std::hypot(t.rmse[0], t.rmse[1]);
  t.rmse_z = t.rmse[2];
  return t;
}

void Print(const char* title, const Table& t) {
  std::printf("%s (%d runs)        X        Y        Z     dist  [cm]\n", title, t.n);
  std::printf("  mean          %7.1f  %7.1f  %7.1f  %7.1f\n", 100 * t.mean[0], 100 * t.mean[1], 100 * t.mean[2], 100 * t.mean[3]);
  std::printf("  std           %7.1f  %7.1f  %7.1f  %7.1f\n", 100 * t.std[0], 100 * t.std[1], 100 * t.std[2], 100 * t.std[3]);
  std::printf("  RMSE          %7.1f  %7.1f  %7.1f  %7.1f\n", 100 * t.rmse[0], 100 * t.rmse[1], 100 * t.rmse[2], 100 * t.rmse[3]);
  std::printf("  RMSE_xy %.1f cm, RMSE_z %.1f cm\n", 100 * t.rmse_xy, 100 * t.rmse_z);
}

// 1-D 2-means on the horizontal error (the seed's "superior" and "lower" clusters).
void SplitClusters(const std::vector<testing::SeedRunResult>& runs,
                   std::vector<testing::SeedRunResult>* superior,
                   std::vector<testing::SeedRunResult>* lower) {
  std::vector<double> h;
  for (const auto& r : runs) h.push_back(r.error.head<2>().norm());
  double lo = *std::min_element(h.begin(), h.end()), hi = *std::max_element(h.begin(), h.end());
  for (int it = 0; it < 50; ++it) {
    double s0 = 0, s1 = 0;
    int n0 = 0, n1 = 0;
    for (double v : h) {
      if (std::abs(v - lo) <= std::abs(v - hi)) s0 += v, ++n0; else s1 += v, ++n1;
    }
    if (n0) lo = s0 / n0;
    if (n1) hi = s1 / n1;
  }
  for (size_t i = 0; i < runs.size(); ++i) {
    (std::abs(h[i] - lo) <= std::abs(h[i] - hi) ? superior : lower)->push_back(runs[i]);
  }
}

struct Evaluation {
  Table all, superior, lower;
  int failed = 0;
  double mean_frames = 0, mean_origin_rays = 0, mean_target_rays = 0, mean_plane_deg = 0;
  double rms_scale_error = 0;
  double rms_bridge_m = 0, mean_gap_keyframes = 0;  // the scale walk's floor (SeedRunResult)
  // ground_plane_scale diagnostics.
  double rms_reference_height_m = 0, mean_ground_keyframes = 0, rms_gap_log_scale = 0;
};

Evaluation Evaluate(bool look_at_floor) {
  auto detector = MarkerDetector::Create(testing::SeedDetectorOptions());
  EXPECT_TRUE(detector.ok());
  std::vector<testing::SeedRunResult> runs;
  Evaluation ev;
  for (int rep = 0; rep < Repetitions(); ++rep) {
    testing::SeedScenarioOptions options;
    options.look_at_floor = look_at_floor;
    options.seed = 1000 + rep;  // same seeds for both attitudes
    // Different VO noise per repetition: 0.5x .. 1.5x the nominal random walks.
    const double f = 0.5 + (rep % 11) / 10.0;
    options.vo_scale_walk *= f;
    options.vo_rotation_walk_deg *= f;
    options.vo_translation_noise *= f;
    // Ablations: the seed's one-scale estimate; the same VO noise for both attitudes.
    if (std::getenv("GEOLOC_MARKER_EVAL_ONE_SCALE")) options.correct_vo_path = false;
    if (std::getenv("GEOLOC_MARKER_EVAL_UNIFORM_VO")) options.depth_dependent_vo_noise = false;
    if (std::getenv("GEOLOC_MARKER_EVAL_SMOOTH")) options.smooth_scale = true;
    if (std::getenv("GEOLOC_MARKER_EVAL_ORACLE_SCALE")) options.oracle_knot_scale = true;
    if (const char* g = std::getenv("GEOLOC_MARKER_EVAL_GROUND_PLANE")) options.ground_plane_scale = std::atoi(g) != 0;
    if (const char* w = std::getenv("GEOLOC_MARKER_EVAL_HEIGHT_WANDER_M")) options.height_wander_m = std::atof(w);
    if (const char* h = std::getenv("GEOLOC_MARKER_EVAL_HEIGHT_SIGMA_M")) options.ground_height_sigma_m = std::atof(h);
    if (const char* h = std::getenv("GEOLOC_MARKER_EVAL_HEIGHT_CORRELATION_M")) options.ground_height_correlation_m = std::atof(h);
    if (const char* u = std::getenv("GEOLOC_MARKER_EVAL_FLOOR_UNDULATION_M")) {
      options.floor_undulation_m = std::atof(u);
      options.floor_cross_slope_deg = 0.2 * options.floor_undulation_m / 0.03;
    }
    if (const char* t = std::getenv("GEOLOC_MARKER_EVAL_GROUND_TILT")) options.ground_plane_tilt = std::atoi(t) != 0;
    if (const char* h = std::getenv("GEOLOC_MARKER_EVAL_HEIGHT_STATE")) options.ground_height_state = std::atoi(h) != 0;
    const testing::SeedRunResult r = testing::RunSeedScenario(options, *detector);
    if (!r.ok) {
      ++ev.failed;
      std::printf("  run %d failed: %s\n", rep, r.reason.c_str());
      continue;
    }
    if (std::getenv("GEOLOC_MARKER_EVAL_VERBOSE")) {
      std::printf("  run %d: error %.3f %.3f %.3f m, frames %d, rays %d/%d, baselines %.1f/%.1f deg, "
                  "plane %.2f deg, target tilt %.2f deg, scale error %.2f%%, bridge %.3f m, gap log scale %.2f%%\n", rep, r.error.x(), r.error.y(), r.error.z(),
                  r.rendered_frames, r.origin_rays, r.target_rays, r.origin_baseline_deg,
                  r.target_baseline_deg, r.plane_correction_deg, r.target_tilt_deg, 100 * r.scale_error,
                  r.bridge_error_m, 100 * r.gap_log_scale_rms);
    }
    runs.push_back(r);
    ev.mean_frames += r.rendered_frames;
    ev.mean_origin_rays += r.origin_rays;
    ev.mean_target_rays += r.target_rays;
    ev.mean_plane_deg += r.plane_correction_deg;
    ev.rms_scale_error += r.scale_error * r.scale_error;
    ev.rms_bridge_m += r.bridge_error_m * r.bridge_error_m;
    ev.mean_gap_keyframes += r.gap_keyframes;
    ev.rms_reference_height_m += r.reference_height_error_m * r.reference_height_error_m;
    ev.mean_ground_keyframes += r.ground_keyframes;
    ev.rms_gap_log_scale += r.gap_log_scale_rms * r.gap_log_scale_rms;
  }
  const double n = std::max<size_t>(1, runs.size());
  ev.mean_frames /= n, ev.mean_origin_rays /= n, ev.mean_target_rays /= n, ev.mean_plane_deg /= n;
  ev.rms_scale_error = std::sqrt(ev.rms_scale_error / n);
  ev.rms_bridge_m = std::sqrt(ev.rms_bridge_m / n);
  ev.mean_gap_keyframes /= n;
  ev.rms_reference_height_m = std::sqrt(ev.rms_reference_height_m / n);
  ev.mean_ground_keyframes /= n;
  ev.rms_gap_log_scale = std::sqrt(ev.rms_gap_log_scale / n);
  ev.all = Summarize(runs);
  if (!runs.empty()) {
    std::vector<testing::SeedRunResult> superior, lower;
    SplitClusters(runs, &superior, &lower);
    ev.superior = Summarize(superior);
    ev.lower = Summarize(lower);
  }
  const char* name = look_at_floor ? "floor" : "horizon";
  std::printf("== camera looking at the %s: %d failed runs; per run %.0f rendered frames, %.0f origin "
              "rays, %.0f target rays; plane correction %.2f deg; VO scale error RMS %.2f%%\n",
              name, ev.failed, ev.mean_frames, ev.mean_origin_rays, ev.mean_target_rays,
              ev.mean_plane_deg, 100 * ev.rms_scale_error);
  std::printf("   keyframes between the last origin and the first target detection %.0f; the "
              "along-track error the VO scale walk leaves there with the scale known exactly at "
              "both (Brownian-bridge floor) RMS %.1f cm\n", ev.mean_gap_keyframes, 100 * ev.rms_bridge_m);
  if (ev.mean_ground_keyframes > 0) {
    std::printf("   ground plane scale: %.0f keyframes with a floor plane per run; reference height "
                "error RMS %.1f cm (against the nominal height); smoothed log-scale error over the gap RMS %.2f%%\n",
                ev.mean_ground_keyframes, 100 * ev.rms_reference_height_m, 100 * ev.rms_gap_log_scale);
  } else if (ev.rms_gap_log_scale > 0) {
    std::printf("   smoothed log-scale error over the gap RMS %.2f%%\n", 100 * ev.rms_gap_log_scale);
  }
  Print("all", ev.all);
  Print("superior cluster", ev.superior);
  Print("lower cluster", ev.lower);
  return ev;
}

TEST(MarkerSeedEvalTest, SeedTableHorizonVsFloor) {
  const Evaluation horizon = Evaluate(false);
  const Evaluation floor = Evaluate(true);
  // Bounds: about 1.1x the figures measured with the default estimate (path correction with the
  // ground-plane scale and tilt, depth-dependent VO noise, 4 cm height wander, planar floor),
  // 1.25x for the small RMSE_z, with margins so small that a regression fails:
  //   20 runs (CTest): horizon RMSE_xy 17.7, RMSE_z 1.3, superior 11.6; floor 14.2 / 1.3 / 9.0 cm.
  //   80 runs (GEOLOC_MARKER_EVAL_RUNS=80, README): horizon 18.1 / 1.4 / 12.4; floor 15.4 / 1.3 /
  //   11.1 cm; the 80-run bounds on RMSE_xy / RMSE_z are the goals (20 / 5 cm) or tighter.
  // Other run counts (or an ablation variable) print the table and assert only the failures and
  // the ray counts.
  struct Bounds { double xy, z, superior_xy; };
  const int runs = Repetitions();
  bool ablation = false;
  for (const char* v : {"GEOLOC_MARKER_EVAL_ONE_SCALE", "GEOLOC_MARKER_EVAL_UNIFORM_VO", "GEOLOC_MARKER_EVAL_SMOOTH",
                        "GEOLOC_MARKER_EVAL_ORACLE_SCALE", "GEOLOC_MARKER_EVAL_GROUND_PLANE", "GEOLOC_MARKER_EVAL_GROUND_TILT",
                        "GEOLOC_MARKER_EVAL_HEIGHT_WANDER_M", "GEOLOC_MARKER_EVAL_HEIGHT_SIGMA_M",
                        "GEOLOC_MARKER_EVAL_HEIGHT_CORRELATION_M", "GEOLOC_MARKER_EVAL_HEIGHT_STATE",
                        "GEOLOC_MARKER_EVAL_FLOOR_UNDULATION_M"}) {
    ablation |= std::getenv(v) != nullptr;
  }
  const bool bounded = !ablation && (runs == 20 || runs == 80);
  for (const auto* ev : {&horizon, &floor}) {
    const bool is_horizon = ev == &horizon;
    const char* name = is_horizon ? "horizon" : "floor";
    const Bounds b = runs == 80 ? (is_horizon ? Bounds{0.20, 0.018, 0.14} : Bounds{0.17, 0.017, 0.125})
                                : (is_horizon ? Bounds{0.195, 0.016, 0.13} : Bounds{0.156, 0.016, 0.10});
    std::printf("measured %s RMSE_xy %.1f cm (goal 20, seed 41.0), RMSE_z %.1f cm (goal 5, seed 6.4), superior "
                "cluster RMSE_xy %.1f cm (seed 25.6), failed runs %d", name, 100 * ev->all.rmse_xy,
                100 * ev->all.rmse_z, 100 * ev->superior.rmse_xy, ev->failed);
    if (bounded) {
      std::printf("; %d-run bounds %.1f / %.1f / %.1f cm\n", runs, 100 * b.xy, 100 * b.z, 100 * b.superior_xy);
    } else {
      std::printf("; no figure bounds (%d runs%s)\n", runs, ablation ? ", ablation" : "");
    }
    EXPECT_LE(ev->failed, runs / 40) << name;
    EXPECT_GT(ev->mean_origin_rays, 8) << name;
    EXPECT_GT(ev->mean_target_rays, 8) << name;
    if (!bounded) continue;
    EXPECT_LT(ev->all.rmse_xy, b.xy) << name;
    EXPECT_LT(ev->all.rmse_z, b.z) << name;
    EXPECT_LT(ev->superior.rmse_xy, b.superior_xy) << name;
  }
}

}  // namespace
}  // namespace geoloc
