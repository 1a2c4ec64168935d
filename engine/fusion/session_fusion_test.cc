// SessionFusion end to end on short synthetic flights: honest states before and after
// initialisation, input validation, order independence of fixes, VO resets, GNSS-only start,
// outlier rejection, a fix-free stretch, and Optimize() running concurrently.
#include "engine/fusion/session_fusion.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <thread>

#include "tests/testing/fusion_evaluation.h"

namespace geoloc {
namespace {

using fusion_testing::ComputeErrors;
using fusion_testing::ErrorStats;
using fusion_testing::RunFlight;
using fusion_testing::RunOptions;
using fusion_testing::RunResult;
using fusion_testing::StreetFlightOptions;
using fusion_testing::SyntheticFlight;

// Asserts a measured figure against its bound and records it (RecordProperty: the ctest log
// and --gtest_output=xml), so the next reader sees how close to the bound the code runs. The
// bounds are about 1.5x the figures measured when they were set (in the comment beside each).
void ExpectAtMost(const std::string& name, double measured, double bound) {
  ::testing::Test::RecordProperty(name, std::to_string(measured));
  std::printf("measured %s = %.4g (bound %.4g)\n", name.c_str(), measured, bound);
  EXPECT_LE(measured, bound) << name;
}

SyntheticFlight ShortFlight(double length_m = 600, uint64_t seed = 11) {
  StreetFlightOptions o;
  o.length_m = length_m;
  o.seed = seed;
  return fusion_testing::MakeStreetFlight(o);
}

TEST(SessionFusion, NotInitializedUntilEnoughFixesThenLocalized) {
  const SyntheticFlight f = ShortFlight(200);
  SessionFusion fusion{FusionOptions()};
  for (int k = 0; k < 20; ++k) {
    const absl::StatusOr<FusedPose> p = fusion.AddKeyframe(f.keyframes[k]);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(p->state, PoseState::kNotInitialized);
    EXPECT_FALSE(p->reason.empty());
    EXPECT_EQ(p->metric_scale, 0);
  }
  // Two fixes are not enough (no scale + rotation from two points without orientation).
  for (int k : {0, 19}) {
    Fix fix;
    fix.seq = f.keyframes[k].seq;
    fix.position_in_enu = f.enu_from_cam[k].translation;
    ASSERT_TRUE(fusion.AddFix(fix).ok());
  }
  EXPECT_EQ(fusion.LatestPose()->state, PoseState::kNotInitialized);
  for (int k = 20; k < f.keyframes.size(); ++k) {
    ASSERT_TRUE(fusion.AddKeyframe(f.keyframes[k]).ok());
    if (k % 4 == 0) {
      Fix fix;
      fix.seq = f.keyframes[k].seq;
      fix.position_in_enu = f.enu_from_cam[k].translation;
      ASSERT_TRUE(fusion.AddFix(fix).ok());
    }
  }
  fusion.Optimize();
  const FusedPose last = *fusion.LatestPose();
  EXPECT_EQ(last.state, PoseState::kLocalized) << last.reason;
  EXPECT_GT(last.fix_count, 10u);
  EXPECT_EQ(last.last_fix_source, FixSource::kOrtho);
  ExpectAtMost("last_position_error_m",  // measured 0.33 m
               (last.enu_from_cam.translation - f.enu_from_cam.back().translation).norm(), 0.5);
  ExpectAtMost("last_scale_error",  // measured 0.0080
               std::abs(last.metric_scale / f.true_metric_scale.back() - 1), 0.012);
  EXPECT_GT(last.position_covariance.determinant(), 0);
  EXPECT_GT(last.heading_sigma_deg, 0);
  EXPECT_TRUE(fusion.Optimize().empty());  // nothing new
}

TEST(SessionFusion, RejectsBadInput) {
  EXPECT_FALSE(SessionFusion::Create([] {
                 FusionOptions o;
                 o.sliding_window_keyframes = 0;
                 return o;
               }())
                   .ok());
  const SyntheticFlight f = ShortFlight(50);
  SessionFusion fusion{FusionOptions()};
  ASSERT_TRUE(fusion.AddKeyframe(f.keyframes[1]).ok());
  EXPECT_EQ(fusion.AddKeyframe(f.keyframes[0]).status().code(), absl::StatusCode::kInvalidArgument);
  KeyframeInput nan = f.keyframes[2];
  nan.vo_from_cam.translation.x() = NAN;
  EXPECT_EQ(fusion.AddKeyframe(nan).status().code(), absl::StatusCode::kInvalidArgument);
  Fix fix;
  fix.seq = 999999;
  EXPECT_EQ(fusion.AddFix(fix).code(), absl::StatusCode::kInvalidArgument);  // unknown seq
  fix.seq = f.keyframes[1].seq;
  fix.covariance << 1, 2, 0, 2, 1, 0, 0, 0, 1;  // indefinite
  EXPECT_EQ(fusion.AddFix(fix).code(), absl::StatusCode::kInvalidArgument);
  fix.covariance = Eigen::Matrix3d::Identity();
  fix.covariance(0, 1) = 0.5;  // not symmetric
  EXPECT_EQ(fusion.AddFix(fix).code(), absl::StatusCode::kInvalidArgument);
  fix.covariance = Eigen::Matrix3d::Identity();
  fix.enu_from_cam = Eigen::Quaterniond(2, 0, 0, 0);
  EXPECT_EQ(fusion.AddFix(fix).code(), absl::StatusCode::kInvalidArgument);
  fix.enu_from_cam.reset();
  EXPECT_TRUE(fusion.AddFix(fix).ok());
  EXPECT_EQ(fusion.size(), 1u);
  EXPECT_EQ(fusion.PoseOf(12345).status().code(), absl::StatusCode::kNotFound);
  KeyframeInput bad_height = f.keyframes[2];
  bad_height.height = HeightObservation{10, 0};  // sigma must be > 0
  EXPECT_EQ(fusion.AddKeyframe(bad_height).status().code(), absl::StatusCode::kInvalidArgument);
  bad_height.height = HeightObservation{NAN, 1};
  EXPECT_EQ(fusion.AddKeyframe(bad_height).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(SessionFusion::Create([] {
                 FusionOptions o;
                 o.scale_walk_learned_max_factor = 0.1;  // below the min factor
                 return o;
               }())
                   .ok());
}

// The scale-walk rate learnt from the session follows the VO's actual log-scale random walk
// (GNSS every 3rd keyframe, 2 m; no deterministic drift), and is the prior without learning.
TEST(SessionFusion, LearnsTheScaleWalkRateOfTheSession) {
  auto learnt = [](double walk_pct, bool learn, double length_m = 1200) {
    StreetFlightOptions o;
    o.length_m = length_m;
    o.fixes.fraction = 0;
    o.gnss.every_n = 3;
    o.vo.scale_drift_pct_per_100m = 0;
    o.vo.scale_walk_pct_per_sqrt100m = walk_pct;
    FusionOptions options;
    options.learn_scale_walk = learn;
    options.scale_walk_live_inflation = 1;
    return RunFlight(fusion_testing::MakeStreetFlight(o), options).stats.scale_walk_sigma_per_sqrt_100m;
  };
  const double low = learnt(1, true), high = learnt(8, true);
  std::printf("learnt scale walk: true 0.01 -> %.4f, true 0.08 -> %.4f per sqrt(100 m)\n", low,
              high);
  // The prior (0.03, weight 300 m) and the solution's variance pull both towards 0.03.
  EXPECT_GT(high, 2 * low);
  EXPECT_GT(high, 0.045);
  EXPECT_LT(high, 0.12);
  EXPECT_LT(low, 0.03);
  EXPECT_EQ(learnt(8, false, 300), FusionOptions().scale_walk_sigma_per_sqrt_100m);
}

TEST(SessionFusion, OutOfOrderFixesGiveTheInOrderResult) {
  const SyntheticFlight f = ShortFlight(500);
  for (FusionMethod method : {FusionMethod::kPoseGraph, FusionMethod::kPaperScale}) {
    FusionOptions o;
    o.method = method;
    RunOptions in_order;  // fixes as they come, Optimize every 10 keyframes
    RunOptions shuffled;
    shuffled.optimize_every = 0;
    shuffled.shuffle_fixes = true;  // all fixes at the end, random order
    const RunResult a = RunFlight(f, o, in_order);
    const RunResult b = RunFlight(f, o, shuffled);
    double max_diff = 0;
    for (size_t k = 0; k < a.final.size(); ++k) {
      ASSERT_EQ(a.final[k].state, b.final[k].state) << k;
      max_diff = std::max(
          max_diff,
          (a.final[k].enu_from_cam.translation - b.final[k].enu_from_cam.translation).norm());
    }
    EXPECT_LT(max_diff, method == FusionMethod::kPoseGraph ? 2e-3 : 1e-6)
        << "method " << static_cast<int>(method);
  }
}

TEST(SessionFusion, VoResetStartsANewSegmentThatIsAlignedAgain) {
  StreetFlightOptions o;
  o.length_m = 700;
  o.vo.reset_keyframes = {140};
  const SyntheticFlight f = fusion_testing::MakeStreetFlight(o);
  ASSERT_NE(f.keyframes[139].vo_segment, f.keyframes[140].vo_segment);
  const RunResult r = RunFlight(f, FusionOptions());
  // Right after the reset: predicted from the last aligned pose, never NOT_INITIALIZED.
  EXPECT_EQ(r.streaming[141].state, PoseState::kPredicted);
  EXPECT_GT(r.streaming[141].position_covariance.trace(),
            r.streaming[139].position_covariance.trace());
  const ErrorStats before = ComputeErrors(f, r.final, 0, 140);
  const ErrorStats after = ComputeErrors(f, r.final, 140);
  EXPECT_EQ(r.stats.segments, 2u);
  EXPECT_EQ(r.stats.segments_initialized, 2u);
  ExpectAtMost("before_reset_rmse_m", before.rmse_m, 1.3);  // measured 0.85 m
  ExpectAtMost("after_reset_rmse_m", after.rmse_m, 1.15);   // measured 0.77 m
  EXPECT_EQ(after.not_initialized, 0);
  // The new segment's own scale; measured 1.04 %.
  ExpectAtMost("after_reset_scale_error_median_pct", after.scale_error_median_pct, 1.6);
}

TEST(SessionFusion, InitializesFromGnssAlone) {
  SyntheticFlight f = ShortFlight(400);
  f.fixes.clear();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 3);
  for (size_t k = 0; k < f.keyframes.size(); ++k) {
    GnssObservation gnss;
    gnss.position_in_enu = f.enu_from_cam[k].translation + Eigen::Vector3d(g(rng), g(rng), g(rng));
    gnss.horizontal_sigma_m = gnss.vertical_sigma_m = 3;
    f.keyframes[k].gnss = gnss;
  }
  const RunResult r = RunFlight(f, FusionOptions());
  const ErrorStats e = ComputeErrors(f, r.final);
  EXPECT_LT(e.not_initialized, 10);
  EXPECT_GT(e.localized, e.count - 5);
  ExpectAtMost("gnss_only_rmse_m", e.rmse_m, 1.05);  // measured 0.70 m
  FusionOptions no_gnss;
  no_gnss.use_gnss = false;
  EXPECT_EQ(ComputeErrors(f, RunFlight(f, no_gnss).final).count, 0);
}

TEST(SessionFusion, GrossOutlierFixesAreRejected) {
  StreetFlightOptions o;
  o.length_m = 800;
  o.fixes.outlier_fraction = 0.1;
  const SyntheticFlight f = fusion_testing::MakeStreetFlight(o);
  int outliers = 0;
  for (const auto& tf : f.fixes) outliers += tf.outlier;
  ASSERT_GT(outliers, 5);
  const RunResult r = RunFlight(f, FusionOptions());
  EXPECT_GE(static_cast<int>(r.stats.fixes_rejected), outliers);
  EXPECT_LE(static_cast<int>(r.stats.fixes_rejected), outliers + 3);
  ExpectAtMost("outlier_fixes_rmse_m", ComputeErrors(f, r.final).rmse_m, 1.4);  // 0.95 m
  FusionOptions plain;
  plain.robust_loss = RobustLoss::kNone;
  plain.outlier_gate_sigma = 1e6;
  EXPECT_GT(ComputeErrors(f, RunFlight(f, plain).final).rmse_m, 5.0);
}

TEST(SessionFusion, FixFreeStretchIsPredictedWithGrowingCovariance) {
  StreetFlightOptions o;
  o.length_m = 700;
  o.fixes.gap_start_s = 40;
  o.fixes.gap_end_s = 100;
  const SyntheticFlight f = fusion_testing::MakeStreetFlight(o);
  const RunResult r = RunFlight(f, FusionOptions());
  double previous_trace = 0, first_trace = 0;
  int predicted = 0;
  for (size_t k = 0; k < f.keyframes.size(); ++k) {
    const double t = f.keyframes[k].timestamp_s;
    if (t < 55 || t >= 100) continue;  // streaming poses deep in the gap
    predicted += r.streaming[k].state == PoseState::kPredicted;
    const double trace = r.streaming[k].position_covariance.trace();
    if (first_trace == 0) first_trace = trace;
    // Grows (tilt priors in turns may trim it by a few per cent).
    EXPECT_GE(trace, 0.97 * previous_trace) << k;
    previous_trace = trace;
  }
  EXPECT_GT(previous_trace, 4 * first_trace);
  EXPECT_GT(predicted, 80);
  ExpectAtMost("fix_free_stretch_rmse_m", ComputeErrors(f, r.final).rmse_m, 1.0);  // 0.68 m
}

TEST(SessionFusion, OptimizeRunsConcurrentlyWithNewKeyframes) {
  const SyntheticFlight f = ShortFlight(500);
  SessionFusion fusion{FusionOptions()};
  std::atomic<bool> done{false};
  std::atomic<int> optimizations{0};
  std::thread background([&] {
    while (!done.load()) {
      if (fusion.NeedsOptimize()) {
        fusion.Optimize();
        ++optimizations;
      }
      std::this_thread::yield();
    }
  });
  size_t next = 0;
  for (size_t k = 0; k < f.keyframes.size(); ++k) {
    ASSERT_TRUE(fusion.AddKeyframe(f.keyframes[k]).ok());
    while (next < f.fixes.size() && f.fixes[next].deliver_after <= static_cast<int>(k)) {
      ASSERT_TRUE(fusion.AddFix(f.fixes[next++].fix).ok());
    }
  }
  done = true;
  background.join();
  fusion.Optimize();
  EXPECT_GT(optimizations.load(), 0);
  // Measured 0.68 m (the same in 5 runs, whatever the interleaving).
  ExpectAtMost("concurrent_optimize_rmse_m", ComputeErrors(f, fusion.AllPoses()).rmse_m, 1.0);
}

}  // namespace
}  // namespace geoloc

namespace geoloc {
namespace {

TEST(SessionFusion, RefreshPoseIncludesTheKeyframesOwnFix) {
  const fusion_testing::SyntheticFlight f = [] {
    fusion_testing::StreetFlightOptions o;
    o.length_m = 400;
    o.seed = 5;
    return fusion_testing::MakeStreetFlight(o);
  }();
  SessionFusion fusion{FusionOptions()};
  const int n = static_cast<int>(f.keyframes.size());
  constexpr int kFixFree = 40;  // the newest keyframes drift on VO alone
  for (int k = 0; k < n; ++k) {
    ASSERT_TRUE(fusion.AddKeyframe(f.keyframes[k]).ok());
    if (k % 3 == 0 && k < n - kFixFree) {
      Fix fix;
      fix.seq = f.keyframes[k].seq;
      fix.position_in_enu = f.enu_from_cam[k].translation;
      fix.covariance = Eigen::Matrix3d::Identity() * 0.04;
      ASSERT_TRUE(fusion.AddFix(fix).ok());
    }
  }
  // A true fix on the newest keyframe: PoseOf does not use it yet, RefreshPose re-solves the
  // window and the answer moves onto it.
  const uint64_t last_seq = f.keyframes.back().seq;
  Fix fix;
  fix.seq = last_seq;
  fix.position_in_enu = f.enu_from_cam.back().translation;
  fix.covariance = Eigen::Matrix3d::Identity() * 0.04;
  ASSERT_TRUE(fusion.AddFix(fix).ok());
  const FusedPose stale = *fusion.PoseOf(last_seq);
  ASSERT_NE(stale.state, PoseState::kNotInitialized) << stale.reason;
  const double stale_m = (stale.enu_from_cam.translation - fix.position_in_enu).norm();
  const FusedPose fresh = *fusion.RefreshPose(last_seq);
  const double fresh_m = (fresh.enu_from_cam.translation - fix.position_in_enu).norm();
  EXPECT_GT(stale_m, 0.3) << "the fix-free stretch should have drifted";
  EXPECT_LT(fresh_m, 0.5 * stale_m) << "stale " << stale_m << " m";
  EXPECT_EQ(fresh.state, PoseState::kLocalized);
  EXPECT_EQ(fusion.RefreshPose(last_seq + 1000).status().code(), absl::StatusCode::kNotFound);
}

// After a VO reset the new segment has no scale until three fixes align it; meanwhile the live
// answer is the newest GNSS position of the new segment (its sigma grown at the bridge speed),
// not the position held at the last aligned keyframe, which the aircraft leaves at 5 m/s.
TEST(SessionFusion, VoResetBridgesOnTheNewSegmentsGnss) {
  StreetFlightOptions o;
  o.length_m = 700;
  o.keyframe_interval_s = 1;
  o.vo.reset_keyframes = {70};
  o.fixes.fraction = 0;
  o.fixes.tilt_sigma_deg = 0;
  o.gnss.every_n = 1;
  const SyntheticFlight f = fusion_testing::MakeStreetFlight(o);
  const RunResult r = RunFlight(f, FusionOptions());
  int bridged = 0;
  double sum = 0, held_sum = 0;
  for (int k = 70; k < static_cast<int>(f.keyframes.size()); ++k) {
    const FusedPose& p = r.live[k];
    if (p.reason.find("VO reset") == std::string::npos) break;  // the new segment is aligned
    ASSERT_EQ(p.state, PoseState::kPredicted) << k;
    ++bridged;
    const Eigen::Vector3d e = p.enu_from_cam.translation - f.enu_from_cam[k].translation;
    sum += e.squaredNorm();
    held_sum += (f.enu_from_cam[69].translation - f.enu_from_cam[k].translation).squaredNorm();
    // Inside the answer's own 99.9 % ellipsoid (chi2_3 16.27).
    EXPECT_LE(e.dot(p.position_covariance.ldlt().solve(e)), 16.27) << k;
    EXPECT_NE(p.reason.find("GNSS of keyframe"), std::string::npos) << p.reason;
  }
  const double rmse = std::sqrt(sum / std::max(1, bridged));
  std::printf("bridged %d keyframes after the reset: RMSE %.2f m (holding the last aligned "
              "position: %.2f m)\n",
              bridged, rmse, std::sqrt(held_sum / std::max(1, bridged)));
  EXPECT_GE(bridged, 2);
  // GNSS noise: 2 m horizontal, 3 m vertical per axis (4.1 m 3D RMS); 1.3x.
  EXPECT_LT(rmse, 1.3 * std::sqrt(2 * 2 * 2 + 3 * 3));
}

// Issue 10 item 0: the server answers each keyframe with RefreshPose (the live pose) and sends
// every pose Optimize() returns as a TrajectoryUpdate; the client's final poses are the live ones
// overwritten by those corrections. Keyframes answered NOT_INITIALIZED before fusion initialised
// (the first fixes, a straight start without gravity) must get a corrected pose through that
// path alone, near the truth.
struct ClientView {
  std::vector<FusedPose> live, final;  // final: live overwritten by Optimize()'s corrections
  std::vector<FusedPose> all;          // fusion's AllPoses() at the end
  int corrections = 0, optimize_calls = 0;  // poses in TrajectoryUpdates, Optimize() calls
};

ClientView FlyAsTheServer(const SyntheticFlight& f) {
  SessionFusion fusion{FusionOptions()};
  ClientView v;
  const int n = static_cast<int>(f.keyframes.size());
  auto apply = [&](const std::vector<FusedPose>& corrections) {
    ++v.optimize_calls;
    v.corrections += static_cast<int>(corrections.size());
    for (const FusedPose& p : corrections) {
      const int k = static_cast<int>(p.seq - f.keyframes[0].seq);
      if (k >= 0 && k < static_cast<int>(v.final.size())) v.final[k] = p;
    }
  };
  size_t next_fix = 0;
  for (int k = 0; k < n; ++k) {
    EXPECT_TRUE(fusion.AddKeyframe(f.keyframes[k]).ok());
    while (next_fix < f.fixes.size() && f.fixes[next_fix].deliver_after <= k) {
      EXPECT_TRUE(fusion.AddFix(f.fixes[next_fix++].fix).ok());
    }
    absl::StatusOr<FusedPose> live = fusion.RefreshPose(f.keyframes[k].seq);
    EXPECT_TRUE(live.ok());
    v.live.push_back(live.ok() ? *live : FusedPose());
    v.final.push_back(v.live.back());
    if (fusion.NeedsOptimize()) apply(fusion.Optimize());  // the reactor's background solve
  }
  apply(fusion.Optimize());  // SessionEnd
  v.all = fusion.AllPoses();
  return v;
}

void ExpectEarlyKeyframesCorrected(const std::string& name, const SyntheticFlight& f) {
  const ClientView v = FlyAsTheServer(f);
  const int n = static_cast<int>(f.keyframes.size());
  int early = 0, final_posed = 0, stale = 0;
  double early_max_m = 0, sum = 0, stale_max_m = 0;
  const ErrorStats all = ComputeErrors(f, v.final);
  for (int k = 0; k < n; ++k) {
    final_posed += v.final[k].state != PoseState::kNotInitialized;
    // How far what the client holds is from fusion's own final estimate (printed, not asserted:
    // Optimize() compares with the estimate of the moment a keyframe was marked, and the live
    // tail after the newest full solution is not re-reported).
    if (v.final[k].state != PoseState::kNotInitialized) {
      const double d =
          (v.final[k].enu_from_cam.translation - v.all[k].enu_from_cam.translation).norm();
      if (d > FusionOptions().changed_pose_threshold_m) ++stale;
      stale_max_m = std::max(stale_max_m, d);
    }
    if (v.live[k].state != PoseState::kNotInitialized) continue;
    ++early;
    ASSERT_NE(v.final[k].state, PoseState::kNotInitialized)
        << name << ": keyframe " << k << " answered NOT_INITIALIZED never got a correction";
    const double e = fusion_testing::PositionError(f, v.final[k], k);
    early_max_m = std::max(early_max_m, e);
    sum += e * e;
    // Within the pose's own 99.9 % bound (3.7 sigma of its largest axis) of the truth.
    const double sigma = std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(v.final[k].position_covariance).eigenvalues().maxCoeff());
    EXPECT_LT(e, 3.7 * sigma) << name << " keyframe " << k;
  }
  const double early_rmse = early > 0 ? std::sqrt(sum / early) : 0;
  std::printf("%s: %d keyframes, %d answered NOT_INITIALIZED live, final posed %d (%.1f %%); "
              "early keyframes corrected RMSE %.2f m, max %.2f m; whole flight final RMSE %.2f m "
              "(live %.2f m); %d corrected poses in %d Optimize() calls; client vs AllPoses(): %d "
              "keyframes over the report threshold, max %.2f m\n",
              name.c_str(), n, early, final_posed, 100.0 * final_posed / n, early_rmse, early_max_m,
              all.rmse_m, ComputeErrors(f, v.live).rmse_m, v.corrections, v.optimize_calls, stale,
              stale_max_m);
  EXPECT_GT(early, 0) << name;  // the flight does start uninitialised
  EXPECT_GE(final_posed, n * 98 / 100) << name;
  // The early keyframes, at the open end of the trajectory, are nearly as good as the rest of
  // the flight: measured 0.71x / 1.08x / 1.53x its final RMSE in the three flights below.
  EXPECT_LT(early_rmse, 2.0 * all.rmse_m) << name;
}

TEST(SessionFusion, KeyframesAnsweredBeforeInitializationGetCorrected) {
  // GNSS every third keyframe (2 m / 3 m), no registration fixes: the first keyframes wait for
  // three GNSS fixes.
  StreetFlightOptions o;
  o.length_m = 800;
  o.fixes.fraction = 0;
  o.fixes.tilt_sigma_deg = 0;
  o.gnss.every_n = 3;
  ExpectEarlyKeyframesCorrected("street, GNSS only", fusion_testing::MakeStreetFlight(o));
  // A 400 m straight start without gravity: the first street's fixes are collinear.
  o.length_m = 900;
  o.first_straight_m = 400;
  o.wobble_deg = 0;
  ExpectEarlyKeyframesCorrected("400 m straight start, GNSS only",
                                fusion_testing::MakeStreetFlight(o));
  // The same with late registration fixes (30 %, 2 keyframes late) instead of GNSS.
  StreetFlightOptions r;
  r.length_m = 800;
  r.fixes.rotation_sigma_deg = 0;
  r.fixes.tilt_sigma_deg = 0;
  ExpectEarlyKeyframesCorrected("street, late fixes without orientation",
                                fusion_testing::MakeStreetFlight(r));
}

}  // namespace
}  // namespace geoloc
