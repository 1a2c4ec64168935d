// VO path correction: a path whose VO drift follows the correction's own model (log scale and
// tilt rotation vector linear between the observed keyframes) is recovered exactly; bad input
// is an error.
#include "engine/localization/markers/vo_path_correction.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>

#include <gtest/gtest.h>

namespace geoloc {
namespace {

Eigen::Quaterniond Rot(const Eigen::Vector3d& w) {
  const double a = w.norm();
  return a < 1e-15 ? Eigen::Quaterniond::Identity() : Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

struct Path {
  std::vector<Rigid3d> metric, vo;
};

// True metric path (a wobbly walk); VO = steps divided by s(k - 1/2) and rotated by
// C(k - 1/2)^-1, s log-linear from s0 at k0 to s1 at k1 (constant outside), C linear in its
// rotation vector from 0 at k0 to w1 at k1; VO rotations R_vo = C(k)^-1 R.
Path MakePath(int n, int k0, int k1, double s0, double s1, const Eigen::Vector3d& w1) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  auto t = [&](double x) { return std::clamp((x - k0) / double(k1 - k0), 0.0, 1.0); };
  auto s = [&](double x) { return std::exp((1 - t(x)) * std::log(s0) + t(x) * std::log(s1)); };
  auto c = [&](double x) { return Rot(t(x) * w1); };
  Path p;
  Eigen::Vector3d pos(1, 2, 1.4);
  for (int k = 0; k < n; ++k) {
    if (k > 0) pos += Eigen::Vector3d(0.02 * g(rng), 0.12, 0.01 * g(rng));
    p.metric.emplace_back(Rot(Eigen::Vector3d(0.05 * g(rng), 0.05 * g(rng), 0.3)), pos);
  }
  // VO anchored at k0 with centre metric / s0 there.
  p.vo.resize(n);
  p.vo[k0].translation = p.metric[k0].translation / s0;
  for (int k = k0 + 1; k < n; ++k) {
    const double mid = k - 0.5;
    p.vo[k].translation = p.vo[k - 1].translation +
                          (c(mid).inverse() * (p.metric[k].translation - p.metric[k - 1].translation)) / s(mid);
  }
  for (int k = k0 - 1; k >= 0; --k) {
    const double mid = k + 0.5;
    p.vo[k].translation = p.vo[k + 1].translation +
                          (c(mid).inverse() * (p.metric[k].translation - p.metric[k + 1].translation)) / s(mid);
  }
  for (int k = 0; k < n; ++k) p.vo[k].rotation = (c(k).inverse() * p.metric[k].rotation).normalized();
  return p;
}

TEST(VoPathCorrectionTest, ModelDriftIsRemovedExactly) {
  const int k0 = 10, k1 = 90;
  const Eigen::Vector3d w1(0.01, -0.008, 0);
  const Path p = MakePath(120, k0, k1, 1.3, 1.1, w1);
  std::vector<ScaleSample> scales;
  for (int k = 0; k <= k0; ++k) scales.push_back({k, 1.3});  // up to k0
  for (int k = 90; k < 110; ++k) scales.push_back({k, 1.1});
  auto corrected = CorrectVoPath(p.vo, k0, scales, {{k0, Eigen::Quaterniond::Identity()}, {k1, Rot(w1)}});
  ASSERT_TRUE(corrected.ok()) << corrected.status();
  EXPECT_NEAR(corrected->anchor_scale, 1.3, 1e-12);
  double worst_t = 0, worst_r = 0;
  for (size_t k = 0; k < p.vo.size(); ++k) {
    worst_t = std::max(worst_t, (corrected->metric_from_cam[k].translation - p.metric[k].translation).norm());
    worst_r = std::max(worst_r, corrected->metric_from_cam[k].rotation.angularDistance(p.metric[k].rotation));
  }
  EXPECT_LT(worst_t, 1e-9);
  EXPECT_LT(worst_r, 1e-9);
  // Without the correction (one scale, no tilt) the far end is off by decimetres.
  auto one_scale = CorrectVoPath(p.vo, k0, {{k0, 1.3}}, {});
  ASSERT_TRUE(one_scale.ok());
  EXPECT_GT((one_scale->metric_from_cam[110].translation - p.metric[110].translation).norm(), 0.5);
}

TEST(VoPathCorrectionTest, BadInputIsAnError) {
  const Path p = MakePath(20, 2, 15, 1, 1, Eigen::Vector3d::Zero());
  EXPECT_FALSE(CorrectVoPath({}, 0, {{0, 1}}, {}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 20, {{0, 1}}, {}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {}, {}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {{25, 1}}, {}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {{3, -1}}, {}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {{3, 1}}, {{30, Eigen::Quaterniond::Identity()}}).ok());
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {{3, 1}}, {{3, Eigen::Quaterniond(2, 0, 0, 0)}}).ok());
  VoPathCorrectionOptions bad;
  bad.scale_half_window = -1;
  EXPECT_FALSE(CorrectVoPath(p.vo, 0, {{3, 1}}, {}, bad).ok());
}

// The smoother against the dense normal equations solved by Eigen (no robust rounds), a
// gap between two observed stretches interpolated linearly, a gross outlier down-weighted.
TEST(LogScaleSmootherTest, MatchesDenseLeastSquaresAndBridgesGaps) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  const int n = 60;
  std::vector<LogScaleObservation> obs;
  for (int k = 0; k < 12; ++k) obs.push_back({k, 0.1 + 0.02 * g(rng), 0.02 + 0.01 * k});
  for (int k = 45; k < 55; ++k) obs.push_back({k, -0.05 + 0.02 * g(rng), 0.03});
  obs.push_back({50, -0.04, 0.01});  // two at one keyframe
  LogScaleSmootherOptions options;
  options.walk_sigma = 0.004;
  options.robust_rounds = 0;
  auto x = SmoothLogScale(n, obs, options);
  ASSERT_TRUE(x.ok()) << x.status();
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  const double q = 1 / (options.walk_sigma * options.walk_sigma);
  for (int k = 0; k + 1 < n; ++k) {
    a(k, k) += q, a(k + 1, k + 1) += q, a(k, k + 1) -= q, a(k + 1, k) -= q;
  }
  for (const auto& o : obs) {
    a(o.keyframe, o.keyframe) += 1 / (o.sigma * o.sigma);
    b(o.keyframe) += o.log_scale / (o.sigma * o.sigma);
  }
  const Eigen::VectorXd dense = a.ldlt().solve(b);
  for (int k = 0; k < n; ++k) EXPECT_NEAR((*x)[k], dense(k), 1e-9) << k;
  // Linear across the unobserved keyframes 12 .. 44, constant beyond the last observation.
  for (int k = 13; k < 44; ++k) {
    const double t = (k - 11.0) / (45.0 - 11.0);
    EXPECT_NEAR((*x)[k], (1 - t) * (*x)[11] + t * (*x)[45], 1e-9) << k;
  }
  for (int k = 55; k < n; ++k) EXPECT_NEAR((*x)[k], (*x)[54], 1e-12);
  // A gross outlier moves the robust estimate far less than the plain one.
  std::vector<LogScaleObservation> with_outlier = obs;
  with_outlier.push_back({6, 0.6, 0.02});
  auto plain = SmoothLogScale(n, with_outlier, options);
  options.robust_rounds = 3;
  auto robust = SmoothLogScale(n, with_outlier, options);
  ASSERT_TRUE(plain.ok() && robust.ok());
  EXPECT_GT(std::abs((*plain)[6] - (*x)[6]), 0.02);
  EXPECT_LT(std::abs((*robust)[6] - (*x)[6]), 0.3 * std::abs((*plain)[6] - (*x)[6]));
}

TEST(LogScaleSmootherTest, BadInputIsAnError) {
  EXPECT_FALSE(SmoothLogScale(0, {{0, 0, 0.1}}).ok());
  EXPECT_FALSE(SmoothLogScale(5, {}).ok());
  EXPECT_FALSE(SmoothLogScale(5, {{5, 0, 0.1}}).ok());
  EXPECT_FALSE(SmoothLogScale(5, {{1, 0, 0}}).ok());
  EXPECT_FALSE(SmoothLogScale(5, {{1, NAN, 0.1}}).ok());
  LogScaleSmootherOptions bad;
  bad.walk_sigma = 0;
  EXPECT_FALSE(SmoothLogScale(5, {{1, 0, 0.1}}, bad).ok());
}

}  // namespace
}  // namespace geoloc
