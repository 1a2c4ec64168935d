// The pose graph recovers a known drifted trajectory; its chain covariances are positive
// definite, shrink with more fixes, equal ceres::Covariance, and a window that starts from a
// boundary summary reproduces the full graph's newest covariance.
#include "engine/fusion/pose_graph.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cstdio>
#include <random>
#include <string>

#include "tests/testing/synthetic_flight.h"

namespace geoloc {
namespace {

// Asserts a measured figure against its bound and records it (RecordProperty: the ctest log
// and --gtest_output=xml), so the next reader sees how close to the bound the code runs. The
// bounds are about 1.5x the figures measured when they were set (in the comment beside each).
void ExpectAtMost(const std::string& name, double measured, double bound) {
  ::testing::Test::RecordProperty(name, std::to_string(measured));
  std::printf("measured %s = %.4g (bound %.4g)\n", name.c_str(), measured, bound);
  EXPECT_LE(measured, bound) << name;
}

struct Case {
  std::vector<Rigid3d> truth;
  std::vector<PoseGraphNode> nodes;  // state = truth
};

// VO = truth with exact relative rotations and a drifting scale (3 %/100 m), in a random frame.
Case MakeCase(double length_m) {
  fusion_testing::StreetFlightOptions o;
  o.length_m = length_m;
  std::vector<double> times;
  Case c;
  c.truth = fusion_testing::MakeStreetPath(o, &times);
  double lambda = 0.8;
  const Sim3d vo_from_enu(
      lambda, Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d(1, 1, 1).normalized())),
      Eigen::Vector3d(3, -2, 1));
  Rigid3d vo =
      Rigid3d(vo_from_enu.rotation * c.truth[0].rotation, vo_from_enu * c.truth[0].translation);
  for (size_t k = 0; k < c.truth.size(); ++k) {
    if (k > 0) {
      const Rigid3d rel = c.truth[k - 1].Inverse() * c.truth[k];
      lambda *= std::exp(0.03 * rel.translation.norm() / 100);
      vo = vo * Rigid3d(rel.rotation, lambda * rel.translation);
    }
    PoseGraphNode n;
    n.vo_from_cam = vo;
    n.timestamp_s = times[k];
    n.link_to_previous = k == 0 ? NodeLink::kNone : NodeLink::kVo;
    n.enu_from_cam = c.truth[k];
    n.log_scale = -std::log(lambda);
    c.nodes.push_back(n);
  }
  // Make log-scales consistent with the edges (edge k-1 -> k uses node k-1's scale).
  for (size_t k = 0; k + 1 < c.nodes.size(); ++k) c.nodes[k].log_scale = c.nodes[k + 1].log_scale;
  return c;
}

std::vector<PoseGraphFix> Fixes(const Case& c, int every, double sigma, double noise,
                                uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, noise);
  std::vector<PoseGraphFix> fixes;
  for (size_t k = 0; k < c.truth.size(); k += every) {
    PoseGraphFix f;
    f.node = k;
    f.position_in_enu = c.truth[k].translation + Eigen::Vector3d(g(rng), g(rng), g(rng));
    f.covariance = sigma * sigma * Eigen::Matrix3d::Identity();
    fixes.push_back(f);
  }
  return fixes;
}

TEST(PoseGraph, RecoversKnownDriftedTrajectoryToACentimetre) {
  Case c = MakeCase(500);
  // Start from a wrong alignment: 8 deg yaw, 15 % scale, 25 m offset.
  const Sim3d wrong(1.15, Eigen::Quaterniond(Eigen::AngleAxisd(0.14, Eigen::Vector3d::UnitZ())),
                    Eigen::Vector3d(25, -10, 5));
  std::vector<PoseGraphNode> start = c.nodes;
  const double start_log_scale = c.nodes.front().log_scale + std::log(1.15);
  for (PoseGraphNode& n : start) {
    n.enu_from_cam = wrong.TransformPose(n.enu_from_cam);
    n.log_scale = start_log_scale;  // the drift is unknown at the start
  }
  PoseGraph graph(PoseGraphConfig::Ours(FusionOptions()), start, Fixes(c, 4, 0.02, 0, 1),
                  std::nullopt);
  const PoseGraph::SolveReport report = graph.Solve(200);
  ASSERT_TRUE(report.usable);
  double max_err = 0, max_rot = 0;
  for (size_t k = 0; k < c.truth.size(); ++k) {
    max_err = std::max(max_err,
                       (graph.nodes()[k].enu_from_cam.translation - c.truth[k].translation).norm());
    max_rot = std::max(max_rot,
                       graph.nodes()[k].enu_from_cam.rotation.angularDistance(c.truth[k].rotation));
  }
  ExpectAtMost("max_position_error_m", max_err, 0.0038);                // measured 2.6 mm
  ExpectAtMost("max_rotation_error_deg", max_rot * 180 / M_PI, 1.1e-4);  // measured 7.0e-5
  EXPECT_GT((start[100].enu_from_cam.translation - c.truth[100].translation).norm(), 10);
}

TEST(PoseGraph, CovariancePositiveDefiniteAndShrinksWithMoreFixes) {
  const Case c = MakeCase(300);
  const PoseGraphConfig config = PoseGraphConfig::Ours(FusionOptions());
  PoseGraph few(config, c.nodes, Fixes(c, 10, 2.0, 2.0, 2), std::nullopt);
  PoseGraph many(config, c.nodes, Fixes(c, 5, 2.0, 2.0, 2), std::nullopt);  // a superset
  const ChainMarginals a = few.Marginals(), b = many.Marginals();
  for (size_t k = 0; k < c.nodes.size(); ++k) {
    const Eigen::SelfAdjointEigenSolver<Matrix7d> ea(a.covariance[k]), eb(b.covariance[k]);
    EXPECT_GT(ea.eigenvalues().minCoeff(), 0) << k;
    EXPECT_GT(eb.eigenvalues().minCoeff(), 0) << k;
    const Eigen::SelfAdjointEigenSolver<Matrix7d> diff(a.covariance[k] - b.covariance[k]);
    EXPECT_GT(diff.eigenvalues().minCoeff(), -1e-9) << k;  // Loewner order
    const double trace_many = b.covariance[k].block<3, 3>(3, 3).trace();
    const double trace_few = a.covariance[k].block<3, 3>(3, 3).trace();
    EXPECT_LT(trace_many, trace_few) << k;
  }
}

TEST(PoseGraph, MarginalsEqualCeresCovariance) {
  const Case c = MakeCase(80);
  FusionOptions o;
  o.robust_loss = RobustLoss::kNone;
  std::vector<PoseGraphNode> nodes = c.nodes;
  for (size_t k = 0; k < nodes.size(); k += 2) {
    AttitudeObservation att;
    att.enu_from_cam = c.truth[k].rotation;
    att.tilt_sigma_rad = 0.01;
    nodes[k].attitude = att;
  }
  PoseGraph graph(PoseGraphConfig::Ours(o), nodes, Fixes(c, 3, 1.5, 1.0, 3), std::nullopt);
  graph.Solve(50);
  const ChainMarginals m = graph.Marginals();
  for (int k : {0, 7, 15, static_cast<int>(nodes.size()) - 1}) {
    const absl::StatusOr<Eigen::Matrix3d> ceres_cov = graph.CeresPositionCovariance(k);
    ASSERT_TRUE(ceres_cov.ok()) << ceres_cov.status();
    const Eigen::Matrix3d ours = m.covariance[k].template block<3, 3>(3, 3);
    EXPECT_LT((ours - *ceres_cov).norm(), 1e-6 * ceres_cov->norm()) << k << "\n"
                                                                    << ours << "\n"
                                                                    << *ceres_cov;
  }
}

TEST(PoseGraph, WindowWithBoundaryReproducesFullCovarianceOfNewestNode) {
  const Case c = MakeCase(200);
  const PoseGraphConfig config = PoseGraphConfig::Ours(FusionOptions());
  const std::vector<PoseGraphFix> fixes = Fixes(c, 3, 2.0, 1.0, 4);
  const int n = c.nodes.size(), b = n - 11;
  auto window_fixes = [&] {
    std::vector<PoseGraphFix> out;
    for (PoseGraphFix f : fixes) {
      if (f.node <= b) continue;
      f.node -= b;
      out.push_back(f);
    }
    return out;
  };
  // Same linearisation point: the boundary summary makes the window exact.
  PoseGraph full(config, c.nodes, fixes, std::nullopt);
  const ChainMarginals fm = full.Marginals();
  PoseGraph win(config, std::vector<PoseGraphNode>(c.nodes.begin() + b, c.nodes.end()),
                window_fixes(), fm.filtered_information[b]);
  const ChainMarginals wm = win.Marginals();
  EXPECT_LT((wm.covariance.back() - fm.covariance.back()).norm(),
            1e-8 * fm.covariance.back().norm());
  // A window solved from the full optimum with its boundary held stays at that optimum.
  full.Solve(50);
  PoseGraph win2(config, std::vector<PoseGraphNode>(full.nodes().begin() + b, full.nodes().end()),
                 window_fixes(), full.Marginals().filtered_information[b],
                 full.Marginals().filtered_gradient[b]);
  win2.Solve(10);
  EXPECT_LT(
      (win2.nodes().back().enu_from_cam.translation - full.nodes().back().enu_from_cam.translation)
          .norm(),
      1e-3);
}

}  // namespace
}  // namespace geoloc
