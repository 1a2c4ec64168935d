// ErrorStats and heading helpers.
#include "tests/eval/stats.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace geoloc::eval {

double PercentileOfSorted(const std::vector<double>& sorted, double q) {
  if (sorted.size() == 1) return sorted[0];
  const double pos = std::clamp(q, 0.0, 100.0) / 100.0 * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return sorted[lo] + frac * (sorted[hi] - sorted[lo]);
}

ErrorStats ComputeStats(std::vector<double> samples) {
  ErrorStats s;
  if (samples.empty()) return s;
  std::sort(samples.begin(), samples.end());
  const double n = static_cast<double>(samples.size());
  s.count = samples.size();
  s.mean = std::accumulate(samples.begin(), samples.end(), 0.0) / n;
  double sq = 0, var = 0;
  for (double x : samples) {
    sq += x * x;
    var += (x - s.mean) * (x - s.mean);
  }
  s.rmse = std::sqrt(sq / n);
  s.std = std::sqrt(var / n);
  s.median = PercentileOfSorted(samples, 50);
  s.p95 = PercentileOfSorted(samples, 95);
  s.max = samples.back();
  s.min = samples.front();
  return s;
}

Json StatsToJson(const ErrorStats& stats, const std::string& unit, const std::string& reason) {
  Json j = Json::object();
  j["count"] = stats.count;
  if (stats.count == 0) {
    j["note"] = "n/a (" + reason + ")";
    return j;
  }
  j["unit"] = unit;
  j["mean"] = stats.mean;
  j["std"] = stats.std;
  j["rmse"] = stats.rmse;
  j["median"] = stats.median;
  j["p95"] = stats.p95;
  j["max"] = stats.max;
  j["min"] = stats.min;
  return j;
}

double WrapDegrees(double d) {
  d = std::fmod(d, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

double CameraHeadingDegWithAxis(const Eigen::Quaterniond& enu_from_cam, bool use_image_up) {
  const Eigen::Vector3d axis = use_image_up ? Eigen::Vector3d(0, -1, 0) : Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d d = enu_from_cam * axis;
  double heading = std::atan2(d.x(), d.y()) * 180.0 / M_PI;  // east over north: clockwise
  if (heading < 0) heading += 360.0;
  return heading;
}

double CameraHeadingDeg(const Eigen::Quaterniond& enu_from_cam, bool* used_image_up,
                        double nadir_threshold_deg) {
  const Eigen::Vector3d z = enu_from_cam * Eigen::Vector3d(0, 0, 1);
  const bool near_vertical =
      std::hypot(z.x(), z.y()) < std::sin(nadir_threshold_deg * M_PI / 180.0);
  if (used_image_up) *used_image_up = near_vertical;
  return CameraHeadingDegWithAxis(enu_from_cam, near_vertical);
}

}  // namespace geoloc::eval
