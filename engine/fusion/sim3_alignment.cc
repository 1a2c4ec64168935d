// Umeyama similarity alignment and its RANSAC wrapper with the collinear-track fallback.
#include "engine/fusion/sim3_alignment.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::StatusOr<Sim3d> UmeyamaAlignment(const std::vector<Eigen::Vector3d>& src,
                                       const std::vector<Eigen::Vector3d>& dst,
                                       const std::vector<double>& weights) {
  const size_t n = src.size();
  if (n != dst.size() || (!weights.empty() && weights.size() != n)) {
    return absl::InvalidArgumentError("UmeyamaAlignment: size mismatch");
  }
  if (n < 3) return absl::InvalidArgumentError("UmeyamaAlignment: needs >= 3 points");
  double w_sum = 0;
  Eigen::Vector3d mu_s = Eigen::Vector3d::Zero(), mu_d = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    w_sum += w;
    mu_s += w * src[i];
    mu_d += w * dst[i];
  }
  if (!(w_sum > 0)) return absl::InvalidArgumentError("UmeyamaAlignment: weights sum to 0");
  mu_s /= w_sum;
  mu_d /= w_sum;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_s = 0;
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    cov += w * (dst[i] - mu_d) * (src[i] - mu_s).transpose();
    var_s += w * (src[i] - mu_s).squaredNorm();
  }
  cov /= w_sum;
  var_s /= w_sum;
  if (!(var_s > 1e-20)) {
    return absl::FailedPreconditionError("UmeyamaAlignment: source points coincide");
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d s_mat = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s_mat(2, 2) = -1;
  const Eigen::Matrix3d r = svd.matrixU() * s_mat * svd.matrixV().transpose();
  const double scale = (svd.singularValues().asDiagonal() * s_mat).trace() / var_s;
  if (!(scale > 0) || !std::isfinite(scale)) {
    return absl::FailedPreconditionError("UmeyamaAlignment: degenerate configuration");
  }
  return Sim3d(scale, Eigen::Quaterniond(r).normalized(), mu_d - scale * (r * mu_s));
}

Eigen::Quaterniond MeanRotation(const std::vector<Eigen::Quaterniond>& rotations) {
  if (rotations.empty()) return Eigen::Quaterniond::Identity();
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (const Eigen::Quaterniond& q : rotations) m += q.coeffs() * q.coeffs().transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(m);
  Eigen::Quaterniond mean;
  mean.coeffs() = eig.eigenvectors().col(3);
  return mean.normalized();
}

namespace {

// Least-squares scale and translation for a fixed rotation.
Sim3d FitScaleTranslation(const std::vector<Eigen::Vector3d>& src,
                          const std::vector<Eigen::Vector3d>& dst, const Eigen::Quaterniond& r) {
  Eigen::Vector3d mu_s = Eigen::Vector3d::Zero(), mu_d = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    mu_s += src[i];
    mu_d += dst[i];
  }
  mu_s /= src.size();
  mu_d /= src.size();
  double num = 0, den = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    const Eigen::Vector3d rs = r * (src[i] - mu_s);
    num += (dst[i] - mu_d).dot(rs);
    den += rs.squaredNorm();
  }
  const double s = den > 0 ? std::max(num / den, 1e-12) : 1.0;
  return Sim3d(s, r, mu_d - s * (r * mu_s));
}

double Threshold(const AlignmentCorrespondence& c, const RobustAlignmentOptions& options) {
  return std::max(options.inlier_threshold_m, 3 * c.sigma_m);
}

}  // namespace

absl::StatusOr<RobustAlignmentResult> RobustSim3Alignment(
    const std::vector<AlignmentCorrespondence>& corr,
    const std::vector<Eigen::Vector3d>& down_in_vo, const RobustAlignmentOptions& options) {
  const int n = static_cast<int>(corr.size());
  const int min_inliers = std::max(3, options.min_inliers);
  if (n < min_inliers) {
    return absl::FailedPreconditionError(
        absl::StrCat("alignment needs ", min_inliers, " fixes, have ", n));
  }
  // Candidate triples: all of them when few, else random ones (deterministic seed).
  std::vector<std::array<int, 3>> triples;
  const int64_t all = static_cast<int64_t>(n) * (n - 1) * (n - 2) / 6;
  if (all <= options.max_iterations) {
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        for (int c = b + 1; c < n; ++c) triples.push_back({a, b, c});
  } else {
    std::mt19937_64 rng(options.seed);
    std::uniform_int_distribution<int> pick(0, n - 1);
    while (static_cast<int>(triples.size()) < options.max_iterations) {
      const int a = pick(rng), b = pick(rng), c = pick(rng);
      if (a != b && b != c && a != c) triples.push_back({a, b, c});
    }
  }
  auto score = [&](const Sim3d& sim, std::vector<bool>* inliers) {
    double cost = 0;
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const double th = Threshold(corr[i], options);
      const double r2 = (corr[i].point_in_enu - sim * corr[i].point_in_vo).squaredNorm();
      const bool in = r2 <= th * th;
      if (inliers != nullptr) (*inliers)[i] = in;
      count += in;
      cost += std::min(r2, th * th) / (th * th);  // MSAC
    }
    return std::make_pair(count, cost);
  };
  int best_count = 0;
  double best_cost = 1e300;
  Sim3d best;
  for (const auto& t : triples) {
    absl::StatusOr<Sim3d> sim = UmeyamaAlignment(
        {corr[t[0]].point_in_vo, corr[t[1]].point_in_vo, corr[t[2]].point_in_vo},
        {corr[t[0]].point_in_enu, corr[t[1]].point_in_enu, corr[t[2]].point_in_enu});
    if (!sim.ok()) continue;
    const auto [count, cost] = score(*sim, nullptr);
    if (count > best_count || (count == best_count && cost < best_cost)) {
      best_count = count;
      best_cost = cost;
      best = *sim;
    }
  }
  if (best_count < min_inliers) {
    return absl::FailedPreconditionError(
        absl::StrCat("alignment: only ", best_count, " consistent fixes of ", n));
  }
  RobustAlignmentResult result;
  result.inliers.assign(n, false);
  score(best, &result.inliers);
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<Eigen::Quaterniond> rotations;
  for (int round = 0; round < 2; ++round) {
    src.clear();
    dst.clear();
    rotations.clear();
    for (int i = 0; i < n; ++i) {
      if (!result.inliers[i]) continue;
      src.push_back(corr[i].point_in_vo);
      dst.push_back(corr[i].point_in_enu);
      if (corr[i].enu_from_vo_rotation) rotations.push_back(*corr[i].enu_from_vo_rotation);
    }
    if (static_cast<int>(src.size()) < min_inliers) {
      return absl::FailedPreconditionError("alignment: consensus set too small after refit");
    }
    absl::StatusOr<Sim3d> refit = UmeyamaAlignment(src, dst);
    if (!refit.ok()) return refit.status();
    best = *refit;
    if (round == 0) score(best, &result.inliers);
  }
  // Spread of the consensus set in ENU: along-track and lateral (PCA).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : dst) mean += p;
  mean /= dst.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : dst) cov += (p - mean) * (p - mean).transpose();
  cov /= dst.size();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const double total_rms = std::sqrt(std::max(0.0, cov.trace()));
  const double lateral_rms = std::sqrt(std::max(0.0, eig.eigenvalues()(0) + eig.eigenvalues()(1)));
  if (total_rms < options.min_spread_m) {
    return absl::FailedPreconditionError(absl::StrCat("alignment: fixes span only ", total_rms,
                                                      " m RMS, need ", options.min_spread_m));
  }
  if (lateral_rms < options.min_lateral_spread_m) {
    result.collinear = true;
    Eigen::Quaterniond r;
    if (!rotations.empty()) {
      r = MeanRotation(rotations);
    } else if (!down_in_vo.empty()) {
      // Rotate about the track axis u so that the VO gravity directions point down in ENU:
      // maximise sum b . Rot(u, phi) a_i, closed form phi = atan2(B, A).
      const Eigen::Vector3d u = eig.eigenvectors().col(2).normalized();
      const Eigen::Vector3d b(0, 0, -1);
      double a_term = 0, b_term = 0;
      for (const Eigen::Vector3d& d : down_in_vo) {
        const Eigen::Vector3d a = best.rotation * d.normalized();
        a_term += b.dot(a) - u.dot(a) * u.dot(b);
        b_term += b.dot(u.cross(a));
      }
      r = (Eigen::Quaterniond(Eigen::AngleAxisd(std::atan2(b_term, a_term), u)) * best.rotation)
              .normalized();
    } else if (options.allow_unobserved_roll) {
      result.roll_unobserved = true;
      r = best.rotation;  // Umeyama's: right along the track, arbitrary about it
    } else {
      return absl::FailedPreconditionError(
          "alignment: fixes are collinear and carry no orientation or gravity");
    }
    best = FitScaleTranslation(src, dst, r);
  }
  result.enu_from_vo = best;
  score(best, &result.inliers);
  double sum2 = 0;
  result.num_inliers = 0;
  for (int i = 0; i < n; ++i) {
    if (!result.inliers[i]) continue;
    ++result.num_inliers;
    sum2 += (corr[i].point_in_enu - best * corr[i].point_in_vo).squaredNorm();
  }
  if (result.num_inliers < min_inliers) {
    return absl::FailedPreconditionError("alignment: consensus lost after the collinear fit");
  }
  result.rms_m = std::sqrt(sum2 / result.num_inliers);
  return result;
}

}  // namespace geoloc
