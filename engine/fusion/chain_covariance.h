// Exact Gauss-Newton marginal covariances of a chain-structured least-squares problem (the
// pose graph's information matrix is block tridiagonal: edges only join consecutive keyframes),
// in O(n) by forward elimination + backward (Rauch-Tung-Striebel) recursion. Same result as
// ceres::Covariance on the same Jacobian, without its O(n^2) cost for thousands of blocks.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

namespace geoloc {

inline constexpr int kStateDim = 7;  // rotation (3, ENU left perturbation), position (3), log-scale
using Matrix7d = Eigen::Matrix<double, kStateDim, kStateDim>;
using Vector7d = Eigen::Matrix<double, kStateDim, 1>;

// Contribution of one edge (k, k+1) to the information matrix: J_a^T J_a at k (`out`),
// J_b^T J_b at k+1 (`in`) and the coupling J_a^T J_b (`cross`).
struct ChainEdgeBlocks {
  Matrix7d out = Matrix7d::Zero();
  Matrix7d in = Matrix7d::Zero();
  Matrix7d cross = Matrix7d::Zero();
  Vector7d gradient_out = Vector7d::Zero();  // J_a^T r
  Vector7d gradient_in = Vector7d::Zero();   // J_b^T r
};

struct ChainMarginals {
  // Information about node k from all factors on nodes <= k (what a filter would hold); the
  // boundary message for a later window that starts at k + 1.
  std::vector<Matrix7d> filtered_information;
  std::vector<Matrix7d> covariance;  // smoothed marginal covariance of each node
  // Gradient of the same past-only cost at the current state: with the filtered information it
  // is the quadratic model 1/2 d^T F d + g^T d of everything up to node k, whose minimum is the
  // filtered (causal) estimate; a window starting after k uses both as its prior.
  std::vector<Vector7d> filtered_gradient;
};

// `unary[k]`: sum of J^T J of the unary factors on node k; `edges[k]` joins k and k+1
// (edges.size() == unary.size() - 1; an all-zero edge breaks the chain). When
// `boundary_information` is set it replaces node 0's unary blocks (node 0 is then a summary of
// everything before the window). `regularization` is added to every diagonal before inversion
// so that unobserved directions give large, finite variances.
// `unary_gradient` (J^T r of the unary factors, optional: empty = zero) and
// `boundary_gradient` feed filtered_gradient.
ChainMarginals ChainMarginalCovariances(const std::vector<Matrix7d>& unary,
                                        const std::vector<ChainEdgeBlocks>& edges,
                                        const std::optional<Matrix7d>& boundary_information,
                                        double regularization = 1e-8,
                                        const std::vector<Vector7d>& unary_gradient = {},
                                        const Vector7d& boundary_gradient = Vector7d::Zero());

// Symmetric inverse of an information matrix (LDLT); used for single-node propagation.
Matrix7d InvertInformation(const Matrix7d& information, double regularization = 1e-8);

}  // namespace geoloc
