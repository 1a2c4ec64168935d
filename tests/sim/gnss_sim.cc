// SimulateGnss: first-order Gauss-Markov bias, white noise, faults, gaps.
#include "tests/sim/gnss_sim.h"

#include <cmath>

namespace geoloc::sim {

absl::Status GnssOptions::Validate() const {
  if (mode != "nominal" && mode != "faulty" && mode != "off")
    return absl::InvalidArgumentError("gnss mode must be nominal, faulty or off");
  if (horizontal_noise_m < 0 || vertical_noise_m < 0 || horizontal_bias_m < 0 || vertical_bias_m < 0 ||
      fault_max_m < 0 || bias_time_s <= 0)
    return absl::InvalidArgumentError("GNSS sigmas must be >= 0, bias time > 0");
  if (dropout_probability < 0 || dropout_probability > 1)
    return absl::InvalidArgumentError("dropout probability must be in [0, 1]");
  return absl::OkStatus();
}

double GnssOptions::ReportedHorizontalSigma() const { return std::hypot(horizontal_noise_m, horizontal_bias_m); }
double GnssOptions::ReportedVerticalSigma() const { return std::hypot(vertical_noise_m, vertical_bias_m); }

std::vector<GnssFix> SimulateGnss(const std::vector<double>& t, const GnssOptions& o, Rng& rng) {
  std::vector<GnssFix> fixes;
  if (o.mode == "off") return fixes;
  const Eigen::Vector3d bias_sigma(o.horizontal_bias_m, o.horizontal_bias_m, o.vertical_bias_m);
  Eigen::Vector3d bias(rng.Normal(0, bias_sigma.x()), rng.Normal(0, bias_sigma.y()), rng.Normal(0, bias_sigma.z()));
  for (size_t i = 0; i < t.size(); ++i) {
    if (i > 0) {
      const double a = std::exp(-(t[i] - t[i - 1]) / o.bias_time_s);
      const double b = std::sqrt(1 - a * a);
      for (int k = 0; k < 3; ++k) bias[k] = a * bias[k] + b * rng.Normal(0, bias_sigma[k]);
    }
    GnssFix f;
    f.frame = static_cast<int>(i);
    f.error_enu = bias + Eigen::Vector3d(rng.Normal(0, o.horizontal_noise_m),
                                         rng.Normal(0, o.horizontal_noise_m),
                                         rng.Normal(0, o.vertical_noise_m));
    if (o.mode == "faulty") {
      f.faulty = true;
      f.error_enu.x() += rng.Uniform(-o.fault_max_m, o.fault_max_m);
      f.error_enu.y() += rng.Uniform(-o.fault_max_m, o.fault_max_m);
    }
    const bool dropped = rng.Bernoulli(o.dropout_probability);
    bool denied = false;
    for (const auto& [a, b] : o.denied) denied |= static_cast<int>(i) >= a && static_cast<int>(i) <= b;
    if (!dropped && !denied) fixes.push_back(f);
  }
  return fixes;
}

}  // namespace geoloc::sim
