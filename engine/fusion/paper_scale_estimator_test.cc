// Equation (3) against a brute-force minimisation of equation (2), and the scale-chosen /
// scale-reset rule of seed 000 section 4.2; plus the interval alignment built on them.
#include "engine/fusion/paper_scale_estimator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/fusion/paper_alignment.h"

namespace geoloc {
namespace {

// min over mu of eq. (2) for a fixed lambda, by ternary search on each mu_i (no closed form).
double ProfileByBruteForce(const std::vector<double>& ds, const std::vector<double>& dg,
                           double lambda, double ss, double sg) {
  std::vector<double> mu(ds.size());
  for (size_t i = 0; i < ds.size(); ++i) {
    double lo = -10 * (ds[i] + dg[i]) - 1, hi = 10 * (ds[i] + dg[i]) + 1;
    auto f = [&](double m) {
      return PaperNegativeLogLikelihood({ds[i]}, {dg[i]}, {m}, lambda, ss, sg);
    };
    for (int it = 0; it < 200; ++it) {
      const double a = lo + (hi - lo) / 3, b = hi - (hi - lo) / 3;
      (f(a) < f(b) ? hi : lo) = (f(a) < f(b) ? b : a);
    }
    mu[i] = 0.5 * (lo + hi);
  }
  return PaperNegativeLogLikelihood(ds, dg, mu, lambda, ss, sg);
}

TEST(MaximumLikelihoodScale, MatchesBruteForceMinimumOfEquation2) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 1);
  std::uniform_real_distribution<double> dist(5, 80);
  for (const auto& [lambda_true, ss, sg] : std::vector<std::tuple<double, double, double>>{
           {0.3, 0.05, 3}, {2.5, 0.5, 1}, {1.0, 2, 2}}) {
    std::vector<double> ds, dg;
    double sum_ss = 0, sum_gg = 0, sum_sg = 0;
    for (int i = 0; i < 12; ++i) {
      const double mu = dist(rng);
      ds.push_back(lambda_true * mu + ss * noise(rng));
      dg.push_back(mu + sg * noise(rng));
      sum_ss += ds.back() * ds.back();
      sum_gg += dg.back() * dg.back();
      sum_sg += ds.back() * dg.back();
    }
    const double lambda_star = MaximumLikelihoodScale(sum_ss, sum_gg, sum_sg, ss, sg);
    // Brute force over lambda: a coarse grid, then successive refinement around the best.
    double best = 0, best_cost = 1e300, lo = 0.01, hi = 10;
    for (int round = 0; round < 6; ++round) {
      const double step = (hi - lo) / 200;
      for (double l = lo; l <= hi; l += step) {
        const double c = ProfileByBruteForce(ds, dg, l, ss, sg);
        if (c < best_cost) best_cost = c, best = l;
      }
      lo = std::max(1e-4, best - 2 * step);
      hi = best + 2 * step;
    }
    EXPECT_NEAR(lambda_star, best, 1e-6 * lambda_true + 1e-9) << "lambda_true " << lambda_true;
    EXPECT_LE(ProfileByBruteForce(ds, dg, lambda_star, ss, sg), best_cost + 1e-9);
    EXPECT_NEAR(lambda_star, lambda_true, 0.1 * lambda_true);
  }
}

TEST(MaximumLikelihoodScale, ExactForNoiseFreePairs) {
  const double lambda = 0.37;
  double s_ss = 0, s_gg = 0, s_sg = 0;
  for (double d : {10.0, 25.0, 40.0}) {
    s_ss += lambda * d * lambda * d;
    s_gg += d * d;
    s_sg += lambda * d * d;
  }
  EXPECT_NEAR(MaximumLikelihoodScale(s_ss, s_gg, s_sg, 0.1, 2.0), lambda, 1e-12);
  EXPECT_EQ(MaximumLikelihoodScale(1, 1, 0, 0.1, 2.0), 0);
}

TEST(PaperScaleEstimator, ChoosesWhenThreeEstimatesAgreeAndResetsWhenScaleChanges) {
  PaperScaleOptions o;  // r_in 0.04, r_out 0.02 as in the paper
  PaperScaleEstimator est(o);
  EXPECT_EQ(est.AddPair(20, 20), PaperScaleEstimator::Event::kNone);
  EXPECT_EQ(est.AddPair(30.3, 30), PaperScaleEstimator::Event::kNone);  // only two estimates
  EXPECT_FALSE(est.has_chosen_scale());
  EXPECT_EQ(est.AddPair(39.8, 40), PaperScaleEstimator::Event::kChosen);
  EXPECT_NEAR(est.chosen_scale(), 1.0, 0.01);
  EXPECT_LE(est.last_ratio(), o.r_in);
  EXPECT_EQ(est.AddPair(50.1, 50), PaperScaleEstimator::Event::kNone);
  // The VO scale jumps by 30 %: sigma/mean of the last three reaches r_out -> scale-reset.
  PaperScaleEstimator::Event e = PaperScaleEstimator::Event::kNone;
  int pairs = 0;
  while (e == PaperScaleEstimator::Event::kNone && pairs < 10) {
    e = est.AddPair(1.3 * 60, 60);
    ++pairs;
  }
  EXPECT_EQ(e, PaperScaleEstimator::Event::kReset);
  EXPECT_TRUE(est.searching());
  EXPECT_EQ(est.pairs_since_reset(), 0);
  EXPECT_NEAR(est.chosen_scale(), 1.0, 0.01);  // kept until a new one is chosen
  // Estimation restarts from the next pair and chooses the new scale after three more.
  EXPECT_EQ(est.AddPair(1.3 * 20, 20), PaperScaleEstimator::Event::kNone);
  EXPECT_EQ(est.AddPair(1.3 * 30, 30), PaperScaleEstimator::Event::kNone);
  EXPECT_EQ(est.AddPair(1.3 * 40, 40), PaperScaleEstimator::Event::kChosen);
  EXPECT_NEAR(est.chosen_scale(), 1.3, 1e-3);
  EXPECT_EQ(est.AddPair(-1, 5), PaperScaleEstimator::Event::kNone);
}

TEST(PaperIntervals, AlignsAtTheChoosingFixAndIgnoresArrivalOrder) {
  // Straight flight east, VO = 2 units per metre in a rotated frame.
  const Eigen::Quaterniond vo_from_enu(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  std::vector<PaperFixSample> samples;
  for (int i = 0; i < 8; ++i) {
    PaperFixSample s;
    s.keyframe = 10 * i;
    s.point_in_enu = Eigen::Vector3d(25.0 * i, 0.3 * i * i, 40);
    s.point_in_vo = 2.0 * (vo_from_enu * s.point_in_enu) + Eigen::Vector3d(1, 2, 3);
    s.enu_from_vo_rotation = vo_from_enu.inverse();
    samples.push_back(s);
  }
  PaperScaleOptions o;
  const std::vector<PaperInterval> a = ComputePaperIntervals(samples, o);
  std::reverse(samples.begin(), samples.end());
  const std::vector<PaperInterval> b = ComputePaperIntervals(samples, o);
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a[0].chosen_keyframe, 30);  // third pair = fourth fix
  EXPECT_NEAR(a[0].lambda, 2.0, 1e-9);
  EXPECT_NEAR(a[0].enu_from_vo.scale, 0.5, 1e-9);
  EXPECT_EQ(a[0].chosen_keyframe, b[0].chosen_keyframe);
  const Eigen::Vector3d p = samples[2].point_in_vo;
  EXPECT_NEAR((a[0].enu_from_vo * p - samples[2].point_in_enu).norm(), 0, 1e-9);
  EXPECT_EQ(PaperIntervalFor(a, 0), &a[0]);
}

}  // namespace
}  // namespace geoloc
