// Synthetic marker images (see marker_scene_test_util.h).
#include "engine/localization/markers/marker_scene_test_util.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace geoloc::testing {
namespace {

Eigen::Vector3d ToCam(const Rigid3d& cam_from_marker, double x, double y) {
  return cam_from_marker * Eigen::Vector3d(x, y, 0);
}

cv::Point2d Pinhole(const CameraModel& camera, const Eigen::Vector3d& p) {
  return cv::Point2d(camera.K(0, 0) * p.x() / p.z() + camera.K(0, 2),
                     camera.K(1, 1) * p.y() / p.z() + camera.K(1, 2));
}

}  // namespace

cv::Mat MakeTexturedBackground(const cv::Size& size, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat coarse(size.height / 8 + 1, size.width / 8 + 1, CV_32F);
  rng.fill(coarse, cv::RNG::NORMAL, 0, 1);
  cv::Mat smooth;
  cv::resize(coarse, smooth, size, 0, 0, cv::INTER_CUBIC);
  cv::Mat fine(size, CV_32F);
  rng.fill(fine, cv::RNG::NORMAL, 0, 0.5);
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 1.2);
  cv::Mat out;
  cv::Mat sum = smooth * 30 + fine * 40 + 128;
  sum.convertTo(out, CV_8U);
  return out;
}

std::array<cv::Point2d, 4> ProjectMarkerCorners(const CameraModel& camera,
                                                const Rigid3d& cam_from_marker, double size_m) {
  const double h = size_m / 2;
  const double xs[4] = {-h, h, h, -h}, ys[4] = {h, h, -h, -h};
  std::array<cv::Point2d, 4> out;
  for (int i = 0; i < 4; ++i) out[i] = Pinhole(camera, ToCam(cam_from_marker, xs[i], ys[i]));
  return out;
}

cv::Mat RenderMarkers(const cv::Mat& background, const CameraModel& camera,
                      const Rigid3d& cam_from_world, const std::vector<SyntheticMarker>& markers,
                      const cv::Ptr<cv::aruco::Dictionary>& dictionary,
                      const MarkerRenderOptions& options, std::vector<int>* drawn_ids) {
  cv::Mat image;
  background.convertTo(image, CV_32F);
  if (drawn_ids) drawn_ids->clear();
  const int cells = dictionary->markerSize + 2;  // bits + black border
  const cv::Size size(camera.width, camera.height);
  for (const SyntheticMarker& marker : markers) {
    const Rigid3d cam_from_marker = cam_from_world * marker.world_from_marker;
    const double cell_m = marker.size_m / cells;
    const double q = marker.size_m / 2 + cell_m;  // quiet zone: one cell of white
    bool in_front = true;
    for (double x : {-q, q})
      for (double y : {-q, q}) in_front &= ToCam(cam_from_marker, x, y).z() > options.min_depth_m;
    if (!in_front) continue;
    // Seen from behind: nothing printed on that side.
    if ((cam_from_marker.rotation * Eigen::Vector3d::UnitZ()).dot(cam_from_marker.translation) > 0)
      continue;
    const auto corners = ProjectMarkerCorners(camera, cam_from_marker, marker.size_m);
    double side_px = 0;
    bool inside = true;
    for (int i = 0; i < 4; ++i) {
      side_px = std::max(side_px, cv::norm(corners[(i + 1) % 4] - corners[i]));
      inside &= corners[i].x >= 1 && corners[i].y >= 1 && corners[i].x <= size.width - 2 &&
                corners[i].y <= size.height - 2;
    }
    if (side_px > 4 * (size.width + size.height)) continue;  // absurdly close
    // Quiet-zone bounding box in the image: the marker is rendered there only, supersampled
    // (kSuper x kSuper samples per pixel, area-averaged) so edges land at sub-pixel accuracy.
    double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
    for (double x : {-q, q})
      for (double y : {-q, q}) {
        const cv::Point2d c = Pinhole(camera, ToCam(cam_from_marker, x, y));
        x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
      }
    const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(std::floor(x0)) - 2,
                                            static_cast<int>(std::floor(y0)) - 2),
                                  cv::Point(static_cast<int>(std::ceil(x1)) + 3,
                                            static_cast<int>(std::ceil(y1)) + 3)) &
                         cv::Rect(0, 0, size.width, size.height);
    if (roi.area() <= 0) continue;
    constexpr int kSuper = 4;
    const int k = std::clamp(static_cast<int>(std::ceil(2.0 * kSuper * side_px / cells)), 2, 64);
    cv::Mat bits;
    cv::aruco::drawMarker(dictionary, marker.id, k * cells, bits, 1);
    cv::Mat canvas(bits.rows + 2 * k, bits.cols + 2 * k, CV_8U, cv::Scalar(235));
    cv::Mat printed;
    bits.convertTo(printed, CV_8U, (235.0 - 25.0) / 255.0, 25.0);  // print contrast 25..235
    printed.copyTo(canvas(cv::Rect(k, k, bits.cols, bits.rows)));
    // canvas pixel (u, v) -> marker plane (x, y): pixel i spans [i - 0.5, i + 0.5].
    const double a = marker.size_m / (k * cells);
    const cv::Matx33d plane_from_canvas(a, 0, (0.5 - k) * a - marker.size_m / 2,
                                        0, -a, marker.size_m / 2 - (0.5 - k) * a,
                                        0, 0, 1);
    const Eigen::Matrix3d r = cam_from_marker.rotation.toRotationMatrix();
    const Eigen::Vector3d t = cam_from_marker.translation;
    const cv::Matx33d rt(r(0, 0), r(0, 1), t.x(), r(1, 0), r(1, 1), t.y(), r(2, 0), r(2, 1), t.z());
    // Supersampled ROI pixel X <-> image x: X = s (x - x0 + 0.5) - 0.5.
    const cv::Matx33d super_from_image(kSuper, 0, kSuper * (0.5 - roi.x) - 0.5,
                                       0, kSuper, kSuper * (0.5 - roi.y) - 0.5, 0, 0, 1);
    const cv::Matx33d super_from_canvas = super_from_image * camera.K * rt * plane_from_canvas;
    const cv::Size super_size(roi.width * kSuper, roi.height * kSuper);
    cv::Mat canvas_f, mask(canvas.size(), CV_32F, cv::Scalar(1)), warped, warped_mask;
    canvas.convertTo(canvas_f, CV_32F);
    cv::warpPerspective(canvas_f, warped, super_from_canvas, super_size, cv::INTER_LINEAR,
                        cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::warpPerspective(mask, warped_mask, super_from_canvas, super_size, cv::INTER_LINEAR,
                        cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::Mat small, small_mask;
    cv::resize(warped, small, roi.size(), 0, 0, cv::INTER_AREA);
    cv::resize(warped_mask, small_mask, roi.size(), 0, 0, cv::INTER_AREA);
    cv::Mat target = image(roi);
    cv::Mat keep = 1.0 - small_mask;
    cv::Mat composed = target.mul(keep) + small;  // warped is premultiplied by the mask
    composed.copyTo(target);
    if (drawn_ids && inside) drawn_ids->push_back(marker.id);
  }
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px);
  }
  if (options.noise_sigma > 0) {
    cv::RNG rng(options.seed);
    cv::Mat noise(image.size(), CV_32F);
    rng.fill(noise, cv::RNG::NORMAL, 0, options.noise_sigma);
    image += noise;
  }
  cv::Mat out;
  image.convertTo(out, CV_8U);
  return out;
}

CameraModel SyntheticCamera640(double focal_px) {
  CameraModel camera;
  camera.K = cv::Matx33d(focal_px, 0, 319.5, 0, focal_px, 239.5, 0, 0, 1);
  camera.width = 640;
  camera.height = 480;
  return camera;
}

}  // namespace geoloc::testing
