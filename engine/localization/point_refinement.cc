// RefineOrthoPositions (engine/localization/point_refinement.h).
#include "engine/localization/point_refinement.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace geoloc {
namespace {

cv::Mat GradientMagnitude(const cv::Mat& gray) {
  cv::Mat f, gx, gy, mag;
  gray.convertTo(f, CV_32F);
  cv::GaussianBlur(f, f, cv::Size(0, 0), 0.8);
  cv::Sobel(f, gx, CV_32F, 1, 0, 3);
  cv::Sobel(f, gy, CV_32F, 0, 1, 3);
  cv::magnitude(gx, gy, mag);
  return mag;
}

// Sub-pixel peak of a correlation surface at integer maximum `at` (not on the border): the
// vertex of the quadratic through its 3x3 neighbourhood. False when the peak is not sharp in
// every direction (a ridge along an edge: the aperture problem leaves the position along it
// undetermined) or the vertex is more than 0.75 px away.
bool QuadraticPeak(const cv::Mat& score, const cv::Point& at, double min_curvature_ratio,
                   cv::Point2d* offset) {
  auto s = [&](int dx, int dy) { return static_cast<double>(score.at<float>(at.y + dy, at.x + dx)); };
  const double gx = 0.5 * (s(1, 0) - s(-1, 0)), gy = 0.5 * (s(0, 1) - s(0, -1));
  const double hxx = s(1, 0) - 2 * s(0, 0) + s(-1, 0), hyy = s(0, 1) - 2 * s(0, 0) + s(0, -1);
  const double hxy = 0.25 * (s(1, 1) - s(1, -1) - s(-1, 1) + s(-1, -1));
  // Eigenvalues of the (symmetric) Hessian; a maximum has both negative.
  const double mean = 0.5 * (hxx + hyy), diff = std::hypot(0.5 * (hxx - hyy), hxy);
  const double l_strong = mean - diff, l_weak = mean + diff;
  if (!(l_weak < 0) || l_weak / l_strong < min_curvature_ratio) return false;
  const double det = hxx * hyy - hxy * hxy;
  offset->x = -(hyy * gx - hxy * gy) / det;
  offset->y = -(hxx * gy - hxy * gx) / det;
  return std::hypot(offset->x, offset->y) <= 0.75;
}

}  // namespace

absl::Status PointRefinementOptions::Validate() const {
  if (patch_radius_px < 3 || patch_radius_px > 32)
    return absl::InvalidArgumentError("patch_radius_px must be in [3, 32]");
  if (search_px < 1 || search_px > 16) return absl::InvalidArgumentError("search_px must be in [1, 16]");
  if (!(min_zncc > 0 && min_zncc < 1)) return absl::InvalidArgumentError("min_zncc must be in (0, 1)");
  if (!(min_curvature_ratio > 0 && min_curvature_ratio <= 1))
    return absl::InvalidArgumentError("min_curvature_ratio must be in (0, 1]");
  if (max_crop_px < 64) return absl::InvalidArgumentError("max_crop_px must be >= 64");
  return absl::OkStatus();
}

RefinedPoints RefineOrthoPositions(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                                   const EnuBox& box, const KeyframeView& view,
                                   const cv::Matx33d& enu_from_view,
                                   const std::vector<cv::Point2f>& view_px,
                                   const std::vector<Eigen::Vector2d>& ortho_enu,
                                   const PointRefinementOptions& options) {
  RefinedPoints out;
  out.enu = ortho_enu;
  out.refined.assign(ortho_enu.size(), false);
  if (view_px.size() != ortho_enu.size() || view_px.empty() || view.gray.empty() ||
      view.gsd_m <= 0) {
    return out;
  }
  // Crop: the view's footprint under the model, clipped to the search box.
  double min_e = 1e300, min_n = 1e300, max_e = -1e300, max_n = -1e300;
  const double w = view.gray.cols, h = view.gray.rows;
  for (const cv::Vec3d& c : {cv::Vec3d(0, 0, 1), cv::Vec3d(w, 0, 1), cv::Vec3d(w, h, 1),
                             cv::Vec3d(0, h, 1)}) {
    const cv::Vec3d g = enu_from_view * c;
    if (g[2] <= 0) return out;
    min_e = std::min(min_e, g[0] / g[2]), max_e = std::max(max_e, g[0] / g[2]);
    min_n = std::min(min_n, g[1] / g[2]), max_n = std::max(max_n, g[1] / g[2]);
  }
  min_e = std::max(min_e, box.min_east_m), max_e = std::min(max_e, box.max_east_m);
  min_n = std::max(min_n, box.min_north_m), max_n = std::min(max_n, box.max_north_m);
  if (!(max_e > min_e && max_n > min_n)) return out;
  EnuGrid crop;
  crop.min_east_m = min_e;
  crop.max_north_m = max_n;
  crop.gsd_m = std::max(view.gsd_m, std::max(max_e - min_e, max_n - min_n) / options.max_crop_px);
  crop.width = std::max(1, static_cast<int>(std::ceil((max_e - min_e) / crop.gsd_m)));
  crop.height = std::max(1, static_cast<int>(std::ceil((max_n - min_n) / crop.gsd_m)));
  out.crop_gsd_m = crop.gsd_m;

  cv::Mat ortho, ortho_mask, warped, warped_mask;
  RenderOrtho(tiles, crop, &ortho, &ortho_mask);
  const cv::Matx33d crop_from_view = crop.PixelFromEnu() * enu_from_view;
  cv::warpPerspective(view.gray, warped, crop_from_view, ortho.size(), cv::INTER_LINEAR);
  const cv::Mat valid =
      view.valid.empty() ? cv::Mat(view.gray.size(), CV_8UC1, cv::Scalar(255)) : view.valid;
  cv::warpPerspective(valid, warped_mask, crop_from_view, ortho.size(), cv::INTER_NEAREST);
  const cv::Mat g_ortho = GradientMagnitude(ortho), g_view = GradientMagnitude(warped);

  const int r = options.patch_radius_px, s = options.search_px;
  const cv::Rect inside(0, 0, ortho.cols, ortho.rows);
  const cv::Matx33d enu_from_crop = crop.EnuFromPixel();
  std::vector<double> shifts;
  for (size_t i = 0; i < view_px.size(); ++i) {
    const cv::Vec3d q3 = crop_from_view * cv::Vec3d(view_px[i].x, view_px[i].y, 1);
    const cv::Point2d q(q3[0] / q3[2], q3[1] / q3[2]);
    const cv::Point c(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    const cv::Rect tmpl(c.x - r, c.y - r, 2 * r + 1, 2 * r + 1);
    const cv::Rect search(c.x - r - s, c.y - r - s, 2 * (r + s) + 1, 2 * (r + s) + 1);
    if ((search & inside) != search) continue;
    if (cv::countNonZero(warped_mask(tmpl)) < tmpl.area() ||
        cv::countNonZero(ortho_mask(search)) < search.area()) {
      continue;
    }
    cv::Scalar mean, dev;
    cv::meanStdDev(g_view(tmpl), mean, dev);
    if (dev[0] < 1.0) continue;  // flat patch: nothing to align
    cv::Mat score;
    cv::matchTemplate(g_ortho(search), g_view(tmpl), score, cv::TM_CCOEFF_NORMED);
    double best = 0;
    cv::Point at;
    cv::minMaxLoc(score, nullptr, &best, nullptr, &at);
    if (best < options.min_zncc || at.x == 0 || at.y == 0 || at.x == score.cols - 1 ||
        at.y == score.rows - 1) {
      continue;  // weak, or the peak is on the search border (may lie beyond it)
    }
    cv::Point2d sub;
    if (!QuadraticPeak(score, at, options.min_curvature_ratio, &sub)) continue;
    // The view content at crop pixel c + x is the ortho's at c + delta + x.
    const cv::Point2d delta(at.x - s + sub.x, at.y - s + sub.y);
    const cv::Vec3d e = enu_from_crop * cv::Vec3d(q.x + delta.x, q.y + delta.y, 1);
    const Eigen::Vector2d refined(e[0], e[1]);
    shifts.push_back((refined - ortho_enu[i]).norm());
    out.enu[i] = refined;
    out.refined[i] = true;
    ++out.refined_count;
  }
  if (!shifts.empty()) {
    std::nth_element(shifts.begin(), shifts.begin() + shifts.size() / 2, shifts.end());
    out.median_shift_m = shifts[shifts.size() / 2];
  }
  return out;
}

}  // namespace geoloc
