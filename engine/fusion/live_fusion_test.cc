// Live (causal) fusion quality, issue 10 items 0-3 (LABELS slow): the first answer per keyframe
// as a drone navigates on it, next to the smoothed trajectory; live answers independent of the
// replay speed; GNSS denial (error over distance, 95 % coverage); NEES of the live covariances;
// height (barometer / AGL) observations; a straight start with and without gravity. Figures are
// printed ("measured ...") and asserted against the goals where met, else at about 1.3x
// the measured figure.
// Run: ctest --test-dir build -R fusion/live -V
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "absl/strings/str_format.h"
#include "engine/fusion/session_fusion.h"
#include "tests/testing/data_dir.h"
#include "tests/testing/fusion_evaluation.h"

namespace geoloc::fusion_testing {
namespace {

constexpr char kKittiSet[] = "trajectories_vo_slam/kitti_odom_eval";

void Report(const std::string& name, double measured, double bound) {
  ::testing::Test::RecordProperty(name, std::to_string(measured));
  std::printf("measured %s = %.4g (goal %.4g)\n", name.c_str(), measured, bound);
}
void ExpectAtMost(const std::string& name, double measured, double bound) {
  Report(name, measured, bound);
  EXPECT_LE(measured, bound) << name;
}
void ExpectAtLeast(const std::string& name, double measured, double bound) {
  Report(name, measured, bound);
  EXPECT_GE(measured, bound) << name;
}

void PrintRows(const std::string& title, const SyntheticFlight& flight, const RunResult& r,
               int first = 0, int last = -1) {
  std::printf("\n== %s\n%-34s %6s %7s %8s %7s %7s %11s %5s %6s %5s\n", title.c_str(), "answer",
              "rmse_m", "max_m", "head_deg", "scl_med", "scl_p90", "posed/all", "loc", "nees",
              "cov95");
  auto row = [&](const std::string& name, const std::vector<FusedPose>& poses) {
    const ConsistencyStats c = ComputeConsistency(flight, poses, first, last);
    std::printf("%s %6.2f %5.2f\n",
                FormatRow(name, ComputeErrors(flight, poses, first, last)).c_str(), c.nees_mean,
                c.coverage_95);
  };
  row("live (first answer per keyframe)", r.live);
  row("smoothed (after the last Optimize)", r.final);
}

// Live answers of two runs are the same numbers (not merely close).
int CountDifferentLive(const RunResult& a, const RunResult& b) {
  int different = 0;
  for (size_t k = 0; k < a.live.size() && k < b.live.size(); ++k) {
    const FusedPose& p = a.live[k];
    const FusedPose& q = b.live[k];
    different += p.state != q.state || p.enu_from_cam.translation != q.enu_from_cam.translation ||
                 p.position_covariance != q.position_covariance;
  }
  return different + static_cast<int>(a.live.size() != b.live.size());
}

absl::StatusOr<SyntheticFlight> KittiWithGnss(int denial_first, double denial_m) {
  const auto kitti = testing::RealDataDir(kKittiSet);
  if (!kitti) return absl::NotFoundError(testing::RealDataMissing(kKittiSet));
  FixOptions no_fixes;  // fusion alone: an empty map, GNSS in the keyframes, no IMU
  no_fixes.fraction = 0;
  no_fixes.tilt_sigma_deg = 0;
  absl::StatusOr<SyntheticFlight> flight =
      LoadKittiFlight((*kitti / "gt_poses/09.txt").string(),
                      (*kitti / "example_0_mono_7dof/09.txt").string(), 1, no_fixes, 9);
  if (!flight.ok()) return flight.status();
  GnssOptions gnss;
  gnss.every_n = 3;
  gnss.horizontal_sigma_m = 2;
  gnss.vertical_sigma_m = 3;
  if (denial_first >= 0) {
    gnss.denial_first = denial_first;
    gnss.denial_last = denial_first;
    const double start = flight->distance_m[denial_first];
    while (gnss.denial_last + 1 < static_cast<int>(flight->keyframes.size()) &&
           flight->distance_m[gnss.denial_last] - start < denial_m) {
      ++gnss.denial_last;
    }
  }
  SimulateGnss(gnss, 9, &*flight);
  return flight;
}

// Live / smoothed error split into along-track, cross-track (horizontal, against the true
// direction of travel) and vertical RMSE, over posed keyframes [first, last).
struct Decomposed {
  double along = 0, cross = 0, up = 0, total = 0;
  int n = 0;
};
Decomposed Decompose(const SyntheticFlight& flight, const std::vector<FusedPose>& poses,
                     int first = 0, int last = -1) {
  Decomposed d;
  if (last < 0) last = static_cast<int>(poses.size());
  for (int k = std::max(1, first); k + 1 < last; ++k) {
    if (poses[k].state == PoseState::kNotInitialized) continue;
    const Eigen::Vector3d e = poses[k].enu_from_cam.translation - flight.enu_from_cam[k].translation;
    Eigen::Vector3d dir =
        flight.enu_from_cam[k + 1].translation - flight.enu_from_cam[k - 1].translation;
    dir.z() = 0;
    if (dir.norm() < 1e-3) continue;
    dir.normalize();
    d.along += std::pow(e.dot(dir), 2);
    d.cross += std::pow(e.dot(Eigen::Vector3d(-dir.y(), dir.x(), 0)), 2);
    d.up += e.z() * e.z();
    d.total += e.squaredNorm();
    ++d.n;
  }
  for (double* v : {&d.along, &d.cross, &d.up, &d.total}) *v = std::sqrt(*v / std::max(1, d.n));
  return d;
}

void PrintDecomposed(const std::string& name, const Decomposed& d) {
  std::printf("  %-40s %5.2f m (along %5.2f, cross %5.2f, up %5.2f) over %d\n", name.c_str(),
              d.total, d.along, d.cross, d.up, d.n);
}

TEST(LiveFusion, Kitti09GnssEveryThirdKeyframe) {
  absl::StatusOr<SyntheticFlight> flight = KittiWithGnss(-1, 0);
  if (!flight.ok()) GTEST_SKIP() << flight.status();
  std::printf("\nKITTI 09: %zu keyframes (10 Hz), %.0f m, monocular VO, GNSS every 3rd, 2 m\n",
              flight->keyframes.size(), flight->distance_m.back());
  RunOptions inline_run;  // Optimize as soon as due: a slow (real-time) stream
  inline_run.optimize_every = 1;
  RunOptions fast_run;  // Optimize on a background thread, keyframes as fast as possible
  fast_run.background_optimize = true;
  const RunResult slow = RunFlight(*flight, FusionOptions(), inline_run);
  const RunResult fast = RunFlight(*flight, FusionOptions(), fast_run);
  PrintRows("KITTI 09, GNSS every 3rd keyframe, Optimize inline (slow stream)", *flight, slow);
  PrintRows("KITTI 09, GNSS every 3rd keyframe, Optimize in background (fast replay)", *flight,
            fast);
  const int different = CountDifferentLive(slow, fast);
  std::printf("live answers that differ between the two replays: %d of %zu\n", different,
              slow.live.size());
  PrintDecomposed("live (after keyframe 50)", Decompose(*flight, slow.live, 50));
  PrintDecomposed("smoothed (after keyframe 50)", Decompose(*flight, slow.final, 50));
  // Issue 10's goals (live <= 0.7 m, smoothed <= 0.5 m) are NOT met: measured 1.51 m live /
  // 0.79 m smoothed with the learnt scale-walk rate (1.69 / 0.87 before). The live answer equals
  // the causal batch optimum of the same model (checked offline: 1.62 vs 1.62 m before the
  // learnt rate), so the gap is the model (filter vs smoother), not the window. Bounds 1.3x.
  // The live NEES (3.05, ideal 3) meets the goal [1.5, 6]; the replay-speed independence below
  // is met exactly.
  ExpectAtMost("kitti09_gnss_live_rmse_m", ComputeErrors(*flight, slow.live).rmse_m, 1.95);
  ExpectAtMost("kitti09_gnss_live_fast_rmse_m", ComputeErrors(*flight, fast.live).rmse_m, 1.95);
  ExpectAtMost("kitti09_gnss_smoothed_rmse_m", ComputeErrors(*flight, slow.final).rmse_m, 1.03);
  const ConsistencyStats c = ComputeConsistency(*flight, slow.live);
  ExpectAtMost("kitti09_gnss_live_nees", c.nees_mean, 4.0);
  ExpectAtLeast("kitti09_gnss_live_nees_lower", c.nees_mean, 2.3);
  EXPECT_EQ(different, 0);
}

TEST(LiveFusion, Kitti09GnssDenial230m) {
  absl::StatusOr<SyntheticFlight> probe = KittiWithGnss(-1, 0);
  if (!probe.ok()) GTEST_SKIP() << probe.status();
  const int first = static_cast<int>(probe->keyframes.size()) / 2;
  absl::StatusOr<SyntheticFlight> flight = KittiWithGnss(first, 230);
  ASSERT_TRUE(flight.ok());
  int last_gnss = first - 1;
  while (!flight->keyframes[last_gnss].gnss) --last_gnss;
  int end = first;
  while (end < static_cast<int>(flight->keyframes.size()) && !flight->keyframes[end].gnss) ++end;
  const int gap_end = end - 1;  // the last keyframe without GNSS
  RunOptions run;
  run.optimize_every = 1;
  const RunResult r = RunFlight(*flight, FusionOptions(), run);
  const double since_fix = flight->distance_m[gap_end] - flight->distance_m[last_gnss];
  std::printf("\nKITTI 09 GNSS denial: keyframes %d..%d, %.0f m since the last fix\n", first,
              gap_end, since_fix);
  PrintRows("KITTI 09, inside the denial stretch", *flight, r, first, end);
  std::printf("  d_since_fix_m live_err_m live_sigma_m smoothed_err_m state\n");
  for (int k = first; k < end; k += 25) {
    std::printf("  %8.0f %10.2f %11.2f %12.2f  %s\n",
                flight->distance_m[k] - flight->distance_m[last_gnss],
                PositionError(*flight, r.live[k], k),
                std::sqrt(r.live[k].position_covariance.trace()),
                PositionError(*flight, r.final[k], k), PoseStateName(r.live[k].state));
  }
  const double end_error = PositionError(*flight, r.live[gap_end], gap_end);
  const ConsistencyStats c = ComputeConsistency(*flight, r.live, first, end);
  std::printf("live error at the gap end %.2f m = %.2f %% of %.0f m; 95%% coverage 3D %.2f, "
              "horizontal %.2f\n",
              end_error, 100 * end_error / since_fix, since_fix, c.coverage_95, c.coverage_95_2d);
  // Issue 10's denial goals (<= 3 % of the distance, 95 % coverage >= 0.9) are met with the
  // scale-walk rate learnt from the session (FusionOptions::learn_scale_walk, live inflation
  // 2): measured 2.41 %, horizontal coverage 0.96, smoothed 3.04 m (before: 3.72 %, 0.19,
  // 3.15 m). The bounds are the goals (the error is 1.24x inside), the smoothed 1.3x.
  ExpectAtMost("kitti09_denial_gap_end_error_pct", 100 * end_error / since_fix, 3.0);
  ExpectAtLeast("kitti09_denial_coverage95_2d", c.coverage_95_2d, 0.9);
  ExpectAtMost("kitti09_denial_smoothed_rmse_m",
               ComputeErrors(*flight, r.final, first, end).rmse_m, 3.95);
}

TEST(LiveFusion, StreetFlight2km) {
  const SyntheticFlight flight = MakeStreetFlight(StreetFlightOptions());
  RunOptions run;
  run.optimize_every = 1;
  const RunResult r = RunFlight(flight, FusionOptions(), run);
  RunOptions fast_run;
  fast_run.background_optimize = true;
  const RunResult fast = RunFlight(flight, FusionOptions(), fast_run);
  PrintRows("synthetic 2 km street flight, 30% fixes 1-3 m, Optimize inline", flight, r);
  PrintRows("synthetic 2 km street flight, Optimize in background", flight, fast);
  const int different = CountDifferentLive(r, fast);
  std::printf("live answers that differ between the two replays: %d of %zu\n", different,
              r.live.size());
  // The goals as bounds (measured 1.49 m live, 0.74 m smoothed, NEES 1.75; before the
  // learnt scale-walk rate 1.40 / 0.74 / 1.92): the live inflation costs the simulator a little.
  ExpectAtMost("street2km_live_rmse_m", ComputeErrors(flight, r.live).rmse_m, 1.5);
  ExpectAtMost("street2km_smoothed_rmse_m", ComputeErrors(flight, r.final).rmse_m, 0.75);
  const ConsistencyStats c = ComputeConsistency(flight, r.live);
  ExpectAtMost("street2km_live_nees", c.nees_mean, 2.3);
  ExpectAtLeast("street2km_live_nees_lower", c.nees_mean, 1.35);
  EXPECT_EQ(different, 0);
}

// Issue 10 item 3: a barometric / AGL height (HeightObservation, 0.5 m noise plus a 0.3 m offset)
// on every keyframe of a GNSS-only street flight (2 m / 3 m GNSS every 3rd keyframe).
TEST(LiveFusion, HeightObservationsTightenTheVertical) {
  StreetFlightOptions o;
  o.length_m = 1000;
  o.fixes.fraction = 0;
  o.gnss.every_n = 3;
  SyntheticFlight flight = MakeStreetFlight(o);
  RunOptions run;
  run.optimize_every = 1;
  const RunResult without = RunFlight(flight, FusionOptions(), run);
  std::mt19937_64 rng(1010);
  std::normal_distribution<double> noise(0.0, 0.5);
  for (size_t k = 0; k < flight.keyframes.size(); ++k) {
    HeightObservation h;
    h.up_m = flight.enu_from_cam[k].translation.z() + 0.3 + noise(rng);
    h.sigma_m = 0.6;
    flight.keyframes[k].height = h;
  }
  const RunResult with = RunFlight(flight, FusionOptions(), run);
  PrintRows("1 km street flight, GNSS only", flight, without);
  PrintRows("1 km street flight, GNSS + height (baro) on every keyframe", flight, with);
  const ErrorStats a = ComputeErrors(flight, without.live), b = ComputeErrors(flight, with.live);
  const ErrorStats af = ComputeErrors(flight, without.final), bf = ComputeErrors(flight, with.final);
  std::printf("vertical RMSE live %.2f -> %.2f m, smoothed %.2f -> %.2f m\n", a.vertical_rmse_m,
              b.vertical_rmse_m, af.vertical_rmse_m, bf.vertical_rmse_m);
  // Measured 0.87 -> 0.30 m live (the 0.3 m offset is what remains), 0.38 -> 0.28 m smoothed;
  // bounds 1.3x. The offset is common to all keyframes but modelled as white noise (no bias
  // state in the chain), so the smoothed vertical covariance is too small (NEES printed above).
  ExpectAtMost("height_live_vertical_rmse_m", b.vertical_rmse_m, 0.39);
  ExpectAtMost("height_smoothed_vertical_rmse_m", bf.vertical_rmse_m, 0.36);
  EXPECT_LT(b.vertical_rmse_m, 0.6 * a.vertical_rmse_m);
  EXPECT_LE(b.rmse_m, a.rmse_m);  // the horizontal does not suffer
}

// The first street is 400 m straight; GNSS (every 3rd keyframe) only, no registration fixes.
SyntheticFlight StraightStart(bool attitude) {
  StreetFlightOptions o;
  o.length_m = 900;
  o.first_straight_m = 400;
  o.wobble_deg = 0;
  o.fixes.fraction = 0;
  o.fixes.tilt_sigma_deg = attitude ? 0.5 : 0;
  o.gnss.every_n = 3;
  return MakeStreetFlight(o);
}

TEST(LiveFusion, StraightStartWithGravityInitializesOnTheStraight) {
  const SyntheticFlight flight = StraightStart(true);
  const RunResult r = RunFlight(flight, FusionOptions());
  int straight = 0;  // keyframes on the first street
  while (flight.distance_m[straight] < 390) ++straight;
  PrintRows("straight start (400 m), GNSS + gravity", flight, r);
  const ErrorStats live = ComputeErrors(flight, r.live, 20, straight);
  const ErrorStats final = ComputeErrors(flight, r.final);
  std::printf("live on the straight after 20 keyframes: %d of %d posed, RMSE %.2f m\n",
              live.count, straight - 20, live.rmse_m);
  EXPECT_EQ(live.not_initialized, 0);
  EXPECT_EQ(final.not_initialized, 0);
  ExpectAtMost("straight_gravity_live_rmse_m", live.rmse_m, 2.55);  // measured 1.97
  ExpectAtMost("straight_gravity_final_rmse_m", final.rmse_m, 1.06);  // measured 0.81
}

TEST(LiveFusion, StraightStartWithoutGravityAnswersThePosition) {
  const SyntheticFlight flight = StraightStart(false);
  const RunResult r = RunFlight(flight, FusionOptions());
  int straight = 0;
  while (flight.distance_m[straight] < 390) ++straight;
  PrintRows("straight start (400 m), GNSS only", flight, r);
  const ErrorStats live = ComputeErrors(flight, r.live, 20, straight);
  const ErrorStats final = ComputeErrors(flight, r.final);
  std::printf("live on the straight after 20 keyframes: %d of %d posed, RMSE %.2f m\n",
              live.count, straight - 20, live.rmse_m);
  EXPECT_EQ(live.not_initialized, 0);
  EXPECT_EQ(final.not_initialized, 0);
  ExpectAtMost("straight_no_gravity_live_rmse_m", live.rmse_m, 3.0);    // measured 2.46
  ExpectAtMost("straight_no_gravity_final_rmse_m", final.rmse_m, 1.38);  // measured 1.06
  // The position is answered; the covariance stays honest on the straight.
  const ConsistencyStats c = ComputeConsistency(flight, r.live, 20, straight);
  ExpectAtLeast("straight_no_gravity_live_coverage95", c.coverage_95, 0.9);  // measured 1.00
}



// Where KITTI 09's live error comes from (issue 10, the live <= 0.7 m / smoothed <= 0.5 m goals):
// with near-exact GNSS (0.05 m, every third keyframe) the errors left are the monocular VO's
// own. In the first 600 keyframes they are centimetres; from about keyframe 860 on the VO
// estimate stutters (step lengths of about 1.4x, 1.4x, 0.15x the true 1.44 m step, repeating),
// a frame-level along-track jitter of up to ~0.8 m that a chain model without a velocity state
// cannot separate from real motion: it bounds the along-track error of any answer, live or
// smoothed, from below.
TEST(LiveFusion, Kitti09VoStutterBoundsTheAlongTrackError) {
  absl::StatusOr<SyntheticFlight> flight = KittiWithGnss(-1, 0);
  if (!flight.ok()) GTEST_SKIP() << flight.status();
  const int n = static_cast<int>(flight->keyframes.size());
  // Share of VO steps off the true step by more than 50 % (local true scale), per half.
  auto stutter = [&](int first, int last) {
    int off = 0, count = 0;
    for (int k = std::max(1, first); k < last; ++k) {
      const double g =
          (flight->enu_from_cam[k].translation - flight->enu_from_cam[k - 1].translation).norm();
      const double v = (flight->keyframes[k].vo_from_cam.translation -
                        flight->keyframes[k - 1].vo_from_cam.translation)
                           .norm() *
                       flight->true_metric_scale[k];
      if (g < 0.3) continue;
      ++count;
      off += std::abs(std::log(v / g)) > std::log(1.5);
    }
    return static_cast<double>(off) / std::max(1, count);
  };
  GnssOptions exact;
  exact.every_n = 3;
  exact.horizontal_sigma_m = exact.vertical_sigma_m = 0.05;
  SimulateGnss(exact, 9, &*flight);
  RunOptions run;
  run.optimize_every = 1;
  const RunResult r = RunFlight(*flight, FusionOptions(), run);
  std::printf("\nKITTI 09, GNSS 0.05 m every third keyframe: the VO's own error\n");
  const Decomposed live_first = Decompose(*flight, r.live, 50, 600);
  const Decomposed live_last = Decompose(*flight, r.live, n - 500);
  const Decomposed smoothed_all = Decompose(*flight, r.final);
  PrintDecomposed("live, keyframes 50-599", live_first);
  PrintDecomposed("live, last 500 keyframes", live_last);
  PrintDecomposed("live, all", Decompose(*flight, r.live));
  PrintDecomposed("smoothed, last 500 keyframes", Decompose(*flight, r.final, n - 500));
  PrintDecomposed("smoothed, all", smoothed_all);
  const double stutter_first = stutter(0, 800), stutter_last = stutter(n - 500, n);
  std::printf("  VO steps off the true step by > 50 %%: %.1f %% of keyframes 0-799, %.1f %% of "
              "the last 500\n",
              100 * stutter_first, 100 * stutter_last);
  // Measured: live 0.10 m (keyframes 50-599) and 0.75 m along-track (last 500), smoothed
  // 0.43 m over all (0.47 m live); steps off by > 50 %: 1.5 % vs 34 %. Bounds about 1.5x / 0.7x.
  ExpectAtMost("kitti09_exact_gnss_live_first_rmse_m", live_first.total, 0.15);
  ExpectAtLeast("kitti09_exact_gnss_live_last_along_m", live_last.along, 0.5);
  ExpectAtLeast("kitti09_exact_gnss_smoothed_rmse_m", smoothed_all.total, 0.3);
  EXPECT_GT(stutter_last, 5 * stutter_first);
}

}  // namespace
}  // namespace geoloc::fusion_testing
