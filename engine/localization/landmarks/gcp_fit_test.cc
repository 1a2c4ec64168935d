// FitGcps: exact recovery of a known affine / homography, each refusal (too few, collinear,
// ill-conditioned, residual), and the leverage growing away from the points.
#include "engine/localization/landmarks/gcp_fit.h"

#include <random>

#include <gtest/gtest.h>

namespace geoloc {
namespace {

Eigen::Matrix3d KnownAffine() {
  Eigen::Matrix3d m;
  m << 0.8, -0.3, 512.0, 0.25, -0.9, 2048.0, 0, 0, 1;
  return m;
}

std::vector<Eigen::Vector2d> Apply(const Eigen::Matrix3d& m, const std::vector<Eigen::Vector2d>& p) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& x : p) out.push_back((m * x.homogeneous()).hnormalized());
  return out;
}

TEST(GcpFit, RecoversAffineExactly) {
  const std::vector<Eigen::Vector2d> src = {{0, 0}, {300, 10}, {20, 250}, {310, 260}};
  auto fit = FitGcps(src, Apply(KnownAffine(), src), GcpFitOptions());
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_LT((fit->target_from_source - KnownAffine()).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(fit->max_residual, 1e-8);
  EXPECT_GT(fit->spread_ratio, 0.5);
}

TEST(GcpFit, RecoversHomography) {
  Eigen::Matrix3d h;
  h << 1.1, 0.2, 30, -0.1, 0.9, 50, 1e-4, -2e-4, 1;
  const std::vector<Eigen::Vector2d> src = {{0, 0}, {400, 0}, {400, 300}, {0, 300}, {200, 120}};
  GcpFitOptions o;
  o.homography = true;
  auto fit = FitGcps(src, Apply(h, src), o);
  ASSERT_TRUE(fit.ok()) << fit.status();
  EXPECT_LT((fit->target_from_source - h).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(GcpFit, RefusesTooFewCollinearAndBadResidual) {
  const Eigen::Matrix3d m = KnownAffine();
  std::vector<Eigen::Vector2d> two = {{0, 0}, {100, 0}};
  auto few = FitGcps(two, Apply(m, two), GcpFitOptions());
  EXPECT_EQ(few.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(few.status().message().find("at least 3"), std::string::npos) << few.status();
  std::vector<Eigen::Vector2d> line = {{0, 0}, {100, 100}, {200, 200.5}, {300, 300}};
  auto collinear = FitGcps(line, Apply(m, line), GcpFitOptions());
  EXPECT_EQ(collinear.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(collinear.status().message().find("collinear"), std::string::npos);
  std::vector<Eigen::Vector2d> src = {{0, 0}, {300, 0}, {0, 300}, {300, 300}};
  std::vector<Eigen::Vector2d> dst = Apply(m, src);
  dst[3] += Eigen::Vector2d(40, 0);  // one GCP 40 m off
  GcpFitOptions strict;
  strict.max_residual = 5;
  auto bad = FitGcps(src, dst, strict);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("residual"), std::string::npos);
  GcpFitOptions tight;
  tight.max_condition_number = 1.5;
  tight.min_spread_ratio = 0;
  std::vector<Eigen::Vector2d> thin = {{0, 0}, {300, 0}, {0, 30}, {300, 30}};
  EXPECT_EQ(FitGcps(thin, Apply(m, thin), tight).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(GcpFit, SigmaAndLeverageGrowAwayFromPoints) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.5);
  std::vector<Eigen::Vector2d> src, dst;
  for (int i = 0; i < 40; ++i) {
    src.emplace_back(100 + (i % 8) * 10, 100 + (i / 8) * 10);
  }
  dst = Apply(KnownAffine(), src);
  for (auto& d : dst) d += Eigen::Vector2d(noise(rng), noise(rng));
  auto fit = FitGcps(src, dst, GcpFitOptions());
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit->sigma, 0.5, 0.15);
  const double near = fit->Leverage({135, 120}), far = fit->Leverage({600, 600});
  EXPECT_LT(near, 0.1);
  EXPECT_GT(far, 20 * near);
}

}  // namespace
}  // namespace geoloc
