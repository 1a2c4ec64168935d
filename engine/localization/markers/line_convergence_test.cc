// Multiple line convergence against a brute-force minimisation of eq. 9, on noisy rays with
// outliers (robust vs plain), covariance consistency, and the near-parallel refusal.
#include "engine/localization/markers/line_convergence.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include <gtest/gtest.h>

namespace geoloc {
namespace {

// Minimises SumSquaredRayDistances by a shrinking dense grid (no derivatives, no solver).
Eigen::Vector3d BruteForceMinimum(const std::vector<Ray>& rays, Eigen::Vector3d centre,
                                  double half_width) {
  for (int level = 0; level < 40; ++level) {
    Eigen::Vector3d best = centre;
    double best_cost = SumSquaredRayDistances(rays, centre);
    const int k = 6;
    for (int i = -k; i <= k; ++i)
      for (int j = -k; j <= k; ++j)
        for (int l = -k; l <= k; ++l) {
          const Eigen::Vector3d q = centre + half_width / k * Eigen::Vector3d(i, j, l);
          const double c = SumSquaredRayDistances(rays, q);
          if (c < best_cost) {
            best_cost = c;
            best = q;
          }
        }
    centre = best;
    half_width *= 0.5;
  }
  return centre;
}

// Rays from cameras on an arc towards `target`, each direction perturbed by `angle_sigma` rad;
// the first `outliers` rays point at random places instead.
std::vector<Ray> MakeRays(const Eigen::Vector3d& target, int count, double angle_sigma,
                          int outliers, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0, angle_sigma);
  std::uniform_real_distribution<double> uniform(-1, 1);
  std::vector<Ray> rays;
  for (int i = 0; i < count; ++i) {
    const double t = static_cast<double>(i) / std::max(1, count - 1);
    Ray r;
    r.origin = Eigen::Vector3d(-4 + 8 * t, -6 + 2 * std::sin(3 * t), 1.5 + 0.3 * t);
    Eigen::Vector3d d = (target - r.origin).normalized();
    if (i < outliers) {
      d = (target + Eigen::Vector3d(3 * uniform(rng), 3 * uniform(rng), uniform(rng)) - r.origin)
              .normalized();
    }
    const Eigen::Vector3d u = d.unitOrthogonal(), v = d.cross(u);
    r.direction = (d + noise(rng) * u + noise(rng) * v).normalized() * (1 + i % 3);  // any length
    rays.push_back(r);
  }
  return rays;
}

TEST(LineConvergenceTest, LeastSquaresMatchesBruteForce) {
  std::mt19937_64 rng(3);
  const Eigen::Vector3d target(0.5, 2.0, 0.1);
  const std::vector<Ray> rays = MakeRays(target, 12, 0.02, 0, rng);
  auto ls = LeastSquaresRayPoint(rays);
  ASSERT_TRUE(ls.ok());
  const Eigen::Vector3d brute = BruteForceMinimum(rays, Eigen::Vector3d::Zero(), 8.0);
  EXPECT_LT((*ls - brute).norm(), 1e-6) << ls->transpose() << " vs " << brute.transpose();
  EXPECT_LE(SumSquaredRayDistances(rays, *ls), SumSquaredRayDistances(rays, brute) + 1e-12);
  // The plain options of ConvergeRays are eq. 14 exactly.
  LineConvergenceOptions plain;
  plain.loss = RayLoss::kNone;
  plain.angular_residuals = false;
  plain.ransac_iterations = 0;
  auto converged = ConvergeRays(rays, plain);
  ASSERT_TRUE(converged.ok()) << converged.status();
  EXPECT_LT((converged->point - *ls).norm(), 1e-9);
  EXPECT_EQ(converged->inlier_count, 12);
}

TEST(LineConvergenceTest, ExactRaysMeetAtTheTarget) {
  std::mt19937_64 rng(1);
  const Eigen::Vector3d target(-1, 3, 0);
  auto result = ConvergeRays(MakeRays(target, 5, 0, 0, rng));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_LT((result->point - target).norm(), 1e-9);
  for (double r : result->residuals) EXPECT_LT(std::abs(r), 1e-9);
}

TEST(LineConvergenceTest, RobustAgainstOutliersWherePlainFails) {
  const Eigen::Vector3d target(0.3, 1.0, 0.0);
  double robust_err = 0, plain_err = 0, huber_err = 0;
  int flagged = 0, trials = 30;
  for (int trial = 0; trial < trials; ++trial) {
    std::mt19937_64 rng(100 + trial);
    const std::vector<Ray> rays = MakeRays(target, 40, 0.003, 12, rng);  // 30% outliers
    LineConvergenceOptions options;
    options.seed = trial;
    auto result = ConvergeRays(rays, options);
    ASSERT_TRUE(result.ok()) << result.status();
    robust_err += (result->point - target).norm() / trials;
    for (int i = 0; i < 12; ++i) flagged += !result->inliers[i];
    for (int i = 12; i < 40; ++i) EXPECT_TRUE(result->inliers[i]);
    // Huber (not redescending) only bounds the outliers' pull: 10% contamination.
    std::mt19937_64 rng2(500 + trial);
    const std::vector<Ray> fewer = MakeRays(target, 40, 0.003, 4, rng2);
    options.loss = RayLoss::kHuber;
    auto huber = ConvergeRays(fewer, options);
    ASSERT_TRUE(huber.ok()) << huber.status();
    huber_err = std::max(huber_err, (huber->point - target).norm());
    plain_err += (*LeastSquaresRayPoint(rays) - target).norm() / trials;
  }
  std::printf("measured mean error Cauchy %.4f m (bound 0.026), plain %.3f m; outliers flagged "
              "%d of %d (bound 0.9); worst Huber at 10%% outliers %.3f m (bound 0.1)\n",
              robust_err, plain_err, flagged, 12 * trials, huber_err);
  EXPECT_LT(robust_err, 0.026);
  EXPECT_GT(plain_err, 5 * robust_err);
  EXPECT_GE(flagged, 12 * trials * 90 / 100);
  EXPECT_LT(huber_err, 0.1);
}

// Mean NEES of the covariance over noisy inlier-only trials is about 3 (3 dof).
TEST(LineConvergenceTest, CovarianceIsConsistent) {
  const Eigen::Vector3d target(0.0, 2.0, 0.0);
  double nees = 0;
  const int trials = 300;
  for (int trial = 0; trial < trials; ++trial) {
    std::mt19937_64 rng(1000 + trial);
    auto result = ConvergeRays(MakeRays(target, 20, 0.004, 0, rng));
    ASSERT_TRUE(result.ok());
    const Eigen::Vector3d e = result->point - target;
    nees += e.dot(result->covariance.inverse() * e) / trials;
  }
  std::printf("measured mean NEES %.2f (bounds 2.2 .. 4.2, ideal 3)\n", nees);
  EXPECT_GT(nees, 2.2);
  EXPECT_LT(nees, 4.2);
}

TEST(LineConvergenceTest, RefusesNearParallelRaysAndReportsConditioning) {
  // Two rays 30 degrees apart meeting at the origin.
  const double a = 30 * M_PI / 180;
  std::vector<Ray> rays = {{Eigen::Vector3d(0, -5, 0), Eigen::Vector3d(0, 1, 0)},
                           {Eigen::Vector3d(-5 * std::sin(a), -5 * std::cos(a), 0),
                            Eigen::Vector3d(std::sin(a), std::cos(a), 0)}};
  auto ok = ConvergeRays(rays);
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_NEAR(ok->max_baseline_angle_rad, a, 1e-9);
  EXPECT_LT(ok->point.norm(), 1e-9);
  EXPECT_GT(ok->min_eigenvalue, 0);
  // 0.5 degrees apart: refused with the default 2-degree minimum.
  const double b = 0.5 * M_PI / 180;
  rays[1] = {Eigen::Vector3d(-5 * std::sin(b), -5 * std::cos(b), 0),
             Eigen::Vector3d(std::sin(b), std::cos(b), 0)};
  rays.push_back({Eigen::Vector3d(0, -8, 0), Eigen::Vector3d(0, 1, 0)});
  auto refused = ConvergeRays(rays);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition) << refused.status();
  LineConvergenceOptions loose;
  loose.min_baseline_angle_deg = 0.1;
  EXPECT_TRUE(ConvergeRays(rays, loose).ok());
}

TEST(LineConvergenceTest, RefusesAPointBehindTheCameras) {
  // Rays diverging from a common point: their lines meet behind both cameras.
  std::vector<Ray> rays = {{Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 0.1, 0)},
                           {Eigen::Vector3d(1, 0, 0.1), Eigen::Vector3d(1, -0.1, 0.1)},
                           {Eigen::Vector3d(1, 0.1, 0), Eigen::Vector3d(1, 0.1, -0.1)}};
  for (Ray& r : rays) r.origin = r.direction.normalized() * 2;  // lines all through (0,0,0)
  LineConvergenceOptions options;
  options.loss = RayLoss::kNone;
  EXPECT_EQ(ConvergeRays(rays, options).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(LineConvergenceTest, BadInputAndSeededDeterminism) {
  EXPECT_EQ(ConvergeRays({}).status().code(), absl::StatusCode::kInvalidArgument);
  std::vector<Ray> rays = {{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()},
                           {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)}};
  EXPECT_EQ(ConvergeRays(rays).status().code(), absl::StatusCode::kInvalidArgument);
  LineConvergenceOptions bad;
  bad.min_rays = 1;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  std::mt19937_64 rng(5);
  const std::vector<Ray> noisy = MakeRays(Eigen::Vector3d(0, 1, 0), 30, 0.01, 8, rng);
  auto a = ConvergeRays(noisy), b = ConvergeRays(noisy);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->point, b->point);
}

}  // namespace
}  // namespace geoloc
