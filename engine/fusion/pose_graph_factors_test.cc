// The pose graph's Ceres functors: their autodiff Jacobians against central finite differences
// of the same functor, at seeded random states, in the ambient parameterisation (4-vector
// quaternions, as Ceres evaluates them) and in the tangent space of EigenQuaternionManifold
// (ceres::GradientChecker, what the solver actually uses); plus the residual values at states
// whose error is known.
#include "engine/fusion/pose_graph_factors.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "ceres/gradient_checker.h"
#include "ceres/manifold.h"
#include "ceres/numeric_diff_cost_function.h"

namespace geoloc::internal {
namespace {

constexpr int kTrials = 25;
// Central differences of these smooth functors agree with autodiff to ~2e-9 relative (measured
// worst case printed below); a wrong derivative is off by O(1).
constexpr double kAmbientTolerance = 2e-8;
constexpr double kTangentRelativePrecision = 1e-9;

class Rng {
 public:
  explicit Rng(unsigned seed) : engine_(seed) {}
  double Uniform(double lo, double hi) { return std::uniform_real_distribution<>(lo, hi)(engine_); }
  Eigen::Vector3d Vector(double scale) {
    return Eigen::Vector3d(Uniform(-scale, scale), Uniform(-scale, scale), Uniform(-scale, scale));
  }
  // Rotation by an angle in [0, max_angle] about a random axis. SmallAngle flips sign at
  // w = 0 (180 degrees), so errors are kept well inside the smooth region.
  Eigen::Quaterniond Rotation(double max_angle) {
    Eigen::Vector3d axis = Vector(1.0);
    while (axis.norm() < 1e-3) axis = Vector(1.0);
    return Eigen::Quaterniond(Eigen::AngleAxisd(Uniform(0, max_angle), axis.normalized()));
  }

 private:
  std::mt19937 engine_;
};

// Evaluates both cost functions at `blocks`; returns max |J_auto - J_numeric| / max(1, |J|max)
// over all blocks, and checks residuals agree.
double AmbientJacobianError(const ceres::CostFunction& autodiff,
                            const ceres::CostFunction& numeric,
                            const std::vector<double*>& blocks) {
  const int n_res = autodiff.num_residuals();
  const std::vector<int32_t>& sizes = autodiff.parameter_block_sizes();
  EXPECT_EQ(sizes, numeric.parameter_block_sizes());
  std::vector<std::vector<double>> ja(sizes.size()), jn(sizes.size());
  std::vector<double*> pa, pn;
  for (size_t b = 0; b < sizes.size(); ++b) {
    ja[b].assign(n_res * sizes[b], 0.0);
    jn[b].assign(n_res * sizes[b], 0.0);
    pa.push_back(ja[b].data());
    pn.push_back(jn[b].data());
  }
  std::vector<double> ra(n_res), rn(n_res);
  EXPECT_TRUE(autodiff.Evaluate(blocks.data(), ra.data(), pa.data()));
  EXPECT_TRUE(numeric.Evaluate(blocks.data(), rn.data(), pn.data()));
  for (int r = 0; r < n_res; ++r) EXPECT_NEAR(ra[r], rn[r], 1e-12 * (1 + std::abs(ra[r])));
  double scale = 1.0, worst = 0.0;
  for (size_t b = 0; b < sizes.size(); ++b) {
    for (size_t k = 0; k < ja[b].size(); ++k) {
      scale = std::max(scale, std::abs(ja[b][k]));
      worst = std::max(worst, std::abs(ja[b][k] - jn[b][k]));
    }
  }
  return worst / scale;
}

// Tangent-space check (the quaternion blocks through EigenQuaternionManifold).
double TangentJacobianError(const ceres::CostFunction& autodiff,
                            const std::vector<bool>& is_quaternion,
                            const std::vector<double*>& blocks, std::string* log) {
  ceres::EigenQuaternionManifold quaternion_manifold;
  std::vector<const ceres::Manifold*> manifolds;
  for (bool q : is_quaternion) manifolds.push_back(q ? &quaternion_manifold : nullptr);
  ceres::NumericDiffOptions options;  // central differences
  ceres::GradientChecker checker(&autodiff, &manifolds, options);
  ceres::GradientChecker::ProbeResults results;
  std::vector<const double*> const_blocks(blocks.begin(), blocks.end());
  checker.Probe(const_blocks.data(), kTangentRelativePrecision, &results);
  *log = results.error_log;
  return results.maximum_relative_error;
}

void Report(const char* name, double ambient, double tangent) {
  std::printf("%-18s worst ambient error %.2e (bound %.0e), tangent relative %.2e (bound %.0e)\n",
              name, ambient, kAmbientTolerance, tangent, kTangentRelativePrecision);
  ::testing::Test::RecordProperty(std::string(name) + "_ambient_error", std::to_string(ambient));
  ::testing::Test::RecordProperty(std::string(name) + "_tangent_error", std::to_string(tangent));
}

TEST(PoseGraphFactorsTest, VoEdgeCostJacobians) {
  Rng rng(11);
  double worst_ambient = 0, worst_tangent = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Eigen::Quaterniond q_ij = rng.Rotation(1.0);
    const Eigen::Vector3d t_ij = rng.Vector(5.0);
    const double s_rot = rng.Uniform(1, 50), s_trans = rng.Uniform(0.1, 10),
                 s_scale = rng.Uniform(1, 100);
    std::unique_ptr<ceres::CostFunction> autodiff(
        VoEdgeCost::Create(q_ij, t_ij, s_rot, s_trans, s_scale));
    ceres::NumericDiffCostFunction<VoEdgeCost, ceres::CENTRAL, 7, 4, 3, 1, 4, 3, 1> numeric(
        new VoEdgeCost(q_ij, t_ij, s_rot, s_trans, s_scale));
    Eigen::Quaterniond qi = rng.Rotation(3.0);
    Eigen::Quaterniond qj = qi * q_ij * rng.Rotation(0.8);  // error rotation up to 0.8 rad
    Eigen::Vector3d ti = rng.Vector(500), tj = ti + rng.Vector(20);
    double li = rng.Uniform(-1, 1), lj = li + rng.Uniform(-0.2, 0.2);
    const std::vector<double*> blocks = {qi.coeffs().data(), ti.data(), &li,
                                         qj.coeffs().data(), tj.data(), &lj};
    worst_ambient = std::max(worst_ambient, AmbientJacobianError(*autodiff, numeric, blocks));
    std::string log;
    const double tangent = TangentJacobianError(
        *autodiff, {true, false, false, true, false, false}, blocks, &log);
    worst_tangent = std::max(worst_tangent, tangent);
    EXPECT_LT(tangent, kTangentRelativePrecision) << "trial " << trial << "\n" << log;
  }
  Report("VoEdgeCost", worst_ambient, worst_tangent);
  EXPECT_LT(worst_ambient, kAmbientTolerance);
}

TEST(PoseGraphFactorsTest, BridgeCostJacobians) {
  Rng rng(12);
  double worst_ambient = 0, worst_tangent = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const double s_rot = rng.Uniform(1, 50), s_trans = rng.Uniform(0.01, 5);
    std::unique_ptr<ceres::CostFunction> autodiff(BridgeCost::Create(s_rot, s_trans));
    ceres::NumericDiffCostFunction<BridgeCost, ceres::CENTRAL, 6, 4, 3, 4, 3> numeric(
        new BridgeCost(s_rot, s_trans));
    Eigen::Quaterniond qi = rng.Rotation(3.0), qj = qi * rng.Rotation(1.0);
    Eigen::Vector3d ti = rng.Vector(500), tj = ti + rng.Vector(30);
    const std::vector<double*> blocks = {qi.coeffs().data(), ti.data(), qj.coeffs().data(),
                                         tj.data()};
    worst_ambient = std::max(worst_ambient, AmbientJacobianError(*autodiff, numeric, blocks));
    std::string log;
    const double tangent =
        TangentJacobianError(*autodiff, {true, false, true, false}, blocks, &log);
    worst_tangent = std::max(worst_tangent, tangent);
    EXPECT_LT(tangent, kTangentRelativePrecision) << "trial " << trial << "\n" << log;
  }
  Report("BridgeCost", worst_ambient, worst_tangent);
  EXPECT_LT(worst_ambient, kAmbientTolerance);
}

TEST(PoseGraphFactorsTest, PositionPriorCostJacobians) {
  Rng rng(13);
  double worst_ambient = 0, worst_tangent = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Eigen::Vector3d position = rng.Vector(1000);
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();  // upper-triangular sqrt information
    for (int r = 0; r < 3; ++r) {
      a(r, r) = rng.Uniform(0.1, 5);
      for (int c = r + 1; c < 3; ++c) a(r, c) = rng.Uniform(-1, 1);
    }
    std::unique_ptr<ceres::CostFunction> autodiff(PositionPriorCost::Create(position, a));
    ceres::NumericDiffCostFunction<PositionPriorCost, ceres::CENTRAL, 3, 3> numeric(
        new PositionPriorCost(position, a));
    Eigen::Vector3d t = position + rng.Vector(10);
    const std::vector<double*> blocks = {t.data()};
    worst_ambient = std::max(worst_ambient, AmbientJacobianError(*autodiff, numeric, blocks));
    std::string log;
    const double tangent = TangentJacobianError(*autodiff, {false}, blocks, &log);
    worst_tangent = std::max(worst_tangent, tangent);
    EXPECT_LT(tangent, kTangentRelativePrecision) << "trial " << trial << "\n" << log;
    // Linear in t: the Jacobian is the square-root information itself.
    double jac[9];
    double residual[3];
    double* jacs[1] = {jac};
    ASSERT_TRUE(autodiff->Evaluate(blocks.data(), residual, jacs));
    const Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> j(jac);
    EXPECT_LT((j - a).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LT((Eigen::Map<Eigen::Vector3d>(residual) - a * (t - position)).norm(), 1e-12);
  }
  Report("PositionPriorCost", worst_ambient, worst_tangent);
  EXPECT_LT(worst_ambient, kAmbientTolerance);
}

TEST(PoseGraphFactorsTest, RotationPriorCostJacobians) {
  Rng rng(14);
  double worst_ambient = 0, worst_tangent = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Eigen::Quaterniond observed = rng.Rotation(3.0);
    const double s_tilt = rng.Uniform(1, 100);
    // Yaw unobserved (0) in some trials, as for attitude-only priors.
    const double s_yaw = trial % 3 == 0 ? 0.0 : rng.Uniform(1, 100);
    std::unique_ptr<ceres::CostFunction> autodiff(
        RotationPriorCost::Create(observed, s_tilt, s_yaw));
    ceres::NumericDiffCostFunction<RotationPriorCost, ceres::CENTRAL, 3, 4> numeric(
        new RotationPriorCost(observed, s_tilt, s_yaw));
    Eigen::Quaterniond q = rng.Rotation(1.0) * observed;
    const std::vector<double*> blocks = {q.coeffs().data()};
    worst_ambient = std::max(worst_ambient, AmbientJacobianError(*autodiff, numeric, blocks));
    std::string log;
    const double tangent = TangentJacobianError(*autodiff, {true}, blocks, &log);
    worst_tangent = std::max(worst_tangent, tangent);
    EXPECT_LT(tangent, kTangentRelativePrecision) << "trial " << trial << "\n" << log;
  }
  Report("RotationPriorCost", worst_ambient, worst_tangent);
  EXPECT_LT(worst_ambient, kAmbientTolerance);
}

// Residual values where the error is known in closed form.
TEST(PoseGraphFactorsTest, ResidualsAtKnownErrors) {
  const Eigen::Quaterniond q_ij(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  const Eigen::Vector3d t_ij(1.0, -2.0, 0.5);
  const double log_scale = std::log(2.5);
  std::unique_ptr<ceres::CostFunction> vo(VoEdgeCost::Create(q_ij, t_ij, 10.0, 4.0, 20.0));
  Eigen::Quaterniond qi(Eigen::AngleAxisd(1.2, Eigen::Vector3d(1, 2, 3).normalized()));
  Eigen::Vector3d ti(100, 200, 30);
  double li = log_scale;
  // Consistent state: cam_j = cam_i * (q_ij, scale * t_ij), same scale at both keyframes.
  Eigen::Quaterniond qj = qi * q_ij;
  Eigen::Vector3d tj = ti + qi * (2.5 * t_ij);
  double lj = log_scale;
  double r7[7];
  std::vector<double*> blocks = {qi.coeffs().data(), ti.data(), &li,
                                 qj.coeffs().data(), tj.data(), &lj};
  ASSERT_TRUE(vo->Evaluate(blocks.data(), r7, nullptr));
  for (double r : r7) EXPECT_NEAR(r, 0.0, 1e-12);
  // A yaw error of 0.1 rad at cam_j, a 0.5 m position error along cam_i's x, +0.05 log scale.
  const double angle = 0.1;
  qj = qj * Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()));
  tj += qi * Eigen::Vector3d(0.5, 0, 0);
  lj += 0.05;
  ASSERT_TRUE(vo->Evaluate(blocks.data(), r7, nullptr));
  EXPECT_NEAR(r7[0], 0.0, 1e-12);
  EXPECT_NEAR(r7[1], 0.0, 1e-12);
  EXPECT_NEAR(r7[2], 10.0 * 2 * std::sin(angle / 2), 1e-12);  // 2 sin(a/2) ~ the angle
  EXPECT_NEAR(r7[3], 4.0 * 0.5, 1e-10);
  EXPECT_NEAR(r7[4], 0.0, 1e-10);
  EXPECT_NEAR(r7[5], 0.0, 1e-10);
  EXPECT_NEAR(r7[6], 20.0 * 0.05, 1e-12);

  // Rotation prior: the error is in ENU axes; a 0.2 rad rotation about ENU east is tilt.
  const Eigen::Quaterniond observed(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
  std::unique_ptr<ceres::CostFunction> prior(RotationPriorCost::Create(observed, 3.0, 5.0));
  Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX())) *
                         observed;
  double r3[3];
  std::vector<double*> qblock = {q.coeffs().data()};
  ASSERT_TRUE(prior->Evaluate(qblock.data(), r3, nullptr));
  EXPECT_NEAR(r3[0], 3.0 * 2 * std::sin(0.1), 1e-12);
  EXPECT_NEAR(r3[1], 0.0, 1e-12);
  EXPECT_NEAR(r3[2], 0.0, 1e-12);
  // The same rotation with the quaternion's sign flipped gives the same residual.
  q.coeffs() = -q.coeffs();
  ASSERT_TRUE(prior->Evaluate(qblock.data(), r3, nullptr));
  EXPECT_NEAR(r3[0], 3.0 * 2 * std::sin(0.1), 1e-12);

  // Bridge: translation residual is the whitened position jump.
  std::unique_ptr<ceres::CostFunction> bridge(BridgeCost::Create(7.0, 0.5));
  Eigen::Quaterniond bq_i = observed, bq_j = observed;
  Eigen::Vector3d bt_i(0, 0, 0), bt_j(2, -4, 6);
  double r6[6];
  std::vector<double*> bblocks = {bq_i.coeffs().data(), bt_i.data(), bq_j.coeffs().data(),
                                  bt_j.data()};
  ASSERT_TRUE(bridge->Evaluate(bblocks.data(), r6, nullptr));
  const double want[6] = {0, 0, 0, 1, -2, 3};
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(r6[k], want[k], 1e-12) << k;
}

}  // namespace
}  // namespace geoloc::internal
