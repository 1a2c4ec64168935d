// PoseGraph: factor construction from the nodes' VO poses, Ceres solve, and the linearisation
// that feeds the chain covariance recursion.
#include "engine/fusion/pose_graph.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "ceres/covariance.h"
#include "ceres/problem.h"
#include "ceres/solver.h"
#include "engine/fusion/pose_graph_factors.h"

namespace geoloc {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

std::unique_ptr<ceres::LossFunction> MakeLoss(RobustLoss loss, double scale) {
  switch (loss) {
    case RobustLoss::kNone:
      return nullptr;
    case RobustLoss::kHuber:
      return std::make_unique<ceres::HuberLoss>(scale);
    case RobustLoss::kCauchy:
      return std::make_unique<ceres::CauchyLoss>(scale);
  }
  return nullptr;
}

// Upper-triangular S with S^T S = covariance^-1.
Eigen::Matrix3d SqrtInformation(const Eigen::Matrix3d& covariance) {
  const Eigen::Matrix3d information = covariance.inverse();
  return Eigen::LLT<Eigen::Matrix3d>(0.5 * (information + information.transpose())).matrixU();
}

}  // namespace

PoseGraphConfig PoseGraphConfig::Ours(const FusionOptions& o) {
  PoseGraphConfig c;
  c.rotation_sigma_deg_per_sqrt_100m = o.vo_rotation_sigma_deg_per_sqrt_100m;
  c.rotation_sigma_floor_deg = o.vo_rotation_sigma_floor_deg;
  c.translation_sigma_fraction = o.vo_translation_sigma_fraction;
  c.translation_sigma_floor_m = o.vo_translation_sigma_floor_m;
  // kSe3SegmentScale: a pinned random walk makes every keyframe of a segment share one scale.
  c.scale_walk_sigma_per_sqrt_100m =
      o.vo_edge_model == VoEdgeModel::kSim3 ? o.scale_walk_sigma_per_sqrt_100m : 1e-6;
  c.robust_loss = o.robust_loss;
  c.robust_loss_scale = o.robust_loss_scale;
  c.use_attitude = o.use_attitude;
  c.use_gnss = o.use_gnss;
  c.use_height = o.use_height;
  c.bridge_max_speed_mps = o.bridge_max_speed_mps;
  c.bridge_rotation_sigma_deg = o.bridge_rotation_sigma_deg;
  return c;
}

PoseGraphConfig PoseGraphConfig::Paper(const FusionOptions& o) {
  PoseGraphConfig c = Ours(o);
  c.estimate_scale = false;
  c.fixed_edge_sigma = o.paper.edge_sigma;
  c.robust_loss = RobustLoss::kNone;
  c.use_attitude = false;
  c.use_fix_rotation = false;
  return c;
}

PoseGraph::PoseGraph(const PoseGraphConfig& config, std::vector<PoseGraphNode> nodes,
                     std::vector<PoseGraphFix> fixes, std::optional<Matrix7d> boundary_information,
                     const Vector7d& boundary_gradient)
    : config_(config),
      nodes_(std::move(nodes)),
      fixes_(std::move(fixes)),
      boundary_information_(std::move(boundary_information)),
      boundary_gradient_(boundary_gradient),
      loss_(MakeLoss(config.robust_loss, config.robust_loss_scale)),
      quaternion_manifold_(std::make_unique<ceres::EigenQuaternionManifold>()) {
  params_.resize(8 * nodes_.size());
  for (size_t k = 0; k < nodes_.size(); ++k) {
    Eigen::Map<Eigen::Vector4d>(Q(k)) = nodes_[k].enu_from_cam.rotation.normalized().coeffs();
    Eigen::Map<Eigen::Vector3d>(T(k)) = nodes_[k].enu_from_cam.translation;
    *L(k) = nodes_[k].log_scale;
  }
  BuildFactors();
}

PoseGraph::~PoseGraph() = default;

void PoseGraph::BuildFactors() {
  const PoseGraphConfig& c = config_;
  for (size_t k = 1; k < nodes_.size(); ++k) {
    const PoseGraphNode& a = nodes_[k - 1];
    const PoseGraphNode& b = nodes_[k];
    Factor f;
    f.node_a = k - 1;
    f.node_b = k;
    if (b.link_to_previous == NodeLink::kVo) {
      const Rigid3d rel = a.vo_from_cam.Inverse() * b.vo_from_cam;
      double inv_rot, inv_trans, inv_scale = 0;
      if (c.fixed_edge_sigma > 0) {
        inv_rot = inv_trans = 1.0 / c.fixed_edge_sigma;
      } else {
        const double step_m = std::exp(a.log_scale) * rel.translation.norm();
        const double walk = std::sqrt(step_m / 100.0);
        inv_rot = 1.0 / (kDegToRad * std::max(c.rotation_sigma_floor_deg,
                                              c.rotation_sigma_deg_per_sqrt_100m * walk));
        inv_trans =
            1.0 / std::max(c.translation_sigma_floor_m, c.translation_sigma_fraction * step_m);
        if (c.estimate_scale) {
          inv_scale = 1.0 / std::max(1e-6, c.scale_walk_sigma_per_sqrt_100m * walk);
        }
      }
      f.kind = Kind::kEdge;
      f.cost.reset(internal::VoEdgeCost::Create(rel.rotation, rel.translation, inv_rot, inv_trans,
                                                inv_scale));
      factors_.push_back(std::move(f));
    } else if (b.link_to_previous == NodeLink::kBridge) {
      const double dt = std::abs(b.timestamp_s - a.timestamp_s);
      f.kind = Kind::kBridge;
      f.cost.reset(internal::BridgeCost::Create(1.0 / (kDegToRad * c.bridge_rotation_sigma_deg),
                                                1.0 / std::max(1.0, c.bridge_max_speed_mps * dt)));
      factors_.push_back(std::move(f));
    }
  }
  const size_t first_free = boundary_information_ ? 1 : 0;
  if (boundary_information_ && !nodes_.empty()) {
    // S with S^T S = information, from the eigen-decomposition: the information is only
    // positive semi-definite (unobservable directions, e.g. the roll about a straight track,
    // have none and stay free) and spans many orders of magnitude, where a Cholesky may fail.
    const Matrix7d info = 0.5 * (*boundary_information_ + boundary_information_->transpose());
    const Eigen::SelfAdjointEigenSolver<Matrix7d> eig(info);
    const Eigen::Matrix<double, 7, 1> sqrt_lambda = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
    const Matrix7d sqrt_information = sqrt_lambda.asDiagonal() * eig.eigenvectors().transpose();
    // r0 with S^T r0 = g (pseudo-inverse: no gradient along directions without information).
    const double floor = 1e-9 * std::max(1.0, sqrt_lambda.maxCoeff());
    Vector7d r0 = eig.eigenvectors().transpose() * boundary_gradient_;
    for (int i = 0; i < 7; ++i) r0[i] = sqrt_lambda[i] > floor ? r0[i] / sqrt_lambda[i] : 0.0;
    Factor f;
    f.kind = Kind::kStatePrior;
    f.node_a = 0;
    f.cost.reset(internal::StatePriorCost::Create(
        nodes_[0].enu_from_cam.rotation, nodes_[0].enu_from_cam.translation, nodes_[0].log_scale,
        sqrt_information, r0));
    factors_.push_back(std::move(f));
  }
  for (size_t k = first_free; k < nodes_.size(); ++k) {
    const PoseGraphNode& node = nodes_[k];
    if (c.use_attitude && node.attitude) {
      Factor f;
      f.kind = Kind::kRotation;
      f.node_a = k;
      f.cost.reset(internal::RotationPriorCost::Create(
          node.attitude->enu_from_cam, 1.0 / node.attitude->tilt_sigma_rad,
          node.attitude->yaw_sigma_rad > 0 ? 1.0 / node.attitude->yaw_sigma_rad : 0.0));
      factors_.push_back(std::move(f));
    }
    if (c.use_gnss && node.gnss) {
      Factor f;
      f.kind = Kind::kPosition;
      f.node_a = k;
      f.robust = true;
      const Eigen::Vector3d inv_sigma(1.0 / node.gnss->horizontal_sigma_m,
                                      1.0 / node.gnss->horizontal_sigma_m,
                                      1.0 / node.gnss->vertical_sigma_m);
      f.cost.reset(
          internal::PositionPriorCost::Create(node.gnss->position_in_enu, inv_sigma.asDiagonal()));
      factors_.push_back(std::move(f));
    }
    if (c.use_height && node.height) {
      Factor f;
      f.kind = Kind::kPosition;
      f.node_a = k;
      f.robust = true;
      f.cost.reset(internal::HeightPriorCost::Create(node.height->up_m, 1.0 / node.height->sigma_m));
      factors_.push_back(std::move(f));
    }
  }
  for (size_t i = 0; i < fixes_.size(); ++i) {
    const PoseGraphFix& fix = fixes_[i];
    if (fix.node < static_cast<int>(first_free) || fix.node >= static_cast<int>(nodes_.size())) {
      continue;
    }
    Factor f;
    f.kind = Kind::kPosition;
    f.node_a = fix.node;
    f.fix = i;
    f.robust = true;
    f.cost.reset(
        internal::PositionPriorCost::Create(fix.position_in_enu, SqrtInformation(fix.covariance)));
    factors_.push_back(std::move(f));
    if (c.use_fix_rotation && fix.enu_from_cam) {
      Factor r;
      r.kind = Kind::kRotation;
      r.node_a = fix.node;
      r.fix = i;
      r.robust = true;
      r.cost.reset(internal::RotationPriorCost::Create(
          *fix.enu_from_cam, 1.0 / fix.rotation_sigma_rad, 1.0 / fix.rotation_sigma_rad));
      factors_.push_back(std::move(r));
    }
  }
}

std::vector<double*> PoseGraph::Blocks(const Factor& f) {
  switch (f.kind) {
    case Kind::kEdge:
      return {Q(f.node_a), T(f.node_a), L(f.node_a), Q(f.node_b), T(f.node_b), L(f.node_b)};
    case Kind::kBridge:
      return {Q(f.node_a), T(f.node_a), Q(f.node_b), T(f.node_b)};
    case Kind::kPosition:
      return {T(f.node_a)};
    case Kind::kRotation:
      return {Q(f.node_a)};
    case Kind::kStatePrior:
      return {Q(f.node_a), T(f.node_a), L(f.node_a)};
  }
  return {};
}

void PoseGraph::BuildProblem(ceres::Problem* problem) {
  for (size_t k = 0; k < nodes_.size(); ++k) {
    problem->AddParameterBlock(Q(k), 4, quaternion_manifold_.get());
    problem->AddParameterBlock(T(k), 3);
    problem->AddParameterBlock(L(k), 1);
    if (!config_.estimate_scale) problem->SetParameterBlockConstant(L(k));
  }
  for (Factor& f : factors_) {
    if (!Active(f)) continue;
    problem->AddResidualBlock(f.cost.get(), f.robust ? loss_.get() : nullptr, Blocks(f));
  }
}

namespace {
ceres::Problem::Options BorrowingProblemOptions() {
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  return problem_options;
}
}  // namespace

absl::StatusOr<Eigen::Matrix3d> PoseGraph::CeresPositionCovariance(int node) {
  if (node < 0 || node >= static_cast<int>(nodes_.size())) {
    return absl::InvalidArgumentError("CeresPositionCovariance: bad node");
  }
  ceres::Problem problem(BorrowingProblemOptions());
  BuildProblem(&problem);
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;
  options.null_space_rank = -1;
  ceres::Covariance covariance(options);
  const std::vector<std::pair<const double*, const double*>> blocks = {{T(node), T(node)}};
  if (!covariance.Compute(blocks, &problem)) {
    return absl::FailedPreconditionError("ceres::Covariance failed (rank deficient?)");
  }
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> c;
  covariance.GetCovarianceBlock(T(node), T(node), c.data());
  return Eigen::Matrix3d(c);
}

PoseGraph::SolveReport PoseGraph::Solve(int max_iterations) {
  ceres::Problem problem(BorrowingProblemOptions());
  BuildProblem(&problem);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  options.max_num_iterations = max_iterations;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.function_tolerance = 1e-9;
  options.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  for (size_t k = 0; k < nodes_.size(); ++k) {
    nodes_[k].enu_from_cam.rotation = Eigen::Quaterniond(Q(k)).normalized();
    nodes_[k].enu_from_cam.translation = Eigen::Map<const Eigen::Vector3d>(T(k));
    nodes_[k].log_scale = *L(k);
  }
  SolveReport report;
  report.iterations = static_cast<int>(summary.iterations.size());
  report.initial_cost = summary.initial_cost;
  report.final_cost = summary.final_cost;
  report.usable = summary.IsSolutionUsable();
  return report;
}

std::vector<double> PoseGraph::FixResiduals() const {
  std::vector<double> out(fixes_.size(), 0.0);
  for (size_t i = 0; i < fixes_.size(); ++i) {
    const PoseGraphFix& fix = fixes_[i];
    if (fix.node < 0 || fix.node >= static_cast<int>(nodes_.size())) continue;
    out[i] = (SqrtInformation(fix.covariance) *
              (Eigen::Map<const Eigen::Vector3d>(T(fix.node)) - fix.position_in_enu))
                 .norm();
  }
  return out;
}

ChainMarginals PoseGraph::Marginals() const {
  const size_t n = nodes_.size();
  std::vector<Matrix7d> unary(n, Matrix7d::Zero());
  std::vector<Vector7d> unary_gradient(n, Vector7d::Zero());
  Vector7d boundary_gradient = boundary_gradient_;
  std::vector<ChainEdgeBlocks> edges(n > 0 ? n - 1 : 0);
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> plus_jacobian;
  for (const Factor& f : factors_) {
    if (!Active(f)) continue;
    std::vector<double*> blocks = const_cast<PoseGraph*>(this)->Blocks(f);
    const int m = f.cost->num_residuals();
    const std::vector<int32_t>& sizes = f.cost->parameter_block_sizes();
    std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jac(
        sizes.size());
    std::vector<double*> jac_ptrs(sizes.size());
    for (size_t b = 0; b < sizes.size(); ++b) {
      jac[b].resize(m, sizes[b]);
      jac_ptrs[b] = jac[b].data();
    }
    Eigen::VectorXd residual(m);
    if (!f.cost->Evaluate(blocks.data(), residual.data(), jac_ptrs.data())) continue;
    // Tangent Jacobians w.r.t. node a and node b: [rotation 3 | position 3 | log-scale 1].
    Eigen::MatrixXd ja = Eigen::MatrixXd::Zero(m, kStateDim), jb = ja;
    auto place = [&](size_t b, Eigen::MatrixXd* target, int node) {
      if (sizes[b] == 4) {
        quaternion_manifold_->PlusJacobian(Q(node), plus_jacobian.data());
        target->leftCols<3>() = jac[b] * plus_jacobian;
      } else if (sizes[b] == 3) {
        target->middleCols<3>(3) = jac[b];
      } else if (config_.estimate_scale) {
        target->col(6) = jac[b].col(0);
      }
    };
    switch (f.kind) {
      case Kind::kEdge:
        for (size_t b = 0; b < 3; ++b) place(b, &ja, f.node_a);
        for (size_t b = 3; b < 6; ++b) place(b, &jb, f.node_b);
        break;
      case Kind::kBridge:
        place(0, &ja, f.node_a);
        place(1, &ja, f.node_a);
        place(2, &jb, f.node_b);
        place(3, &jb, f.node_b);
        break;
      case Kind::kPosition:
      case Kind::kRotation:
        place(0, &ja, f.node_a);
        break;
      case Kind::kStatePrior:
        for (size_t b = 0; b < 3; ++b) place(b, &ja, f.node_a);
        break;
    }
    if (f.robust && loss_ != nullptr) {
      double rho[3];
      loss_->Evaluate(residual.squaredNorm(), rho);
      const double w = std::sqrt(std::max(rho[1], 0.0));
      ja *= w;
      jb *= w;
      residual *= w;
    }
    if (f.kind == Kind::kStatePrior) {
      // Node 0's information is the boundary's own (the recursion's start); its gradient at
      // the current state is the prior's.
      boundary_gradient = ja.transpose() * residual;
      continue;
    }
    if (f.node_b < 0) {
      unary[f.node_a] += ja.transpose() * ja;
      unary_gradient[f.node_a] += ja.transpose() * residual;
    } else {
      ChainEdgeBlocks& e = edges[f.node_a];
      e.out += ja.transpose() * ja;
      e.in += jb.transpose() * jb;
      e.cross += ja.transpose() * jb;
      e.gradient_out += ja.transpose() * residual;
      e.gradient_in += jb.transpose() * residual;
    }
  }
  if (!config_.estimate_scale) {
    for (Matrix7d& u : unary) u(6, 6) += 1.0;  // log-scale is a constant: unit placeholder
  }
  return ChainMarginalCovariances(unary, edges, boundary_information_, 1e-8, unary_gradient,
                                  boundary_gradient);
}

}  // namespace geoloc
