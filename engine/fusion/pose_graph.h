// A chain pose graph over consecutive keyframes, solved with Ceres: VO relative-motion edges
// (Sim(3)-like: per-keyframe log-scale with a random walk), bridges across VO resets, robust
// absolute priors from fixes / GNSS, IMU attitude priors. Used for the per-keyframe sliding
// window and for the full optimization; covariances from the exact chain recursion.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "ceres/loss_function.h"
#include "ceres/manifold.h"
#include "engine/fusion/chain_covariance.h"
#include "engine/fusion/fusion_options.h"
#include "engine/fusion/fusion_types.h"
#include "common/geometry/rigid3.h"

namespace ceres {
class CostFunction;
class Problem;
}  // namespace ceres

namespace geoloc {

enum class NodeLink { kNone, kVo, kBridge };

struct PoseGraphNode {
  // Measurement: the edge to the previous node is derived from the two vo_from_cam poses.
  Rigid3d vo_from_cam;
  double timestamp_s = 0;
  NodeLink link_to_previous = NodeLink::kNone;
  std::optional<AttitudeObservation> attitude;
  std::optional<GnssObservation> gnss;
  std::optional<HeightObservation> height;
  // State (initial value in, estimate out): enu_from_cam and log(m per VO unit).
  Rigid3d enu_from_cam;
  double log_scale = 0;
};

struct PoseGraphFix {
  int node = 0;
  Eigen::Vector3d position_in_enu = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  std::optional<Eigen::Quaterniond> enu_from_cam;
  double rotation_sigma_rad = 0.02;
  bool enabled = true;
};

// Weights and switches of one graph, derived from FusionOptions.
struct PoseGraphConfig {
  double rotation_sigma_deg_per_sqrt_100m = 0.5;
  double rotation_sigma_floor_deg = 0.02;
  double translation_sigma_fraction = 0.02;
  double translation_sigma_floor_m = 0.02;
  double scale_walk_sigma_per_sqrt_100m = 0.03;
  bool estimate_scale = true;   // false: log-scales held constant
  double fixed_edge_sigma = 0;  // > 0: every edge gets this sigma (rad and m), paper eq. (5)
  RobustLoss robust_loss = RobustLoss::kCauchy;
  double robust_loss_scale = 3;
  bool use_attitude = true;
  bool use_gnss = true;
  bool use_height = true;
  bool use_fix_rotation = true;
  double bridge_max_speed_mps = 15;
  double bridge_rotation_sigma_deg = 15;

  static PoseGraphConfig Ours(const FusionOptions& options);
  // Seed 000 sec. 4.3: identity information on edges, no scale, no robust loss, no IMU.
  static PoseGraphConfig Paper(const FusionOptions& options);
};

class PoseGraph {
 public:
  // With `boundary_information`, node 0 summarises itself and everything before it: a Gaussian
  // prior with that information at node 0's initial state (so the window may still correct it
  // within its uncertainty), and node 0's information in the covariance recursion.
  // `boundary_gradient` (ChainMarginals::filtered_gradient at the same state) centres the prior
  // on the filtered estimate; without it the prior is centred on node 0's initial state.
  PoseGraph(const PoseGraphConfig& config, std::vector<PoseGraphNode> nodes,
            std::vector<PoseGraphFix> fixes, std::optional<Matrix7d> boundary_information,
            const Vector7d& boundary_gradient = Vector7d::Zero());
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  struct SolveReport {
    int iterations = 0;
    double initial_cost = 0, final_cost = 0;
    bool usable = false;
  };
  // Levenberg-Marquardt from the current state; writes the estimate back into nodes().
  SolveReport Solve(int max_iterations);

  // Whitened norm of each fix's position residual at the current state.
  std::vector<double> FixResiduals() const;
  void SetFixEnabled(int fix, bool enabled) { fixes_[fix].enabled = enabled; }

  // Filtered information and smoothed covariance per node at the current state (robust
  // factors weighted by rho'(s), as in iteratively reweighted least squares).
  ChainMarginals Marginals() const;

  // Reference: ceres::Covariance (dense SVD) of one node's position at the current state.
  // O(n^3); for tests that check Marginals() against it on small graphs.
  absl::StatusOr<Eigen::Matrix3d> CeresPositionCovariance(int node);

  const std::vector<PoseGraphNode>& nodes() const { return nodes_; }
  const std::vector<PoseGraphFix>& fixes() const { return fixes_; }

 private:
  enum class Kind { kEdge, kBridge, kPosition, kRotation, kStatePrior };
  struct Factor {
    Kind kind;
    int node_a = 0;
    int node_b = -1;
    int fix = -1;  // for fix factors: which fix (enabled flag)
    std::unique_ptr<ceres::CostFunction> cost;
    bool robust = false;
  };

  void BuildFactors();
  void BuildProblem(ceres::Problem* problem);
  double* Q(int node) { return &params_[8 * node]; }
  double* T(int node) { return &params_[8 * node + 4]; }
  double* L(int node) { return &params_[8 * node + 7]; }
  const double* Q(int node) const { return &params_[8 * node]; }
  const double* T(int node) const { return &params_[8 * node + 4]; }
  const double* L(int node) const { return &params_[8 * node + 7]; }
  std::vector<double*> Blocks(const Factor& f);
  bool Active(const Factor& f) const { return f.fix < 0 || fixes_[f.fix].enabled; }

  PoseGraphConfig config_;
  std::vector<PoseGraphNode> nodes_;
  std::vector<PoseGraphFix> fixes_;
  std::optional<Matrix7d> boundary_information_;
  Vector7d boundary_gradient_;
  std::vector<double> params_;  // per node: qx qy qz qw, tx ty tz, l
  std::vector<Factor> factors_;
  std::unique_ptr<ceres::LossFunction> loss_;
  std::unique_ptr<ceres::Manifold> quaternion_manifold_;
};

}  // namespace geoloc
