// Synthetic street flights, drifting monocular VO, fixes and the KITTI loader (test support).
#include "tests/testing/synthetic_flight.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace geoloc::fusion_testing {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

Eigen::Quaterniond ExpMap(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
}

Eigen::Vector3d Gaussian3(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

Eigen::Quaterniond NadirCamera(double heading_rad) {
  const Eigen::Vector3d h(std::cos(heading_rad), std::sin(heading_rad), 0);
  const Eigen::Vector3d z(0, 0, -1), y = -h, x = y.cross(z);
  Eigen::Matrix3d r;
  r << x, y, z;
  return Eigen::Quaterniond(r).normalized();
}

}  // namespace

std::vector<Rigid3d> MakeStreetPath(const StreetFlightOptions& o, std::vector<double>* times) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> block(o.block_min_m, o.block_max_m);
  std::bernoulli_distribution left(0.5);
  const double ds = 0.05;
  const double step_m = o.speed_mps * o.keyframe_interval_s;
  double x = 0, y = 0, heading = 0, s = 0, next_sample = 0;
  double straight_left = block(rng), turn_left = 0, turn_dir = 1;
  if (o.first_straight_m > 0) straight_left = o.first_straight_m;
  std::vector<Rigid3d> path;
  times->clear();
  while (s <= o.length_m + 1e-9) {
    if (s >= next_sample - 1e-9) {
      const double h = o.altitude_m + 3 * std::sin(2 * M_PI * s / 400);
      const Eigen::Vector3d along(std::cos(heading), std::sin(heading), 0);
      const Eigen::Vector3d lateral(-along.y(), along.x(), 0);
      const Eigen::Quaterniond wobble =
          ExpMap(along * o.wobble_deg * kDegToRad * std::sin(s / 37.0) +
                 lateral * o.wobble_deg * kDegToRad * std::sin(s / 53.0 + 1));
      path.emplace_back((wobble * NadirCamera(heading)).normalized(), Eigen::Vector3d(x, y, h));
      times->push_back(path.size() == 1 ? 0 : times->back() + o.keyframe_interval_s);
      next_sample += step_m;
    }
    if (straight_left > 0) {
      straight_left -= ds;
      if (straight_left <= 0) {
        turn_left = M_PI / 2;
        turn_dir = left(rng) ? 1 : -1;
      }
    } else {
      const double dpsi = std::min(turn_left, ds / o.turn_radius_m);
      heading += turn_dir * dpsi;
      turn_left -= dpsi;
      if (turn_left <= 1e-12) straight_left = block(rng);
    }
    x += ds * std::cos(heading);
    y += ds * std::sin(heading);
    s += ds;
  }
  return path;
}

void SimulateVo(const std::vector<Rigid3d>& truth, const std::vector<double>& times,
                const VoDriftOptions& o, uint64_t seed, SyntheticFlight* flight) {
  std::mt19937_64 rng(seed * 7919 + 13);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> log_scale(std::log(0.2), std::log(5.0));
  const int n = static_cast<int>(truth.size());
  flight->enu_from_cam = truth;
  flight->keyframes.assign(n, KeyframeInput());
  flight->true_metric_scale.assign(n, 0);
  flight->distance_m.assign(n, 0);
  uint32_t segment = 0;
  double lambda = 1, drift_sign = 1;  // VO units per metre
  Rigid3d vo_prev;
  for (int k = 0; k < n; ++k) {
    const bool reset = k == 0 || std::find(o.reset_keyframes.begin(), o.reset_keyframes.end(), k) !=
                                     o.reset_keyframes.end();
    if (k > 0) {
      flight->distance_m[k] =
          flight->distance_m[k - 1] + (truth[k].translation - truth[k - 1].translation).norm();
    }
    Rigid3d vo;
    if (reset) {
      if (k > 0) ++segment;
      lambda = std::exp(log_scale(rng));
      drift_sign = unit(rng) > 0 ? 1 : -1;
      Eigen::Quaterniond r(unit(rng), unit(rng), unit(rng), unit(rng));
      r.normalize();
      const Sim3d vo_from_enu(lambda, r, Gaussian3(rng, 10));
      vo = Rigid3d((r * truth[k].rotation).normalized(), vo_from_enu * truth[k].translation);
    } else {
      const Rigid3d rel = truth[k - 1].Inverse() * truth[k];
      const double step = rel.translation.norm();
      const double walk = std::sqrt(step / 100.0);
      lambda *= std::exp(drift_sign * o.scale_drift_pct_per_100m / 100 * step / 100 +
                         o.scale_walk_pct_per_sqrt100m / 100 * walk * unit(rng));
      const Eigen::Quaterniond noise =
          ExpMap(Gaussian3(rng, o.rotation_walk_deg_per_sqrt100m * kDegToRad * walk));
      const Eigen::Vector3d t =
          lambda * (rel.translation + Gaussian3(rng, o.translation_noise * step));
      vo = vo_prev * Rigid3d((rel.rotation * noise).normalized(), t);
    }
    vo_prev = vo;
    KeyframeInput& kf = flight->keyframes[k];
    kf.seq = 1000 + k;
    kf.timestamp_s = times[k];
    kf.vo_from_cam = vo;
    kf.vo_segment = segment;
    flight->true_metric_scale[k] = 1.0 / lambda;
  }
}

void SimulateFixes(const FixOptions& o, uint64_t seed, SyntheticFlight* flight) {
  std::mt19937_64 rng(seed * 104729 + 7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> unit(0.0, 1.0);
  const int n = static_cast<int>(flight->keyframes.size());
  flight->fixes.clear();
  for (int k = 0; k < n; ++k) {
    const Rigid3d& truth = flight->enu_from_cam[k];
    KeyframeInput& kf = flight->keyframes[k];
    if (o.tilt_sigma_deg > 0) {
      // Tilt noise about the horizontal axes; yaw deliberately wrong (unobserved, sigma 0).
      const double s = o.tilt_sigma_deg * kDegToRad;
      const Eigen::Quaterniond tilt = ExpMap(Eigen::Vector3d(s * unit(rng), s * unit(rng), 0));
      const Eigen::Quaterniond yaw = ExpMap(Eigen::Vector3d(0, 0, 0.5 * unit(rng)));
      AttitudeObservation att;
      att.enu_from_cam = (tilt * yaw * truth.rotation).normalized();
      att.tilt_sigma_rad = s;
      att.yaw_sigma_rad = 0;
      kf.attitude = att;
    }
    const double t = kf.timestamp_s;
    if (t >= o.gap_start_s && t < o.gap_end_s) continue;
    if (u01(rng) >= o.fraction) continue;
    TimedFix tf;
    const double sigma = o.sigma_min_m + (o.sigma_max_m - o.sigma_min_m) * u01(rng);
    tf.fix.seq = kf.seq;
    tf.fix.source = FixSource::kOrtho;
    tf.fix.covariance =
        Eigen::Vector3d(sigma * sigma, sigma * sigma, 2.25 * sigma * sigma).asDiagonal();
    tf.fix.position_in_enu =
        truth.translation +
        Eigen::Vector3d(sigma * unit(rng), sigma * unit(rng), 1.5 * sigma * unit(rng));
    if (o.rotation_sigma_deg > 0) {
      const double rs = o.rotation_sigma_deg * kDegToRad;
      tf.fix.enu_from_cam = (ExpMap(Gaussian3(rng, rs)) * truth.rotation).normalized();
      tf.fix.rotation_sigma_rad = rs;
    }
    // Always drawn, so flights that differ only in outlier_fraction share every other value.
    const bool outlier = u01(rng) < o.outlier_fraction;
    const double angle = 2 * M_PI * u01(rng);
    const double dist = o.outlier_min_m + (o.outlier_max_m - o.outlier_min_m) * u01(rng);
    const double up = 5 * unit(rng);
    if (outlier) {
      tf.fix.position_in_enu += Eigen::Vector3d(dist * std::cos(angle), dist * std::sin(angle), up);
      tf.outlier = true;
    }
    tf.deliver_after = std::min(n - 1, k + o.latency_keyframes);
    flight->fixes.push_back(tf);
  }
  std::stable_sort(
      flight->fixes.begin(), flight->fixes.end(),
      [](const TimedFix& a, const TimedFix& b) { return a.deliver_after < b.deliver_after; });
}

void SimulateGnss(const GnssOptions& o, uint64_t seed, SyntheticFlight* flight) {
  std::mt19937_64 rng(seed * 15485863 + 3);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (size_t k = 0; k < flight->keyframes.size(); ++k) {
    KeyframeInput& kf = flight->keyframes[k];
    kf.gnss.reset();
    const int i = static_cast<int>(k);
    if (o.every_n <= 0 || i % o.every_n != 0) continue;
    // Drawn before the denial test, so flights that differ only in denial share the noise.
    const Eigen::Vector3d noise(o.horizontal_sigma_m * unit(rng), o.horizontal_sigma_m * unit(rng),
                                o.vertical_sigma_m * unit(rng));
    if (i >= o.denial_first && i < o.denial_last) continue;
    GnssObservation g;
    g.position_in_enu = flight->enu_from_cam[k].translation + noise;
    g.horizontal_sigma_m = o.horizontal_sigma_m;
    g.vertical_sigma_m = o.vertical_sigma_m;
    kf.gnss = g;
  }
}

SyntheticFlight MakeStreetFlight(const StreetFlightOptions& options) {
  SyntheticFlight flight;
  std::vector<double> times;
  const std::vector<Rigid3d> path = MakeStreetPath(options, &times);
  SimulateVo(path, times, options.vo, options.seed, &flight);
  SimulateFixes(options.fixes, options.seed, &flight);
  if (options.gnss.every_n > 0) SimulateGnss(options.gnss, options.seed, &flight);
  return flight;
}

namespace {

absl::StatusOr<std::vector<std::pair<int, Rigid3d>>> ReadKitti(const std::string& path,
                                                               bool with_index) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  std::vector<std::pair<int, Rigid3d>> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    double idx = line_no++;
    if (with_index && !(ss >> idx)) continue;
    double v[12];
    bool ok = true;
    for (double& x : v) ok = ok && static_cast<bool>(ss >> x);
    if (!ok) continue;
    Eigen::Matrix3d r;
    r << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
    r = svd.matrixU() * svd.matrixV().transpose();  // re-orthonormalise
    out.emplace_back(static_cast<int>(idx), Rigid3d(Eigen::Quaterniond(r).normalized(),
                                                    Eigen::Vector3d(v[3], v[7], v[11])));
  }
  return out;
}

}  // namespace

absl::StatusOr<SyntheticFlight> LoadKittiFlight(const std::string& gt_path,
                                                const std::string& vo_path, int keyframe_step,
                                                const FixOptions& fixes, uint64_t seed) {
  absl::StatusOr<std::vector<std::pair<int, Rigid3d>>> gt = ReadKitti(gt_path, false);
  if (!gt.ok()) return gt.status();
  absl::StatusOr<std::vector<std::pair<int, Rigid3d>>> vo = ReadKitti(vo_path, true);
  if (!vo.ok()) return vo.status();
  Eigen::Matrix3d m;
  m << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // KITTI (x right, y down, z forward) -> ENU
  const Eigen::Quaterniond enu_from_kitti(m);
  SyntheticFlight flight;
  for (size_t i = 0; i < vo->size(); i += keyframe_step) {
    const auto& [frame, vo_pose] = (*vo)[i];
    if (frame < 0 || frame >= static_cast<int>(gt->size())) continue;
    const Rigid3d& g = (*gt)[frame].second;
    flight.enu_from_cam.emplace_back((enu_from_kitti * g.rotation).normalized(),
                                     enu_from_kitti * g.translation);
    KeyframeInput kf;
    kf.seq = frame + 1;
    kf.timestamp_s = 0.1 * frame;
    kf.vo_from_cam = vo_pose;
    flight.keyframes.push_back(kf);
  }
  const int n = static_cast<int>(flight.keyframes.size());
  if (n < 10) return absl::InvalidArgumentError("KITTI: too few matched frames");
  flight.distance_m.assign(n, 0);
  for (int k = 1; k < n; ++k) {
    flight.distance_m[k] =
        flight.distance_m[k - 1] +
        (flight.enu_from_cam[k].translation - flight.enu_from_cam[k - 1].translation).norm();
  }
  // Local true scale: ground-truth over VO path length within +-25 keyframes.
  flight.true_metric_scale.assign(n, 0);
  for (int k = 0; k < n; ++k) {
    const int a = std::max(0, k - 25), b = std::min(n - 1, k + 25);
    double g = 0, v = 0;
    for (int j = a; j < b; ++j) {
      g += (flight.enu_from_cam[j + 1].translation - flight.enu_from_cam[j].translation).norm();
      v += (flight.keyframes[j + 1].vo_from_cam.translation -
            flight.keyframes[j].vo_from_cam.translation)
               .norm();
    }
    flight.true_metric_scale[k] = v > 0 ? g / v : 0;
  }
  SimulateFixes(fixes, seed, &flight);
  return flight;
}

}  // namespace geoloc::fusion_testing
