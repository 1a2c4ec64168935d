// CheckGroundModel and EdgeCorrelation (engine/localization/registration_checks.h).
#include "engine/localization/registration_checks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"

namespace geoloc {
namespace {

cv::Mat AutoCanny(const cv::Mat& gray) {
  cv::Mat smooth;
  cv::GaussianBlur(gray, smooth, cv::Size(3, 3), 0);
  std::vector<uchar> values(smooth.begin<uchar>(), smooth.end<uchar>());
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  const double median = values[values.size() / 2];
  const double low = std::max(10.0, 0.67 * median), high = std::max(30.0, 1.33 * median);
  cv::Mat edges;
  cv::Canny(smooth, edges, low, high);
  return edges;
}

}  // namespace

GroundModelCheck CheckGroundModel(const cv::Matx33d& ground_from_image, const cv::Size& size,
                                  std::optional<double> expected_gsd_m, double max_anisotropy,
                                  double max_scale_error) {
  GroundModelCheck check;
  const cv::Matx33d& h = ground_from_image;
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(h.val[i])) {
      check.reason = "model is not finite";
      return check;
    }
  }
  const double w = size.width, hgt = size.height;
  const cv::Vec3d corners[4] = {{0, 0, 1}, {w, 0, 1}, {w, hgt, 1}, {0, hgt, 1}};
  cv::Point2d ground[4];
  double sign = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Vec3d g = h * corners[i];
    if (i == 0) sign = g[2] > 0 ? 1 : -1;
    if (!(g[2] * sign > 1e-12)) {
      check.reason = "the horizon crosses the image (a corner maps to infinity)";
      return check;
    }
    ground[i] = cv::Point2d(g[0] / g[2], g[1] / g[2]);
  }
  // In pixels (y down) the corner sequence has positive edge cross products; a camera looking
  // down maps it onto the ground (north up) with the turn reversed: every cross must be < 0.
  double area = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = ground[i], b = ground[(i + 1) % 4], c = ground[(i + 2) % 4];
    const double cross = (b - a).cross(c - b);
    if (!(cross < 0)) {
      check.reason = "footprint is not a convex, unmirrored quadrilateral";
      return check;
    }
    area += a.cross(b);
  }
  area = std::abs(area) / 2;
  check.gsd_m = std::sqrt(area / (w * hgt));
  // Jacobian of the mapping at the image centre.
  const cv::Vec3d c = h * cv::Vec3d(w / 2, hgt / 2, 1);
  cv::Matx22d jacobian;
  for (int r = 0; r < 2; ++r) {
    for (int k = 0; k < 2; ++k) {
      jacobian(r, k) = (h(r, k) * c[2] - c[r] * h(2, k)) / (c[2] * c[2]);
    }
  }
  cv::Mat singular;
  cv::SVD::compute(cv::Mat(jacobian), singular, cv::SVD::NO_UV);
  const double s0 = singular.at<double>(0), s1 = singular.at<double>(1);
  check.anisotropy = s1 > 0 ? s0 / s1 : 1e9;
  if (check.anisotropy > max_anisotropy) {
    check.reason =
        absl::StrFormat("anisotropy %.1f exceeds %.1f", check.anisotropy, max_anisotropy);
    return check;
  }
  if (expected_gsd_m) {
    const double ratio = check.gsd_m / *expected_gsd_m;
    if (!(ratio <= max_scale_error && ratio >= 1.0 / max_scale_error)) {
      check.reason = absl::StrFormat("footprint scale %.3f m/px vs expected %.3f m/px", check.gsd_m,
                                     *expected_gsd_m);
      return check;
    }
  }
  check.ok = true;
  return check;
}

double EdgeCorrelation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, double blur_px) {
  if (a.empty() || a.size() != b.size() || a.type() != CV_8UC1 || b.type() != CV_8UC1 ||
      mask.size() != a.size()) {
    return 0;
  }
  if (cv::countNonZero(mask) < 64) return 0;
  cv::Mat ea, eb;
  AutoCanny(a).convertTo(ea, CV_32F, 1.0 / 255);
  AutoCanny(b).convertTo(eb, CV_32F, 1.0 / 255);
  if (blur_px > 0) {
    cv::GaussianBlur(ea, ea, cv::Size(0, 0), blur_px);
    cv::GaussianBlur(eb, eb, cv::Size(0, 0), blur_px);
  }
  const cv::Scalar mean_a = cv::mean(ea, mask), mean_b = cv::mean(eb, mask);
  cv::Mat da = ea - mean_a[0], db = eb - mean_b[0];
  cv::Mat m;
  mask.convertTo(m, CV_32F, 1.0 / 255);
  cv::threshold(m, m, 0, 1, cv::THRESH_BINARY);
  da = da.mul(m);
  db = db.mul(m);
  const double sab = da.dot(db), saa = da.dot(da), sbb = db.dot(db);
  if (saa <= 1e-12 || sbb <= 1e-12) return 0;
  return sab / std::sqrt(saa * sbb);
}

double LogNfa(int matches, int inliers, int sample_size, double radius_px, double area_px) {
  const int n = matches, k = inliers, s = sample_size;
  if (k <= s || n < k || !(radius_px > 0) || !(area_px > 0)) {
    return std::numeric_limits<double>::infinity();
  }
  auto log_choose = [](int a, int b) {
    return std::lgamma(a + 1.0) - std::lgamma(b + 1.0) - std::lgamma(a - b + 1.0);
  };
  const double alpha = std::min(1.0, M_PI * radius_px * radius_px / area_px);
  const double ln_nfa = std::log(static_cast<double>(std::max(1, n - s))) + log_choose(n, k) +
                        log_choose(k, s) + (k - s) * std::log(alpha);
  return ln_nfa / std::log(10.0);
}

}  // namespace geoloc
