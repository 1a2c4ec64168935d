// Multiple line convergence (see line_convergence.h).
#include "engine/localization/markers/line_convergence.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct UnitRay {
  Eigen::Vector3d a;
  Eigen::Vector3d n;
};

// p = S^+ C of eq. 12-14 with per-ray weights.
Eigen::Vector3d SolveWeighted(const std::vector<UnitRay>& rays, const std::vector<double>& w) {
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < rays.size(); ++i) {
    if (w[i] <= 0) continue;
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - rays[i].n * rays[i].n.transpose();
    s += w[i] * p;
    c += w[i] * p * rays[i].a;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(s, Eigen::ComputeFullU | Eigen::ComputeFullV);
  svd.setThreshold(1e-12);
  return svd.solve(c);
}

double PerpendicularDistance(const UnitRay& ray, const Eigen::Vector3d& p) {
  return (p - ray.a - ray.n * ray.n.dot(p - ray.a)).norm();
}

// Residual in the options' unit: angle between the ray and the camera->point direction, or the
// perpendicular distance.
double Residual(const UnitRay& ray, const Eigen::Vector3d& p, bool angular) {
  const Eigen::Vector3d v = p - ray.a;
  if (!angular) return PerpendicularDistance(ray, p);
  return std::atan2(ray.n.cross(v).norm(), ray.n.dot(v));
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  return values[mid];
}

double RobustWeight(RayLoss loss, double r, double scale) {
  const double a = std::abs(r) / scale;
  switch (loss) {
    case RayLoss::kNone: return 1;
    case RayLoss::kHuber: return a <= 1 ? 1 : 1 / a;
    case RayLoss::kCauchy: return 1 / (1 + a * a);
  }
  return 1;
}

// Geometric weight turning squared distances into squared angles.
double GeometricWeight(const UnitRay& ray, const Eigen::Vector3d& p, bool angular) {
  if (!angular) return 1;
  return 1 / std::max(1e-12, (p - ray.a).squaredNorm());
}

}  // namespace

absl::Status LineConvergenceOptions::Validate() const {
  if (!(loss_k > 0) || !(min_loss_scale > 0) || !(ransac_threshold > 0) || !(min_sigma > 0)) {
    return absl::InvalidArgumentError("loss_k, min_loss_scale, ransac_threshold, min_sigma must be > 0");
  }
  if (max_iterations < 1 || ransac_iterations < 0) {
    return absl::InvalidArgumentError("max_iterations must be >= 1, ransac_iterations >= 0");
  }
  if (min_rays < 2) return absl::InvalidArgumentError("min_rays must be >= 2");
  if (!(min_baseline_angle_deg >= 0 && min_baseline_angle_deg < 90)) {
    return absl::InvalidArgumentError("min_baseline_angle_deg must be in [0, 90)");
  }
  if (!(outlier_weight >= 0 && outlier_weight < 1)) {
    return absl::InvalidArgumentError("outlier_weight must be in [0, 1)");
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Vector3d> LeastSquaresRayPoint(const std::vector<Ray>& rays) {
  if (rays.size() < 2) return absl::InvalidArgumentError("need at least 2 rays");
  std::vector<UnitRay> unit;
  for (const Ray& r : rays) {
    const double norm = r.direction.norm();
    if (!r.origin.allFinite() || !r.direction.allFinite() || norm < 1e-15) {
      return absl::InvalidArgumentError("ray with zero or non-finite direction / origin");
    }
    unit.push_back({r.origin, r.direction / norm});
  }
  return SolveWeighted(unit, std::vector<double>(unit.size(), 1.0));
}

double SumSquaredRayDistances(const std::vector<Ray>& rays, const Eigen::Vector3d& point) {
  double sum = 0;
  for (const Ray& r : rays) {
    const double d = PerpendicularDistance({r.origin, r.direction.normalized()}, point);
    sum += d * d;
  }
  return sum;
}

absl::StatusOr<LineConvergence> ConvergeRays(const std::vector<Ray>& rays,
                                             const LineConvergenceOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (static_cast<int>(rays.size()) < options.min_rays) {
    return absl::InvalidArgumentError(
        absl::StrCat("need at least ", options.min_rays, " rays, got ", rays.size()));
  }
  std::vector<UnitRay> unit;
  for (const Ray& r : rays) {
    const double norm = r.direction.norm();
    if (!r.origin.allFinite() || !r.direction.allFinite() || norm < 1e-15) {
      return absl::InvalidArgumentError("ray with zero or non-finite direction / origin");
    }
    unit.push_back({r.origin, r.direction / norm});
  }
  const int n = static_cast<int>(unit.size());
  const bool angular = options.angular_residuals;
  const double cos_min_angle = std::cos(options.min_baseline_angle_deg * kPi / 180);

  // Start: the best ray pair by MSAC cost, or the plain least-squares point.
  Eigen::Vector3d p = SolveWeighted(unit, std::vector<double>(n, 1.0));
  if (options.ransac_iterations > 0 && n >= 3 && options.loss != RayLoss::kNone) {
    std::mt19937_64 rng(options.seed);
    std::uniform_int_distribution<int> pick(0, n - 1);
    const double th2 = options.ransac_threshold * options.ransac_threshold;
    auto cost = [&](const Eigen::Vector3d& q) {
      double c = 0;
      for (const UnitRay& r : unit) c += std::min(th2, std::pow(Residual(r, q, angular), 2));
      return c;
    };
    double best = cost(p);
    for (int it = 0; it < options.ransac_iterations; ++it) {
      const int i = pick(rng), j = pick(rng);
      if (i == j || std::abs(unit[i].n.dot(unit[j].n)) > cos_min_angle) continue;
      const std::vector<UnitRay> pair = {unit[i], unit[j]};
      const Eigen::Vector3d q = SolveWeighted(pair, {1.0, 1.0});
      const double c = cost(q);
      if (c < best) {
        best = c;
        p = q;
      }
    }
  }

  // IRLS with a MAD scale.
  LineConvergence out;
  std::vector<double> robust(n, 1.0), weights(n, 1.0), residuals(n, 0.0);
  double scale = options.min_loss_scale;
  for (int it = 0; it < options.max_iterations; ++it) {
    for (int i = 0; i < n; ++i) residuals[i] = Residual(unit[i], p, angular);
    std::vector<double> abs_res(n);
    for (int i = 0; i < n; ++i) abs_res[i] = std::abs(residuals[i]);
    scale = std::max(options.min_loss_scale, options.loss_k * 1.4826 * Median(abs_res));
    for (int i = 0; i < n; ++i) {
      robust[i] = RobustWeight(options.loss, residuals[i], scale);
      weights[i] = robust[i] * GeometricWeight(unit[i], p, angular);
    }
    const Eigen::Vector3d next = SolveWeighted(unit, weights);
    out.iterations = it + 1;
    const double step = (next - p).norm();
    p = next;
    if (step <= 1e-12 * (1 + p.norm())) break;
  }
  for (int i = 0; i < n; ++i) {
    residuals[i] = Residual(unit[i], p, angular);
    robust[i] = RobustWeight(options.loss, residuals[i], scale);
  }

  out.point = p;
  out.residuals = residuals;
  out.inliers.assign(n, false);
  std::vector<int> inl;
  for (int i = 0; i < n; ++i) {
    if (options.loss == RayLoss::kNone || robust[i] >= options.outlier_weight) {
      out.inliers[i] = true;
      inl.push_back(i);
    }
  }
  out.inlier_count = static_cast<int>(inl.size());
  if (out.inlier_count < options.min_rays) {
    return absl::FailedPreconditionError(
        absl::StrCat("only ", out.inlier_count, " inlier rays of ", n));
  }
  // Conditioning over the inliers.
  double min_cos = 1;
  Eigen::Matrix3d s_unit = Eigen::Matrix3d::Zero();
  for (size_t a = 0; a < inl.size(); ++a) {
    s_unit += Eigen::Matrix3d::Identity() - unit[inl[a]].n * unit[inl[a]].n.transpose();
    for (size_t b = a + 1; b < inl.size(); ++b) {
      min_cos = std::min(min_cos, unit[inl[a]].n.dot(unit[inl[b]].n));
    }
  }
  out.max_baseline_angle_rad = std::acos(std::clamp(min_cos, -1.0, 1.0));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(s_unit / out.inlier_count);
  out.min_eigenvalue = std::max(0.0, eig.eigenvalues()(0));
  if (out.max_baseline_angle_rad < options.min_baseline_angle_deg * kPi / 180) {
    return absl::FailedPreconditionError(absl::StrCat(
        "near-parallel rays: largest baseline angle ", out.max_baseline_angle_rad * 180 / kPi,
        " deg < ", options.min_baseline_angle_deg, " deg"));
  }
  for (int i : inl) {
    if (unit[i].n.dot(p - unit[i].a) <= 0) {
      return absl::FailedPreconditionError("converged point lies behind an inlier camera");
    }
  }
  // Covariance: sigma^2 (sum w_i P_i / range_i^2)^-1, sigma from the weighted residuals.
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  double ssr = 0, wsum = 0;
  for (int i : inl) {
    const Eigen::Matrix3d proj = Eigen::Matrix3d::Identity() - unit[i].n * unit[i].n.transpose();
    information += robust[i] * GeometricWeight(unit[i], p, angular) * proj;
    ssr += robust[i] * residuals[i] * residuals[i];
    wsum += robust[i];
  }
  const double dof = std::max(1.0, 2.0 * out.inlier_count - 3.0);
  // Normalize by the mean weight so down-weighted rays do not shrink sigma.
  const double mean_w = wsum / out.inlier_count;
  out.sigma = std::max(options.min_sigma, std::sqrt(ssr / dof / std::max(1e-12, mean_w)));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> info_eig(information);
  if (info_eig.eigenvalues()(0) <= 1e-15 * std::max(1.0, info_eig.eigenvalues()(2))) {
    return absl::FailedPreconditionError("singular ray geometry");
  }
  out.covariance = out.sigma * out.sigma * information.inverse() * mean_w;
  return out;
}

}  // namespace geoloc
