// VO drift statistics: the scale measured from the simulated VO against the truth drifts by
// the configured %/100 m, the rotation random walk has the configured spread, resets happen
// at the configured rate, and map points are consistent with the VO poses.
#include "tests/sim/vo_sim.h"

#include <cmath>

#include <gtest/gtest.h>

namespace geoloc::sim {
namespace {

// A 5 km wavy trajectory with 10 m steps, camera looking forward-down.
std::vector<Rigid3d> Trajectory(int n = 500) {
  std::vector<Rigid3d> poses;
  for (int i = 0; i < n; ++i) {
    const double s = 10.0 * i;
    Rigid3d p;
    p.translation = Eigen::Vector3d(s, 30 * std::sin(s / 300), 40 + 5 * std::sin(s / 200));
    p.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.2 * std::sin(s / 300), Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(-2.0, Eigen::Vector3d::UnitX()));
    poses.push_back(p);
  }
  return poses;
}

TEST(VoSimTest, ScaleDriftMatchesConfiguredRate) {
  VoOptions o;
  o.scale_drift_pct_per_100m = 2.0;
  o.scale_walk_pct_per_sqrt100m = 0.1;
  o.translation_noise = 0.002;
  const std::vector<Rigid3d> truth = Trajectory();
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Rng rng(seed);
    const VoTrack vo = SimulateVo(truth, o, rng);
    ASSERT_EQ(vo.segments.size(), 1u);
    // Least-squares slope of log(|VO step| / |true step|) against distance.
    double sx = 0, sy = 0, sxx = 0, sxy = 0, dist = 0;
    int n = 0;
    for (size_t i = 1; i < truth.size(); ++i) {
      const double true_step = (truth[i].translation - truth[i - 1].translation).norm();
      const Eigen::Vector3d c0 = vo.vo_from_cam[i - 1].translation, c1 = vo.vo_from_cam[i].translation;
      const double ratio = std::log((c1 - c0).norm() / true_step);
      dist += true_step;
      sx += dist; sy += ratio; sxx += dist * dist; sxy += dist * ratio; ++n;
    }
    const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);  // per metre
    const double measured_pct_per_100m = 100.0 * 100.0 * slope;
    EXPECT_NEAR(std::abs(measured_pct_per_100m), 2.0, 0.2) << "seed " << seed;
    EXPECT_NEAR(measured_pct_per_100m * vo.segments[0].drift_sign, 2.0, 0.2);
  }
}

TEST(VoSimTest, RotationRandomWalkHasConfiguredSpread) {
  VoOptions o;
  o.scale_drift_pct_per_100m = 0;
  o.rotation_walk_deg_per_sqrt100m = 0.5;
  const std::vector<Rigid3d> truth = Trajectory(101);  // 1 km
  double sum_sq = 0;
  const int runs = 300;
  for (int r = 0; r < runs; ++r) {
    Rng rng(1000 + r);
    const VoTrack vo = SimulateVo(truth, o, rng);
    // Relative rotation between first and last frame, VO vs truth.
    const Eigen::Quaterniond vo_rel = vo.vo_from_cam.front().rotation.inverse() * vo.vo_from_cam.back().rotation;
    const Eigen::Quaterniond true_rel = truth.front().rotation.inverse() * truth.back().rotation;
    const double angle = Eigen::AngleAxisd(true_rel.inverse() * vo_rel).angle();
    sum_sq += angle * angle;
  }
  const double rms_deg = std::sqrt(sum_sq / runs) * 180.0 / M_PI;
  const double expected = 0.5 * std::sqrt(3.0 * 10.0);  // 3 axes, 1000 m = 10 x 100 m
  EXPECT_NEAR(rms_deg, expected, 0.12 * expected);
}

TEST(VoSimTest, ResetsStartNewSegmentsAtTheConfiguredRate) {
  VoOptions o;
  o.resets_per_km = 2.0;
  const std::vector<Rigid3d> truth = Trajectory(1000);  // 10 km -> ~20 resets
  Rng rng(7);
  const VoTrack vo = SimulateVo(truth, o, rng);
  EXPECT_GE(vo.segments.size(), 10u);
  EXPECT_LE(vo.segments.size(), 35u);
  for (size_t k = 1; k < vo.segments.size(); ++k) {
    const int f = vo.segments[k].first_frame;
    EXPECT_EQ(vo.segment[f], static_cast<int>(k));
    EXPECT_EQ(vo.segment[f - 1], static_cast<int>(k) - 1);
    EXPECT_GE(vo.segments[k].vo_from_enu.scale, o.min_initial_scale);
  }
}

TEST(VoSimTest, MapPointsAreConsistentWithVoPoses) {
  const std::vector<Rigid3d> truth = Trajectory(50);
  Rng rng(3);
  const VoTrack vo = SimulateVo(truth, VoOptions{}, rng);
  const Eigen::Vector3d x(250, 10, 0);  // a ground point
  for (int i : {0, 20, 49}) {
    const Eigen::Vector3d in_vo_cam = vo.vo_from_cam[i].Inverse() * vo.ToVo(i, truth[i], x);
    const Eigen::Vector3d in_true_cam = truth[i].Inverse() * x;
    EXPECT_NEAR((in_vo_cam / vo.scale[i] - in_true_cam).norm(), 0.0, 1e-6);
  }
}

}  // namespace
}  // namespace geoloc::sim
