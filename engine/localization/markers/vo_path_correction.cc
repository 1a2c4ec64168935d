// Metric VO path correction (see vo_path_correction.h).
#include "engine/localization/markers/vo_path_correction.h"
#include "engine/localization/markers/sample_median.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

Eigen::Vector3d RotationVector(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  return aa.angle() * aa.axis();
}

Eigen::Quaterniond FromRotationVector(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

using markers_internal::SampleMedian;

// Piecewise-linear interpolation over sorted knots (x, value), constant beyond the ends.
template <typename T>
T Interpolate(const std::vector<std::pair<double, T>>& knots, double x) {
  if (x <= knots.front().first) return knots.front().second;
  if (x >= knots.back().first) return knots.back().second;
  const auto it = std::upper_bound(knots.begin(), knots.end(), x,
                                   [](double v, const std::pair<double, T>& k) { return v < k.first; });
  const auto& hi = *it;
  const auto& lo = *(it - 1);
  const double t = (x - lo.first) / (hi.first - lo.first);
  return T((1 - t) * lo.second + t * hi.second);
}

}  // namespace

absl::Status VoPathCorrectionOptions::Validate() const {
  if (scale_half_window < 0) return absl::InvalidArgumentError("scale_half_window must be >= 0");
  return absl::OkStatus();
}

absl::Status LogScaleSmootherOptions::Validate() const {
  if (!(walk_sigma > 0) || !(cauchy_k > 0) || robust_rounds < 0) {
    return absl::InvalidArgumentError(
        "log-scale smoother: walk_sigma and cauchy_k must be > 0, robust_rounds >= 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<double>> SmoothLogScale(int n, const std::vector<LogScaleObservation>& observations,
                                                   const LogScaleSmootherOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (n < 1) return absl::InvalidArgumentError("log-scale smoother: empty path");
  if (observations.empty()) return absl::InvalidArgumentError("log-scale smoother: no observation");
  for (const LogScaleObservation& o : observations) {
    if (o.keyframe < 0 || o.keyframe >= n) {
      return absl::InvalidArgumentError(absl::StrCat("log-scale observation at keyframe ", o.keyframe,
                                                     " outside the path of ", n));
    }
    if (!std::isfinite(o.log_scale) || !(o.sigma > 0) || !std::isfinite(o.sigma)) {
      return absl::InvalidArgumentError("log-scale observations need a finite value and sigma > 0");
    }
  }
  const double q = 1 / (options.walk_sigma * options.walk_sigma);
  std::vector<double> weight(observations.size(), 1.0), x(n, 0.0);
  for (int round = 0; round <= options.robust_rounds; ++round) {
    // Normal equations: diagonal d, off-diagonal -q, right-hand side b.
    std::vector<double> d(n, 0.0), b(n, 0.0);
    for (int k = 0; k + 1 < n; ++k) d[k] += q, d[k + 1] += q;
    for (size_t i = 0; i < observations.size(); ++i) {
      const LogScaleObservation& o = observations[i];
      const double w = weight[i] / (o.sigma * o.sigma);
      d[o.keyframe] += w;
      b[o.keyframe] += w * o.log_scale;
    }
    // Thomas algorithm (the matrix is symmetric positive definite with >= 1 observation).
    std::vector<double> c(n, 0.0);
    for (int k = 0; k < n; ++k) {
      const double denom = d[k] - (k > 0 ? -q * c[k - 1] : 0.0);
      if (!(denom > 0)) return absl::InternalError("log-scale smoother: singular system");
      c[k] = (k + 1 < n ? -q : 0.0) / denom;
      b[k] = (b[k] - (k > 0 ? -q * b[k - 1] : 0.0)) / denom;
    }
    x[n - 1] = b[n - 1];
    for (int k = n - 2; k >= 0; --k) x[k] = b[k] - c[k] * x[k + 1];
    if (round == options.robust_rounds) break;
    for (size_t i = 0; i < observations.size(); ++i) {
      const LogScaleObservation& o = observations[i];
      const double r = (x[o.keyframe] - o.log_scale) / (o.sigma * options.cauchy_k);
      weight[i] = 1 / (1 + r * r);
    }
  }
  return x;
}

absl::StatusOr<VoPathCorrection> CorrectVoPath(const std::vector<Rigid3d>& vo_from_cam, int anchor,
                                               const std::vector<ScaleSample>& scales,
                                               const std::vector<TiltAnchor>& tilts,
                                               const VoPathCorrectionOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const int n = static_cast<int>(vo_from_cam.size());
  if (n == 0) return absl::InvalidArgumentError("empty VO path");
  if (anchor < 0 || anchor >= n) {
    return absl::InvalidArgumentError(absl::StrCat("anchor ", anchor, " outside the path of ", n));
  }
  if (scales.empty()) return absl::InvalidArgumentError("no scale sample");
  for (const Rigid3d& pose : vo_from_cam) {
    if (!pose.translation.allFinite() || !IsValidRotation(pose.rotation)) {
      return absl::InvalidArgumentError("invalid VO pose");
    }
  }
  // Scale knots: per sampled keyframe, the median log scale of the samples nearby.
  std::vector<std::pair<int, double>> samples;
  for (const ScaleSample& s : scales) {
    if (s.keyframe < 0 || s.keyframe >= n) {
      return absl::InvalidArgumentError(absl::StrCat("scale sample at keyframe ", s.keyframe, " outside the path"));
    }
    if (!(s.metres_per_vo_unit > 0) || !std::isfinite(s.metres_per_vo_unit)) {
      return absl::InvalidArgumentError("scale samples must be positive and finite");
    }
    samples.emplace_back(s.keyframe, std::log(s.metres_per_vo_unit));
  }
  std::sort(samples.begin(), samples.end());
  std::vector<std::pair<double, double>> scale_knots;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (i > 0 && samples[i].first == samples[i - 1].first) continue;
    std::vector<double> near;
    for (const auto& [k, v] : samples) {
      if (std::abs(k - samples[i].first) <= options.scale_half_window) near.push_back(v);
    }
    scale_knots.emplace_back(samples[i].first, SampleMedian(near));
  }
  // Tilt knots (rotation vectors); none: no tilt correction.
  std::vector<std::pair<double, Eigen::Vector3d>> tilt_knots;
  for (const TiltAnchor& t : tilts) {
    if (t.keyframe < 0 || t.keyframe >= n) {
      return absl::InvalidArgumentError(absl::StrCat("tilt anchor at keyframe ", t.keyframe, " outside the path"));
    }
    if (!IsValidRotation(t.correction)) return absl::InvalidArgumentError("invalid tilt rotation");
    tilt_knots.emplace_back(t.keyframe, RotationVector(t.correction));
  }
  std::sort(tilt_knots.begin(), tilt_knots.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  for (size_t i = 1; i < tilt_knots.size(); ++i) {
    if (tilt_knots[i].first == tilt_knots[i - 1].first) {
      return absl::InvalidArgumentError("two tilt anchors at one keyframe");
    }
  }
  auto log_scale_at = [&](double x) { return Interpolate(scale_knots, x); };
  auto tilt_at = [&](double x) -> Eigen::Vector3d {
    return tilt_knots.empty() ? Eigen::Vector3d::Zero() : Interpolate(tilt_knots, x);
  };

  VoPathCorrection out;
  out.metric_from_cam.resize(n);
  out.metres_per_vo_unit.resize(n);
  out.tilt_rad.resize(n);
  for (int k = 0; k < n; ++k) {
    out.metres_per_vo_unit[k] = std::exp(log_scale_at(k));
    out.tilt_rad[k] = tilt_at(k);
    out.metric_from_cam[k].rotation =
        (FromRotationVector(out.tilt_rad[k]) * vo_from_cam[k].rotation).normalized();
  }
  out.anchor_scale = out.metres_per_vo_unit[anchor];
  out.metric_from_cam[anchor].translation = out.anchor_scale * vo_from_cam[anchor].translation;
  auto step = [&](int from, int to) {  // corrected VO step from keyframe `from` to `to`
    const double mid = 0.5 * (from + to);
    return Eigen::Vector3d(std::exp(log_scale_at(mid)) *
                           (FromRotationVector(tilt_at(mid)) *
                            (vo_from_cam[to].translation - vo_from_cam[from].translation)));
  };
  for (int k = anchor + 1; k < n; ++k) {
    out.metric_from_cam[k].translation = out.metric_from_cam[k - 1].translation + step(k - 1, k);
  }
  for (int k = anchor - 1; k >= 0; --k) {
    out.metric_from_cam[k].translation = out.metric_from_cam[k + 1].translation + step(k + 1, k);
  }
  return out;
}

}  // namespace geoloc
