// GNSS receiver model: a Gauss-Markov bias (60 s correlation) plus white noise per axis in
// ENU, an optional faulty mode that adds a per-fix uniform offset in [-fault_max_m, fault_max_m]
// per horizontal axis while reporting nominal sigmas (seed 001), random dropouts and denied
// frame ranges with no fix at all.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "tests/sim/random.h"

namespace geoloc::sim {

struct GnssOptions {
  std::string mode = "nominal";        // nominal | faulty | off
  double horizontal_noise_m = 1.0;     // white noise sigma per horizontal axis
  double vertical_noise_m = 2.0;
  double horizontal_bias_m = 1.0;      // Gauss-Markov bias sigma per horizontal axis
  double vertical_bias_m = 2.0;
  double bias_time_s = 60.0;
  double fault_max_m = 60.0;           // faulty mode: offset bound per horizontal axis
  double dropout_probability = 0.02;
  std::vector<std::pair<int, int>> denied;  // frame ranges [first, last] with no fix
  absl::Status Validate() const;
  double ReportedHorizontalSigma() const;
  double ReportedVerticalSigma() const;
};

struct GnssFix {
  int frame = 0;
  Eigen::Vector3d error_enu = Eigen::Vector3d::Zero();  // reported minus true position
  bool faulty = false;
};

// Fixes for frames at times `t_s` (frames without a fix are omitted).
std::vector<GnssFix> SimulateGnss(const std::vector<double>& t_s, const GnssOptions& options, Rng& rng);

}  // namespace geoloc::sim
