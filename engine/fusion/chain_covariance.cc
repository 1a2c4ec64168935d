// Forward elimination S_k = F_k + out_k, F_{k+1} = U_{k+1} + in_k - cross_k^T S_k^-1 cross_k,
// backward Sigma_n = F_n^-1, Sigma_k = S_k^-1 + S_k^-1 cross_k Sigma_{k+1} cross_k^T S_k^-1.
#include "engine/fusion/chain_covariance.h"

#include <Eigen/Cholesky>

namespace geoloc {

Matrix7d InvertInformation(const Matrix7d& information, double regularization) {
  Matrix7d sym = 0.5 * (information + information.transpose());
  sym.diagonal().array() += regularization;
  Matrix7d inv = sym.ldlt().solve(Matrix7d::Identity());
  return 0.5 * (inv + inv.transpose());
}

ChainMarginals ChainMarginalCovariances(const std::vector<Matrix7d>& unary,
                                        const std::vector<ChainEdgeBlocks>& edges,
                                        const std::optional<Matrix7d>& boundary_information,
                                        double regularization,
                                        const std::vector<Vector7d>& unary_gradient,
                                        const Vector7d& boundary_gradient) {
  const size_t n = unary.size();
  ChainMarginals out;
  out.filtered_information.resize(n);
  out.covariance.resize(n);
  out.filtered_gradient.assign(n, Vector7d::Zero());
  if (n == 0) return out;
  auto unary_g = [&](size_t k) {
    return unary_gradient.size() == n ? unary_gradient[k] : Vector7d(Vector7d::Zero());
  };
  out.filtered_gradient[0] = boundary_information ? boundary_gradient : unary_g(0);
  // S_k^-1 (eliminated node k including its outgoing edge) kept for the backward pass.
  std::vector<Matrix7d> s_inv(n);
  out.filtered_information[0] = boundary_information ? *boundary_information : unary[0];
  for (size_t k = 0; k + 1 < n; ++k) {
    s_inv[k] = InvertInformation(out.filtered_information[k] + edges[k].out, regularization);
    const Matrix7d& c = edges[k].cross;
    Matrix7d f = unary[k + 1] + edges[k].in - c.transpose() * s_inv[k] * c;
    out.filtered_information[k + 1] = 0.5 * (f + f.transpose());
    out.filtered_gradient[k + 1] =
        unary_g(k + 1) + edges[k].gradient_in -
        c.transpose() * (s_inv[k] * (out.filtered_gradient[k] + edges[k].gradient_out));
  }
  out.covariance[n - 1] = InvertInformation(out.filtered_information[n - 1], regularization);
  for (size_t k = n - 1; k-- > 0;) {
    const Matrix7d g = s_inv[k] * edges[k].cross;
    Matrix7d sigma = s_inv[k] + g * out.covariance[k + 1] * g.transpose();
    out.covariance[k] = 0.5 * (sigma + sigma.transpose());
  }
  return out;
}

}  // namespace geoloc
