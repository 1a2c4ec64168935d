// SimulateVo: integration of perturbed relative motions.
#include "tests/sim/vo_sim.h"

#include <cmath>

namespace geoloc::sim {
namespace {

Eigen::Quaterniond RandomRotation(Rng& rng) {
  Eigen::Quaterniond q(rng.Normal(), rng.Normal(), rng.Normal(), rng.Normal());
  return q.normalized();
}

Eigen::Quaterniond SmallRotation(Rng& rng, double sigma_rad) {
  const Eigen::Vector3d w(rng.Normal(0, sigma_rad), rng.Normal(0, sigma_rad), rng.Normal(0, sigma_rad));
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

}  // namespace

absl::Status VoOptions::Validate() const {
  if (scale_walk_pct_per_sqrt100m < 0 || rotation_walk_deg_per_sqrt100m < 0 || translation_noise < 0 ||
      resets_per_km < 0)
    return absl::InvalidArgumentError("VO noise parameters must be >= 0");
  if (!(min_initial_scale > 0 && max_initial_scale >= min_initial_scale))
    return absl::InvalidArgumentError("need 0 < min_initial_scale <= max_initial_scale");
  return absl::OkStatus();
}

Eigen::Vector3d VoTrack::ToVo(int i, const Rigid3d& enu_from_cam_i, const Eigen::Vector3d& x) const {
  const Eigen::Vector3d in_cam = enu_from_cam_i.Inverse() * x;
  return vo_from_cam[i] * (scale[i] * in_cam);
}

VoTrack SimulateVo(const std::vector<Rigid3d>& truth, const VoOptions& o, Rng& rng) {
  VoTrack vo;
  double lambda = 1;
  for (size_t i = 0; i < truth.size(); ++i) {
    const double step = i == 0 ? 0 : (truth[i].translation - truth[i - 1].translation).norm();
    const bool reset = i > 0 && static_cast<int>(i) - vo.segments.back().first_frame >= 10 &&
                       rng.Bernoulli(o.resets_per_km * step / 1000.0);
    if (i == 0 || reset) {
      VoSegment seg;
      seg.first_frame = static_cast<int>(i);
      const double s0 = std::exp(rng.Uniform(std::log(o.min_initial_scale), std::log(o.max_initial_scale)));
      seg.vo_from_enu = Sim3d(s0, RandomRotation(rng),
                              Eigen::Vector3d(rng.Uniform(-50, 50), rng.Uniform(-50, 50), rng.Uniform(-50, 50)));
      seg.drift_sign = rng.Bernoulli(0.5) ? 1 : -1;
      vo.segments.push_back(seg);
      lambda = 1;
      vo.vo_from_cam.push_back(seg.vo_from_enu.TransformPose(truth[i]));
      vo.scale.push_back(s0);
      vo.segment.push_back(static_cast<int>(vo.segments.size()) - 1);
      continue;
    }
    const VoSegment& seg = vo.segments.back();
    const double hundreds = step / 100.0;
    lambda *= std::exp(seg.drift_sign * o.scale_drift_pct_per_100m / 100.0 * hundreds +
                       o.scale_walk_pct_per_sqrt100m / 100.0 * std::sqrt(hundreds) * rng.Normal());
    const double scale = seg.vo_from_enu.scale * lambda;
    const Rigid3d delta = truth[i - 1].Inverse() * truth[i];  // cam_{i-1} from cam_i
    const Eigen::Quaterniond noise =
        SmallRotation(rng, o.rotation_walk_deg_per_sqrt100m * M_PI / 180.0 * std::sqrt(hundreds));
    Eigen::Vector3d t = delta.translation;
    t += o.translation_noise * step *
         Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal());
    const Rigid3d noisy((delta.rotation * noise).normalized(), scale * t);
    vo.vo_from_cam.push_back(vo.vo_from_cam.back() * noisy);
    vo.scale.push_back(scale);
    vo.segment.push_back(static_cast<int>(vo.segments.size()) - 1);
  }
  return vo;
}

}  // namespace geoloc::sim
