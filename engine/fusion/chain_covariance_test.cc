// The O(n) chain recursion against a dense inverse of the assembled information matrix.
#include "engine/fusion/chain_covariance.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

namespace geoloc {
namespace {

Matrix7d RandomJtJ(std::mt19937_64& rng, int rows, double scale) {
  std::normal_distribution<double> g(0, scale);
  Eigen::MatrixXd j(rows, kStateDim);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < kStateDim; ++c) j(r, c) = g(rng);
  return j.transpose() * j;
}

struct Chain {
  std::vector<Matrix7d> unary;
  std::vector<ChainEdgeBlocks> edges;
};

Chain RandomChain(int n, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0, 1);
  Chain c;
  for (int k = 0; k < n; ++k) c.unary.push_back(RandomJtJ(rng, k % 3 == 0 ? 3 : 1, 0.5));
  for (int k = 0; k + 1 < n; ++k) {
    Eigen::MatrixXd ja(7, 7), jb(7, 7);
    for (int r = 0; r < 7; ++r)
      for (int col = 0; col < 7; ++col) ja(r, col) = g(rng), jb(r, col) = g(rng);
    ChainEdgeBlocks e;
    e.out = ja.transpose() * ja;
    e.in = jb.transpose() * jb;
    e.cross = ja.transpose() * jb;
    c.edges.push_back(e);
  }
  return c;
}

Eigen::MatrixXd Dense(const Chain& c) {
  const int n = c.unary.size();
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(7 * n, 7 * n);
  for (int k = 0; k < n; ++k) h.block<7, 7>(7 * k, 7 * k) += c.unary[k];
  for (int k = 0; k + 1 < n; ++k) {
    h.block<7, 7>(7 * k, 7 * k) += c.edges[k].out;
    h.block<7, 7>(7 * (k + 1), 7 * (k + 1)) += c.edges[k].in;
    h.block<7, 7>(7 * k, 7 * (k + 1)) += c.edges[k].cross;
    h.block<7, 7>(7 * (k + 1), 7 * k) += c.edges[k].cross.transpose();
  }
  return h;
}

TEST(ChainMarginalCovariances, MatchesDenseInverse) {
  std::mt19937_64 rng(5);
  const Chain c = RandomChain(30, rng);
  const Eigen::MatrixXd sigma = Dense(c).inverse();
  const ChainMarginals m = ChainMarginalCovariances(c.unary, c.edges, std::nullopt, 0.0);
  for (int k = 0; k < 30; ++k) {
    const Matrix7d dense = sigma.block<7, 7>(7 * k, 7 * k);
    EXPECT_LT((m.covariance[k] - dense).norm(), 1e-9 * (1 + dense.norm())) << k;
  }
  // The last node's filtered information is its full marginal information.
  EXPECT_LT((m.filtered_information[29].inverse() - sigma.block<7, 7>(7 * 29, 7 * 29)).norm(),
            1e-9);
}

TEST(ChainMarginalCovariances, BoundaryInformationSummarisesThePrefix) {
  // Eliminating a prefix then restarting from its filtered information gives the same
  // marginals for the suffix as the whole chain (with the suffix's own factors only).
  std::mt19937_64 rng(6);
  const Chain c = RandomChain(20, rng);
  const ChainMarginals whole = ChainMarginalCovariances(c.unary, c.edges, std::nullopt, 0.0);
  Chain tail;
  tail.unary.assign(c.unary.begin() + 9, c.unary.end());
  tail.edges.assign(c.edges.begin() + 9, c.edges.end());
  const ChainMarginals part =
      ChainMarginalCovariances(tail.unary, tail.edges, whole.filtered_information[9], 0.0);
  for (int k = 0; k < 11; ++k) {
    EXPECT_LT((part.filtered_information[k] - whole.filtered_information[9 + k]).norm(),
              1e-8 * (1 + whole.filtered_information[9 + k].norm()));
  }
  EXPECT_LT((part.covariance[10] - whole.covariance[19]).norm(), 1e-9);
}

TEST(ChainMarginalCovariances, UnobservedDirectionsStayFiniteAndLarge) {
  std::vector<Matrix7d> unary(3, Matrix7d::Zero());
  unary[1].diagonal().head<3>().setConstant(100);
  const ChainMarginals m =
      ChainMarginalCovariances(unary, std::vector<ChainEdgeBlocks>(2), std::nullopt);
  EXPECT_TRUE(m.covariance[1].allFinite());
  EXPECT_NEAR(m.covariance[1](0, 0), 0.01, 1e-6);
  EXPECT_GT(m.covariance[1](4, 4), 1e6);
}

}  // namespace
}  // namespace geoloc
