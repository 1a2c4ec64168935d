// FitGcps (engine/localization/landmarks/gcp_fit.h): normalised DLT / linear least squares.
#include "engine/localization/landmarks/gcp_fit.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_format.h"

namespace geoloc {
namespace {

// Similarity moving the points' centroid to 0 and their mean distance to sqrt(2).
Eigen::Matrix3d Normaliser(const std::vector<Eigen::Vector2d>& p) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& x : p) c += x;
  c /= static_cast<double>(p.size());
  double d = 0;
  for (const auto& x : p) d += (x - c).norm();
  d /= static_cast<double>(p.size());
  const double s = d > 0 ? std::sqrt(2.0) / d : 1.0;
  Eigen::Matrix3d t;
  t << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
  return t;
}

Eigen::Vector2d Apply(const Eigen::Matrix3d& m, const Eigen::Vector2d& p) {
  const Eigen::Vector3d h = m * p.homogeneous();
  return h.hnormalized();
}

}  // namespace

absl::Status GcpFitOptions::Validate() const {
  if (!(min_spread_ratio >= 0 && min_spread_ratio < 1)) {
    return absl::InvalidArgumentError("min_spread_ratio must be in [0, 1)");
  }
  if (!(max_condition_number > 1)) return absl::InvalidArgumentError("max_condition_number > 1");
  if (!(max_residual >= 0)) return absl::InvalidArgumentError("max_residual must be >= 0");
  return absl::OkStatus();
}

Eigen::Vector2d GcpFit::Map(const Eigen::Vector2d& source) const {
  return Apply(target_from_source, source);
}

double GcpFit::Leverage(const Eigen::Vector2d& source) const {
  if (homography) return 0;
  const Eigen::Vector3d x = source_normaliser * source.homogeneous();
  return x.dot(normal_inverse * x);
}

absl::StatusOr<GcpFit> FitGcps(const std::vector<Eigen::Vector2d>& source,
                               const std::vector<Eigen::Vector2d>& target,
                               const GcpFitOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const size_t n = source.size();
  const size_t min_points = options.homography ? 4 : 3;
  if (n != target.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%d source points but %d target points", n, target.size()));
  }
  if (n < min_points) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%d control points; at least %d are needed for a%s fit", n, min_points,
        options.homography ? " homography" : "n affine"));
  }
  for (size_t i = 0; i < n; ++i) {
    if (!source[i].allFinite() || !target[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrFormat("control point %d is not finite", i));
    }
  }
  GcpFit fit;
  fit.homography = options.homography;
  // Spread: principal axes of the source points (collinear points have a zero minor axis).
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& x : source) c += x;
  c /= static_cast<double>(n);
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (const auto& x : source) scatter += (x - c) * (x - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  const double major = std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
  const double minor = std::sqrt(std::max(0.0, eig.eigenvalues()(0)));
  fit.spread_ratio = major > 0 ? minor / major : 0;
  if (fit.spread_ratio <= options.min_spread_ratio) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "control points are collinear or coincident (spread ratio %.3g <= %.3g)",
        fit.spread_ratio, options.min_spread_ratio));
  }
  const Eigen::Matrix3d ts = Normaliser(source), tt = Normaliser(target);
  fit.source_normaliser = ts;
  std::vector<Eigen::Vector2d> s(n), t(n);
  for (size_t i = 0; i < n; ++i) {
    s[i] = Apply(ts, source[i]);
    t[i] = Apply(tt, target[i]);
  }
  Eigen::Matrix3d model = Eigen::Matrix3d::Identity();
  if (!options.homography) {
    Eigen::MatrixXd a(n, 3);
    Eigen::MatrixXd b(n, 2);
    for (size_t i = 0; i < n; ++i) {
      a.row(i) << s[i].x(), s[i].y(), 1;
      b.row(i) << t[i].x(), t[i].y();
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const auto& sv = svd.singularValues();
    fit.condition_number = sv(2) > 0 ? sv(0) / sv(2) : 1e300;
    if (fit.condition_number > options.max_condition_number) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "ill-conditioned affine fit (condition number %.3g > %.3g)", fit.condition_number,
          options.max_condition_number));
    }
    const Eigen::MatrixXd x = svd.solve(b);  // 3 x 2
    model.block<2, 3>(0, 0) = x.transpose();
    fit.normal_inverse = (a.transpose() * a).inverse();
  } else {
    Eigen::MatrixXd a(2 * n, 9);
    for (size_t i = 0; i < n; ++i) {
      const double x = s[i].x(), y = s[i].y(), u = t[i].x(), v = t[i].y();
      a.row(2 * i) << -x, -y, -1, 0, 0, 0, u * x, u * y, u;
      a.row(2 * i + 1) << 0, 0, 0, -x, -y, -1, v * x, v * y, v;
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
    const auto& sv = svd.singularValues();
    // The null space is one-dimensional: the second smallest singular value measures it.
    const double second = sv(std::min<Eigen::Index>(7, sv.size() - 1));
    fit.condition_number = second > 0 ? sv(0) / second : 1e300;
    if (fit.condition_number > options.max_condition_number) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "ill-conditioned homography fit (condition number %.3g > %.3g)",
          fit.condition_number, options.max_condition_number));
    }
    const Eigen::VectorXd h = svd.matrixV().col(8);
    model << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  }
  fit.target_from_source = tt.inverse() * model * ts;
  if (std::abs(fit.target_from_source(2, 2)) > 1e-300) {
    fit.target_from_source /= fit.target_from_source(2, 2);
  }
  double ssr = 0;
  fit.residuals.resize(n);
  for (size_t i = 0; i < n; ++i) {
    fit.residuals[i] = (fit.Map(source[i]) - target[i]).norm();
    ssr += fit.residuals[i] * fit.residuals[i];
    fit.max_residual = std::max(fit.max_residual, fit.residuals[i]);
  }
  fit.rms = std::sqrt(ssr / static_cast<double>(n));
  const int dof = options.homography ? 8 : 6;
  const int redundancy = 2 * static_cast<int>(n) - dof;
  fit.sigma = redundancy > 0 ? std::sqrt(ssr / redundancy) : 0;
  // Leverage is unitless (normalised design): Var(mapped point, per axis) = sigma^2 * leverage.
  if (options.max_residual > 0 && fit.max_residual > options.max_residual) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "control points disagree with the %s fit: largest residual %.3g > %.3g",
        options.homography ? "homography" : "affine", fit.max_residual, options.max_residual));
  }
  return fit;
}

}  // namespace geoloc
