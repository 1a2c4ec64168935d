// Measurements for issue 5 (LABELS slow): prints the paper-vs-ours tables on the synthetic 2 km
// street flight and on KITTI 09 monocular VO, the outlier and fix-free-gap experiments, and the
// VO edge model comparison; asserts the measured figures (about 1.5x margin, well inside the
// issue's targets) on the synthetic flight and KITTI 09.
// Run: ctest --test-dir build -R fusion/evaluation -V   (CSV: $GEOLOC_FUSION_EVAL_DIR)
// CI runs the short form: the seed sweep over 2 seeds and, of the variants, the Sim(3)-vs-SE(3)
// pair it asserts. GEOLOC_FUSION_EVAL_FULL=1 runs the README's full tables (5 seeds, every
// variant), about 80 s more on one core.
#include "tests/testing/fusion_evaluation.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "tests/testing/data_dir.h"

namespace geoloc::fusion_testing {
namespace {

constexpr char kKittiSet[] = "trajectories_vo_slam/kitti_odom_eval";

FusionOptions Ours() { return FusionOptions(); }

bool FullEvaluation() {
  const char* full = std::getenv("GEOLOC_FUSION_EVAL_FULL");
  return full != nullptr && std::string(full) == "1";
}

// Asserts a measured figure against its bound and records it (RecordProperty: the ctest log
// and --gtest_output=xml), so the next reader sees how close to the bound the code runs. The
// bounds are about 1.5x the figures measured when they were set (in the comment beside each).
void ExpectAtMost(const std::string& name, double measured, double bound) {
  ::testing::Test::RecordProperty(name, std::to_string(measured));
  std::printf("measured %s = %.4g (bound %.4g)\n", name.c_str(), measured, bound);
  EXPECT_LE(measured, bound) << name;
}
FusionOptions Paper() {
  FusionOptions o;
  o.method = FusionMethod::kPaperScale;
  return o;
}

void PrintHeader(const std::string& title) {
  std::printf("\n== %s\n%-34s %6s %7s %8s %7s %7s %11s %5s\n", title.c_str(), "method", "rmse_m",
              "max_m", "head_deg", "scl_med", "scl_p90", "posed/all", "loc");
}

struct Table {
  ErrorStats ours_final, paper_final, ours_stream, paper_stream;
};

Table RunBoth(const std::string& title, const SyntheticFlight& flight, const std::string& csv) {
  const RunResult ours = RunFlight(flight, Ours());
  const RunResult paper = RunFlight(flight, Paper());
  Table t;
  t.paper_stream = ComputeErrors(flight, paper.streaming);
  t.paper_final = ComputeErrors(flight, paper.final);
  t.ours_stream = ComputeErrors(flight, ours.streaming);
  t.ours_final = ComputeErrors(flight, ours.final);
  PrintHeader(title);
  std::printf("%s\n", FormatRow("paper (streaming, unoptimized)", t.paper_stream).c_str());
  std::printf("%s\n", FormatRow("paper (after SE(3) graph)", t.paper_final).c_str());
  std::printf("%s\n", FormatRow("ours (streaming, window)", t.ours_stream).c_str());
  std::printf("%s\n", FormatRow("ours (after full optimization)", t.ours_final).c_str());
  std::printf("fixes %zu, ours used %zu rejected %zu; keyframes %zu\n", flight.fixes.size(),
              ours.stats.fixes_used, ours.stats.fixes_rejected, flight.keyframes.size());
  const char* dir = std::getenv("GEOLOC_FUSION_EVAL_DIR");
  if (dir != nullptr && !csv.empty()) {
    std::filesystem::create_directories(dir);
    std::ofstream out(std::string(dir) + "/" + csv);
    out << "distance_m,paper_stream_m,paper_final_m,ours_stream_m,ours_final_m\n";
    for (size_t k = 0; k < flight.keyframes.size(); ++k) {
      auto err = [&](const std::vector<FusedPose>& p) {
        return p[k].state == PoseState::kNotInitialized
                   ? std::string("")
                   : absl::StrFormat("%.3f", PositionError(flight, p[k], k));
      };
      out << absl::StrFormat("%.1f", flight.distance_m[k]) << "," << err(paper.streaming) << ","
          << err(paper.final) << "," << err(ours.streaming) << "," << err(ours.final) << "\n";
    }
  }
  // Error over distance, every 200 m (the plot, as text).
  std::printf("error over distance (final): d_m paper ours\n");
  double next = 0;
  for (size_t k = 0; k < flight.keyframes.size(); ++k) {
    if (flight.distance_m[k] < next) continue;
    next += 200;
    auto e = [&](const std::vector<FusedPose>& p) {
      return p[k].state == PoseState::kNotInitialized ? -1.0 : PositionError(flight, p[k], k);
    };
    std::printf("  %6.0f %7.2f %7.2f\n", flight.distance_m[k], e(paper.final), e(ours.final));
  }
  return t;
}

TEST(FusionEvaluation, StreetFlight2km) {
  StreetFlightOptions o;
  const SyntheticFlight flight = MakeStreetFlight(o);
  const Table t =
      RunBoth("synthetic 2 km street flight, 30% fixes 1-3 m", flight, "street_2km.csv");
  // Measured 0.74 m, 1.22 m, 0.30 deg, 0.42 % (the targets were 2 m, 5 m, 2 deg, 1 %).
  ExpectAtMost("street2km_rmse_m", t.ours_final.rmse_m, 1.1);
  ExpectAtMost("street2km_max_m", t.ours_final.max_m, 1.8);
  ExpectAtMost("street2km_heading_rmse_deg", t.ours_final.heading_rmse_deg, 0.45);
  ExpectAtMost("street2km_scale_error_median_pct", t.ours_final.scale_error_median_pct, 0.63);
  EXPECT_LT(t.ours_final.rmse_m, t.paper_final.rmse_m);
}

TEST(FusionEvaluation, SeedSweep) {
  // The same flight model with five different seeds (paths, drift signs, noise, fixes).
  std::printf("\n== seed sweep, 2 km street flight (final trajectories)\n");
  std::printf("%-6s %9s %9s %9s %9s %9s %9s\n", "seed", "ours_rmse", "ours_max", "ours_hdg",
              "ours_scl", "papr_rmse", "papr_max");
  double worst_rmse = 0, worst_max = 0;
  const std::vector<uint64_t> seeds =
      FullEvaluation() ? std::vector<uint64_t>{1, 2, 3, 4, 5} : std::vector<uint64_t>{1, 2};
  for (uint64_t seed : seeds) {
    StreetFlightOptions o;
    o.seed = seed;
    const SyntheticFlight flight = MakeStreetFlight(o);
    const ErrorStats ours = ComputeErrors(flight, RunFlight(flight, Ours()).final);
    const ErrorStats paper = ComputeErrors(flight, RunFlight(flight, Paper()).final);
    std::printf("%-6d %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f\n", static_cast<int>(seed), ours.rmse_m,
                ours.max_m, ours.heading_rmse_deg, ours.scale_error_median_pct, paper.rmse_m,
                paper.max_m);
    worst_rmse = std::max(worst_rmse, ours.rmse_m);
    worst_max = std::max(worst_max, ours.max_m);
  }
  ExpectAtMost("seed_sweep_worst_rmse_m", worst_rmse, 1.0);  // measured 0.68 m
  ExpectAtMost("seed_sweep_worst_max_m", worst_max, 2.9);    // measured 1.95 m
}

TEST(FusionEvaluation, Variants) {
  // What each ingredient buys, same flight: VO edge model, fix orientations, IMU tilt, loss.
  StreetFlightOptions o;
  const SyntheticFlight flight = MakeStreetFlight(o);
  StreetFlightOptions no_rot = o;
  no_rot.fixes.rotation_sigma_deg = 0;
  const SyntheticFlight flight_no_rot = MakeStreetFlight(no_rot);
  StreetFlightOptions no_imu = o;
  no_imu.fixes.tilt_sigma_deg = 0;
  const SyntheticFlight flight_no_imu = MakeStreetFlight(no_imu);
  PrintHeader("variants (final / streaming), synthetic 2 km");
  auto row = [](const std::string& name, const SyntheticFlight& f, const FusionOptions& opt) {
    const RunResult r = RunFlight(f, opt);
    std::printf("%s\n", FormatRow(name + " final", ComputeErrors(f, r.final)).c_str());
    std::printf("%s\n", FormatRow(name + " stream", ComputeErrors(f, r.streaming)).c_str());
    return ComputeErrors(f, r.final);
  };
  const ErrorStats sim3 = row("Sim(3) edges", flight, Ours());
  FusionOptions se3 = Ours();
  se3.vo_edge_model = VoEdgeModel::kSe3SegmentScale;
  const ErrorStats se3_stats = row("SE(3)+segment scale", flight, se3);
  if (FullEvaluation()) {
    row("position-only fixes", flight_no_rot, Ours());
    row("no IMU tilt", flight_no_imu, Ours());
    FusionOptions huber = Ours();
    huber.robust_loss = RobustLoss::kHuber;
    row("Huber loss", flight, huber);
  } else {
    std::printf("(position-only fixes, no IMU tilt, Huber loss: GEOLOC_FUSION_EVAL_FULL=1)\n");
  }
  EXPECT_LT(sim3.rmse_m, se3_stats.rmse_m);
}

TEST(FusionEvaluation, GrossOutliers) {
  StreetFlightOptions clean;
  StreetFlightOptions dirty = clean;
  dirty.fixes.outlier_fraction = 0.1;  // same keyframes and noise, 10% replaced 50-500 m off
  const SyntheticFlight a = MakeStreetFlight(clean), b = MakeStreetFlight(dirty);
  int outliers = 0;
  for (const TimedFix& f : b.fixes) outliers += f.outlier;
  const RunResult ours_a = RunFlight(a, Ours()), ours_b = RunFlight(b, Ours());
  PrintHeader(
      absl::StrFormat("10%% gross outliers (%d of %zu fixes, 50-500 m)", outliers, b.fixes.size()));
  const ErrorStats oa = ComputeErrors(a, ours_a.final), ob = ComputeErrors(b, ours_b.final);
  const ErrorStats sa = ComputeErrors(a, ours_a.streaming), sb = ComputeErrors(b, ours_b.streaming);
  if (FullEvaluation()) {
    const RunResult paper_a = RunFlight(a, Paper()), paper_b = RunFlight(b, Paper());
    std::printf("%s\n", FormatRow("paper clean", ComputeErrors(a, paper_a.final)).c_str());
    std::printf("%s\n", FormatRow("paper 10% outliers", ComputeErrors(b, paper_b.final)).c_str());
  }
  std::printf("%s\n", FormatRow("ours clean", oa).c_str());
  std::printf("%s\n", FormatRow("ours 10% outliers", ob).c_str());
  std::printf("%s\n", FormatRow("ours clean (streaming)", sa).c_str());
  std::printf("%s\n", FormatRow("ours 10% outliers (streaming)", sb).c_str());
  std::printf(
      "ours rejected %zu fixes (%d outliers); RMSE change final %+.1f%%, streaming %+.1f%%\n",
      ours_b.stats.fixes_rejected, outliers, 100 * (ob.rmse_m / oa.rmse_m - 1),
      100 * (sb.rmse_m / sa.rmse_m - 1));
  // Measured +2.9 % RMSE with the outliers.
  ExpectAtMost("outliers_rmse_ratio", ob.rmse_m / oa.rmse_m, 1.045);
}

TEST(FusionEvaluation, FixFreeStretch60s) {
  StreetFlightOptions o;
  o.fixes.gap_start_s = 150;
  o.fixes.gap_end_s = 210;
  const SyntheticFlight flight = MakeStreetFlight(o);
  const RunResult r = RunFlight(flight, Ours());
  const RunResult p = RunFlight(flight, Paper());
  const ErrorStats before = ComputeErrors(flight, r.streaming, 0, 290);
  std::printf("\n== 60 s without fixes (t = 150..210 s, %.0f m), streaming output\n",
              o.speed_mps * 60);
  std::printf("pre-gap streaming RMSE %.2f m\n  t_s   ours_err  ours_sigma  state      paper_err\n",
              before.rmse_m);
  for (size_t k = 0; k < flight.keyframes.size(); ++k) {
    const double t = flight.keyframes[k].timestamp_s;
    if (t < 140 || t > 225 || std::fmod(t, 5.0) != 0) continue;
    const FusedPose& q = r.streaming[k];
    std::printf("  %5.0f %8.2f %10.2f  %-10s %9.2f\n", t, PositionError(flight, q, k),
                std::sqrt(q.position_covariance.trace()), PoseStateName(q.state),
                PositionError(flight, p.streaming[k], k));
  }
  // Recovery: the newest pose right after the 1st, 2nd, 3rd fix delivered after the gap.
  int seen = 0;
  double after_third = 1e9;
  for (const TimedFix& f : flight.fixes) {
    const int k = f.deliver_after + 1;
    if (flight.keyframes[f.deliver_after].timestamp_s < o.fixes.gap_end_s ||
        k >= static_cast<int>(flight.keyframes.size()))
      continue;
    if (++seen > 3) break;
    after_third = PositionError(flight, r.streaming[k], k);
    std::printf("after post-gap fix %d: ours %.2f m (%s), paper %.2f m\n", seen, after_third,
                PoseStateName(r.streaming[k].state), PositionError(flight, p.streaming[k], k));
  }
  const ErrorStats gap_final = ComputeErrors(flight, r.final, 300, 420);
  std::printf("%s\n", FormatRow("ours final, gap keyframes", gap_final).c_str());
  ExpectAtMost("after_third_post_gap_fix_m", after_third, 1.15);  // measured 0.77 m
}

TEST(FusionEvaluation, Kitti09MonocularVo) {
  const auto kitti = testing::RealDataDir(kKittiSet);
  if (!kitti) GTEST_SKIP() << testing::RealDataMissing(kKittiSet) << " (no real-VO table)";
  const std::string gt = (*kitti / "gt_poses/09.txt").string();
  const std::string vo = (*kitti / "example_0_mono_7dof/09.txt").string();
  ASSERT_TRUE(std::filesystem::exists(gt)) << gt;
  ASSERT_TRUE(std::filesystem::exists(vo)) << vo;
  FixOptions fixes;
  absl::StatusOr<SyntheticFlight> flight = LoadKittiFlight(gt, vo, 2, fixes, 9);
  ASSERT_TRUE(flight.ok()) << flight.status();
  std::printf("\nKITTI 09: %zu keyframes, %.0f m, monocular VO (real scale drift)\n",
              flight->keyframes.size(), flight->distance_m.back());
  const Table t =
      RunBoth("KITTI 09 mono VO + simulated fixes (30%, 1-3 m)", *flight, "kitti09.csv");
  fixes.outlier_fraction = 0.1;
  absl::StatusOr<SyntheticFlight> dirty = LoadKittiFlight(gt, vo, 2, fixes, 9);
  ASSERT_TRUE(dirty.ok());
  PrintHeader("KITTI 09 with 10% gross outliers");
  std::printf("%s\n",
              FormatRow("paper", ComputeErrors(*dirty, RunFlight(*dirty, Paper()).final)).c_str());
  const ErrorStats ob = ComputeErrors(*dirty, RunFlight(*dirty, Ours()).final);
  std::printf("%s\n", FormatRow("ours", ob).c_str());
  FusionOptions se3 = Ours();
  se3.vo_edge_model = VoEdgeModel::kSe3SegmentScale;
  std::printf("%s\n", FormatRow("ours, SE(3)+segment scale (clean)",
                                ComputeErrors(*flight, RunFlight(*flight, se3).final))
                          .c_str());
  EXPECT_LT(t.ours_final.rmse_m, t.paper_final.rmse_m);
  // Measured 0.97 m clean, 1.00 m with 10 % outliers (ratio 1.03).
  ExpectAtMost("kitti09_rmse_m", t.ours_final.rmse_m, 1.45);
  ExpectAtMost("kitti09_outliers_rmse_m", ob.rmse_m, 1.5);
  ExpectAtMost("kitti09_outliers_rmse_ratio", ob.rmse_m / t.ours_final.rmse_m, 1.05);
}

}  // namespace
}  // namespace geoloc::fusion_testing
