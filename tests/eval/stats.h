// Summary statistics of error samples (RMSE, median, p95, ...) and small angle helpers.
// Percentiles interpolate linearly between order statistics (numpy's default), standard
// deviations are population (divide by n), so hand-computed test values are unambiguous.
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "tests/eval/json_io.h"

namespace geoloc::eval {

struct ErrorStats {
  size_t count = 0;
  double mean = 0;  // of the samples as given (signed if signed)
  double std = 0;   // population standard deviation
  double rmse = 0;  // sqrt(mean(x^2))
  double median = 0;
  double p95 = 0;
  double max = 0;  // largest sample
  double min = 0;
};

// Statistics of `samples`; count == 0 (all other fields 0) for an empty input.
ErrorStats ComputeStats(std::vector<double> samples);

// Linear-interpolation percentile, q in [0, 100], of sorted samples (must be non-empty).
double PercentileOfSorted(const std::vector<double>& sorted, double q);

// JSON object with every field; `unit` is stored as "unit". An empty stats object becomes
// {"count": 0, "note": reason} so a reader never mistakes "no data" for zero error.
Json StatsToJson(const ErrorStats& stats, const std::string& unit, const std::string& reason);

// Angle difference a - b wrapped to (-180, 180] degrees.
double WrapDegrees(double a_minus_b_deg);

// Compass heading (degrees clockwise from north, [0, 360)) of the camera's optical axis
// (OpenCV +z) projected on the ENU horizontal plane. When the axis is within
// `nadir_threshold_deg` of vertical, uses the image-up direction (-y) instead, which is the
// drone's forward direction for a nadir camera. Sets `used_image_up` accordingly.
double CameraHeadingDeg(const Eigen::Quaterniond& enu_from_cam, bool* used_image_up = nullptr,
                        double nadir_threshold_deg = 10.0);
// Same, but forcing the axis choice (so truth and estimate use the same one).
double CameraHeadingDegWithAxis(const Eigen::Quaterniond& enu_from_cam, bool use_image_up);

}  // namespace geoloc::eval
