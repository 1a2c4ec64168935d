// RunFlight / ComputeErrors for the fusion tests, evaluation and benchmark.
#include "tests/testing/fusion_evaluation.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "absl/strings/str_format.h"

namespace geoloc::fusion_testing {
namespace {

double Ms(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

}  // namespace

RunResult RunFlight(const SyntheticFlight& flight, const FusionOptions& options,
                    const RunOptions& run) {
  RunResult result;
  SessionFusion fusion(options);
  std::atomic<bool> done{false};
  std::thread background;
  if (run.background_optimize) {
    background = std::thread([&] {
      while (!done.load()) {
        if (fusion.NeedsOptimize()) {
          fusion.Optimize();
        } else {
          std::this_thread::sleep_for(std::chrono::microseconds(200));
        }
      }
    });
  }
  size_t next_fix = 0;
  const int n = static_cast<int>(flight.keyframes.size());
  for (int k = 0; k < n; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<FusedPose> pose = fusion.AddKeyframe(flight.keyframes[k]);
    result.add_keyframe_ms.push_back(Ms(t0, std::chrono::steady_clock::now()));
    result.streaming.push_back(pose.ok() ? *pose : FusedPose());
    if (!run.shuffle_fixes) {
      while (next_fix < flight.fixes.size() && flight.fixes[next_fix].deliver_after <= k) {
        (void)fusion.AddFix(flight.fixes[next_fix++].fix);
      }
    }
    absl::StatusOr<FusedPose> live = fusion.RefreshPose(flight.keyframes[k].seq);
    result.live.push_back(live.ok() ? *live : FusedPose());
    if (!run.background_optimize && run.optimize_every > 0 && (k + 1) % run.optimize_every == 0 &&
        fusion.NeedsOptimize()) {
      const auto t1 = std::chrono::steady_clock::now();
      fusion.Optimize();
      result.optimize_ms.push_back(Ms(t1, std::chrono::steady_clock::now()));
    }
  }
  if (background.joinable()) {
    done = true;
    background.join();
  }
  if (run.shuffle_fixes) {
    std::vector<Fix> fixes;
    for (const TimedFix& f : flight.fixes) fixes.push_back(f.fix);
    std::mt19937_64 rng(42);
    std::shuffle(fixes.begin(), fixes.end(), rng);
    for (const Fix& f : fixes) (void)fusion.AddFix(f);
  }
  const auto t1 = std::chrono::steady_clock::now();
  fusion.Optimize();
  result.optimize_ms.push_back(Ms(t1, std::chrono::steady_clock::now()));
  result.final = fusion.AllPoses();
  result.stats = fusion.stats();
  return result;
}

ConsistencyStats ComputeConsistency(const SyntheticFlight& flight,
                                    const std::vector<FusedPose>& poses, int first, int last) {
  ConsistencyStats s;
  if (last < 0 || last > static_cast<int>(poses.size())) last = static_cast<int>(poses.size());
  double nees_sum = 0;
  int inside = 0, inside_2d = 0;
  for (int k = first; k < last; ++k) {
    const FusedPose& p = poses[k];
    if (p.state == PoseState::kNotInitialized || !(p.position_covariance.determinant() > 0)) {
      continue;
    }
    const Eigen::Vector3d e = p.enu_from_cam.translation - flight.enu_from_cam[k].translation;
    const double nees = e.dot(p.position_covariance.ldlt().solve(e));
    const Eigen::Vector2d e2 = e.head<2>();
    const Eigen::Matrix2d p2 = p.position_covariance.topLeftCorner<2, 2>();
    const double nees_2d = e2.dot(p2.ldlt().solve(e2));
    ++s.count;
    nees_sum += nees;
    inside += nees <= 7.815;
    inside_2d += nees_2d <= 5.991;
  }
  if (s.count > 0) {
    s.nees_mean = nees_sum / s.count;
    s.coverage_95 = static_cast<double>(inside) / s.count;
    s.coverage_95_2d = static_cast<double>(inside_2d) / s.count;
  }
  return s;
}

double PositionError(const SyntheticFlight& flight, const FusedPose& pose, int k) {
  return (pose.enu_from_cam.translation - flight.enu_from_cam[k].translation).norm();
}

double HeadingErrorDeg(const SyntheticFlight& flight, const FusedPose& pose, int k) {
  const Eigen::Quaterniond err =
      pose.enu_from_cam.rotation * flight.enu_from_cam[k].rotation.inverse();
  const Eigen::AngleAxisd aa(err);
  return std::abs((aa.angle() * aa.axis()).z()) * 180.0 / M_PI;
}

double Percentile(std::vector<double> values, double pct) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const double pos = pct / 100.0 * (values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(values.size() - 1, lo + 1);
  return values[lo] + (pos - lo) * (values[hi] - values[lo]);
}

ErrorStats ComputeErrors(const SyntheticFlight& flight, const std::vector<FusedPose>& poses,
                         int first, int last) {
  ErrorStats s;
  if (last < 0 || last > static_cast<int>(poses.size())) last = static_cast<int>(poses.size());
  double sum2 = 0, head2 = 0, up2 = 0;
  std::vector<double> scale_err;
  for (int k = first; k < last; ++k) {
    const FusedPose& p = poses[k];
    if (p.state == PoseState::kNotInitialized) {
      ++s.not_initialized;
      continue;
    }
    ++s.count;
    s.localized += p.state == PoseState::kLocalized;
    const double e = PositionError(flight, p, k);
    sum2 += e * e;
    const double up = p.enu_from_cam.translation.z() - flight.enu_from_cam[k].translation.z();
    up2 += up * up;
    s.max_m = std::max(s.max_m, e);
    const double h = HeadingErrorDeg(flight, p, k);
    head2 += h * h;
    if (p.metric_scale > 0 && flight.true_metric_scale[k] > 0) {
      scale_err.push_back(100 * std::abs(p.metric_scale / flight.true_metric_scale[k] - 1));
    }
  }
  if (s.count > 0) {
    s.rmse_m = std::sqrt(sum2 / s.count);
    s.vertical_rmse_m = std::sqrt(up2 / s.count);
    s.heading_rmse_deg = std::sqrt(head2 / s.count);
  }
  s.scale_error_median_pct = Percentile(scale_err, 50);
  s.scale_error_p90_pct = Percentile(scale_err, 90);
  return s;
}

std::string FormatRow(const std::string& name, const ErrorStats& s) {
  return absl::StrFormat("%-34s %6.2f %7.2f %8.2f %7.2f %7.2f %5d/%-5d %5d", name, s.rmse_m,
                         s.max_m, s.heading_rmse_deg, s.scale_error_median_pct,
                         s.scale_error_p90_pct, s.count, s.count + s.not_initialized, s.localized);
}

}  // namespace geoloc::fusion_testing
