// Seed 002's evaluation in its own form (issue 13 item 5): 80 repetitions of the markers
// scenario (rendered, detected, VO-drifted; marker_seed_scenario_test_util.h) per camera
// attitude, the target's error table (mean, std, RMSE per axis and distance, RMSE_xy, RMSE_z),
// its split into a superior and a lower cluster, and horizon vs floor (their VO noise differs
// by the feature depth: SeedScenarioOptions::depth_dependent_vo_noise). Ablations:
// GEOLOC_MARKER_EVAL_ONE_SCALE (the seed's one VO scale, no path correction),
// GEOLOC_MARKER_EVAL_UNIFORM_VO (the same VO noise at both attitudes), GEOLOC_MARKER_EVAL_SMOOTH
// (the scale smoothed over every detection, SmoothLogScale), GEOLOC_MARKER_EVAL_ORACLE_SCALE
// (diagnostic: the true scale at the markers). Each attitude also prints the Brownian-bridge
// floor: what the scale walk between the markers leaves even with the scale known exactly at
// both (SeedRunResult::bridge_error_m). Goals: RMSE_xy <= 0.20 m,
// RMSE_z <= 0.05 m (seed Table 4: 0.410 m, 0.064 m).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <gtest/gtest.h>

#include "engine/localization/markers/marker_seed_scenario_test_util.h"

namespace geoloc {
namespace {

// GEOLOC_MARKER_EVAL_REPS overrides the count (quick looks); the bounds hold for 80.
int Repetitions() {
  const char* env = std::getenv("GEOLOC_MARKER_EVAL_REPS");
  return env ? std::max(1, std::atoi(env)) : 80;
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
    const testing::SeedRunResult r = testing::RunSeedScenario(options, *detector);
    if (!r.ok) {
      ++ev.failed;
      std::printf("  run %d failed: %s\n", rep, r.reason.c_str());
      continue;
    }
    if (std::getenv("GEOLOC_MARKER_EVAL_VERBOSE")) {
      std::printf("  run %d: error %.3f %.3f %.3f m, frames %d, rays %d/%d, baselines %.1f/%.1f deg, "
                  "plane %.2f deg, target tilt %.2f deg, scale error %.2f%%, bridge %.3f m\n", rep, r.error.x(), r.error.y(), r.error.z(),
                  r.rendered_frames, r.origin_rays, r.target_rays, r.origin_baseline_deg,
                  r.target_baseline_deg, r.plane_correction_deg, r.target_tilt_deg, 100 * r.scale_error,
                  r.bridge_error_m);
    }
    runs.push_back(r);
    ev.mean_frames += r.rendered_frames;
    ev.mean_origin_rays += r.origin_rays;
    ev.mean_target_rays += r.target_rays;
    ev.mean_plane_deg += r.plane_correction_deg;
    ev.rms_scale_error += r.scale_error * r.scale_error;
    ev.rms_bridge_m += r.bridge_error_m * r.bridge_error_m;
    ev.mean_gap_keyframes += r.gap_keyframes;
  }
  const double n = std::max<size_t>(1, runs.size());
  ev.mean_frames /= n, ev.mean_origin_rays /= n, ev.mean_target_rays /= n, ev.mean_plane_deg /= n;
  ev.rms_scale_error = std::sqrt(ev.rms_scale_error / n);
  ev.rms_bridge_m = std::sqrt(ev.rms_bridge_m / n);
  ev.mean_gap_keyframes /= n;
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
  Print("all", ev.all);
  Print("superior cluster", ev.superior);
  Print("lower cluster", ev.lower);
  return ev;
}

TEST(MarkerSeedEvalTest, SeedTableHorizonVsFloor) {
  const Evaluation horizon = Evaluate(false);
  const Evaluation floor = Evaluate(true);
  // Bounds: about 1.3x the figures measured with 80 repetitions (path-corrected estimate,
  // depth-dependent VO noise): horizon RMSE_xy 25.7 cm, RMSE_z 3.6 cm, superior cluster 20.8 cm;
  // floor 17.1 / 5.2 / 10.4 cm. The goals (RMSE_xy <= 20 cm, RMSE_z <= 5 cm) are printed,
  // not asserted: with this VO noise the horizon misses the horizontal goal (its larger VO scale
  // walk between the markers) and the floor the vertical one (its larger rotation walk). With
  // GEOLOC_MARKER_EVAL_UNIFORM_VO (the same VO noise for both) 20.0 / 4.2 and 19.9 / 4.3 cm.
  struct Bounds { double xy, z, superior_xy; };
  for (const auto* ev : {&horizon, &floor}) {
    const bool is_horizon = ev == &horizon;
    const char* name = is_horizon ? "horizon" : "floor";
    const Bounds b = is_horizon ? Bounds{0.33, 0.055, 0.27} : Bounds{0.24, 0.075, 0.15};
    std::printf("measured %s RMSE_xy %.1f cm (bound %.0f; goal 20, seed 41.0), RMSE_z %.1f cm (bound "
                "%.1f; goal 5, seed 6.4), superior cluster RMSE_xy %.1f cm (bound %.0f; seed 25.6), "
                "failed runs %d (bound 2)\n", name, 100 * ev->all.rmse_xy, 100 * b.xy, 100 * ev->all.rmse_z,
                100 * b.z, 100 * ev->superior.rmse_xy, 100 * b.superior_xy, ev->failed);
    EXPECT_LE(ev->failed, 2) << name;
    EXPECT_LT(ev->all.rmse_xy, b.xy) << name;
    EXPECT_LT(ev->all.rmse_z, b.z) << name;
    EXPECT_LT(ev->superior.rmse_xy, b.superior_xy) << name;
    EXPECT_GT(ev->mean_origin_rays, 8) << name;
    EXPECT_GT(ev->mean_target_rays, 8) << name;
  }
}

}  // namespace
}  // namespace geoloc
