// Scaled and rectified keyframe views (engine/localization/keyframe_view.h).
#include "engine/localization/keyframe_view.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace geoloc {
namespace {

cv::Matx33d CamFromEnuRotation(const Rigid3d& enu_from_cam) {
  const Eigen::Matrix3d r = enu_from_cam.rotation.toRotationMatrix().transpose();
  cv::Matx33d out;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out(i, j) = r(i, j);
  }
  return out;
}

cv::Mat BoxMask(const cv::Size& size, const std::vector<DetectionBox>& detections,
                double margin_px) {
  cv::Mat mask(size, CV_8UC1, cv::Scalar(255));
  for (const DetectionBox& d : detections) {
    cv::rectangle(mask, cv::Point2d(d.x_min_px - margin_px, d.y_min_px - margin_px),
                  cv::Point2d(d.x_max_px + margin_px, d.y_max_px + margin_px), cv::Scalar(0),
                  cv::FILLED);
  }
  return mask;
}

}  // namespace

std::vector<cv::Point2d> KeyframeView::RawPixels(const std::vector<cv::Point2f>& view_px,
                                                 const CameraModel& camera) const {
  std::vector<cv::Point2d> raw(view_px.size());
  if (!rectified) {
    for (size_t i = 0; i < view_px.size(); ++i) {
      raw[i] = cv::Point2d((view_px[i].x + 0.5) / scale - 0.5, (view_px[i].y + 0.5) / scale - 0.5);
    }
    return raw;
  }
  if (view_px.empty()) return raw;
  const std::vector<cv::Point2d> undistorted = UndistortedPixels(view_px, camera);
  const cv::Matx33d k_inv = camera.K.inv();
  std::vector<cv::Point3d> rays(undistorted.size());
  for (size_t i = 0; i < undistorted.size(); ++i) {
    const cv::Vec3d r = k_inv * cv::Vec3d(undistorted[i].x, undistorted[i].y, 1);
    rays[i] = cv::Point3d(r[0] / r[2], r[1] / r[2], 1);
  }
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(camera.K), camera.dist,
                    raw);
  return raw;
}

std::vector<cv::Point2d> KeyframeView::UndistortedPixels(const std::vector<cv::Point2f>& view_px,
                                                         const CameraModel& camera) const {
  std::vector<cv::Point2d> out(view_px.size());
  if (rectified) {
    for (size_t i = 0; i < view_px.size(); ++i) {
      const cv::Vec3d u = undistorted_from_view * cv::Vec3d(view_px[i].x, view_px[i].y, 1);
      out[i] = cv::Point2d(u[0] / u[2], u[1] / u[2]);
    }
    return out;
  }
  const std::vector<cv::Point2d> raw = RawPixels(view_px, camera);
  if (camera.dist.empty() || raw.empty()) return raw;
  cv::undistortPoints(raw, out, camera.K, camera.dist, cv::noArray(), camera.K);
  return out;
}

cv::Matx33d KeyframeView::UndistortedFromViewHomography() const {
  if (rectified) return undistorted_from_view;
  return cv::Matx33d(1 / scale, 0, 0.5 / scale - 0.5, 0, 1 / scale, 0.5 / scale - 0.5, 0, 0, 1);
}

KeyframeView MakeScaledView(const cv::Mat& gray, double scale,
                            const std::vector<DetectionBox>& detections, double margin_px) {
  KeyframeView view;
  view.scale = scale;
  view.gray = gray;
  if (scale < 1) cv::resize(gray, view.gray, cv::Size(), scale, scale, cv::INTER_AREA);
  if (!detections.empty()) {
    cv::resize(BoxMask(gray.size(), detections, margin_px), view.mask, view.gray.size(), 0, 0,
               cv::INTER_NEAREST);
  }
  return view;
}

std::optional<KeyframeView> MakeRectifiedView(const cv::Mat& gray, const CameraModel& camera,
                                              const Rigid3d& prior_enu_from_cam, double ground_up_m,
                                              double gsd_m, double max_radius_m, int max_side_px,
                                              const std::vector<DetectionBox>& detections,
                                              double margin_px, bool north_up) {
  const Eigen::Vector3d c = prior_enu_from_cam.translation;
  if (!(c.z() - ground_up_m > 0.5) || !(gsd_m > 0)) return std::nullopt;
  // Ground footprint of the undistorted image border (samples along the edges).
  const cv::Matx33d k_inv = camera.K.inv();
  const Eigen::Matrix3d rotation = prior_enu_from_cam.rotation.toRotationMatrix();
  std::vector<cv::Point2d> border;
  const double w = camera.width - 1, h = camera.height - 1;
  for (int i = 0; i <= 8; ++i) {
    const double f = i / 8.0;
    border.insert(border.end(), {{f * w, 0}, {w, f * h}, {(1 - f) * w, h}, {0, (1 - f) * h}});
  }
  std::vector<cv::Point2d> undistorted = border;
  if (!camera.dist.empty()) {
    cv::undistortPoints(border, undistorted, camera.K, camera.dist, cv::noArray(), camera.K);
  }
  // View axes: east / south when north_up, else the image x axis and its perpendicular on the
  // ground, so the view's bounding box hugs the footprint at any yaw (fewer pixels).
  Eigen::Vector2d axis_u = (rotation * Eigen::Vector3d::UnitX()).head<2>();
  if (north_up || axis_u.norm() < 1e-6) axis_u = Eigen::Vector2d::UnitX();
  axis_u.normalize();
  const Eigen::Vector2d axis_v(axis_u.y(), -axis_u.x());
  double min_a = 1e300, min_b = 1e300, max_a = -1e300, max_b = -1e300;
  for (const cv::Point2d& u : undistorted) {
    const cv::Vec3d r = k_inv * cv::Vec3d(u.x, u.y, 1);
    const Eigen::Vector3d ray = rotation * Eigen::Vector3d(r[0], r[1], r[2]);
    if (ray.z() >= -1e-3) return std::nullopt;
    const Eigen::Vector3d g = c + (ground_up_m - c.z()) / ray.z() * ray;
    const Eigen::Vector2d d = (g - c).head<2>();
    if (d.norm() > max_radius_m) return std::nullopt;
    min_a = std::min(min_a, d.dot(axis_u)), max_a = std::max(max_a, d.dot(axis_u));
    min_b = std::min(min_b, d.dot(axis_v)), max_b = std::max(max_b, d.dot(axis_v));
  }
  // An oblique view's far field stretches over more ground than max_side_px pixels hold (and
  // holds little detail there): the view is clipped to max_side_px around the ground point of
  // the image centre, so the near, detailed part is kept.
  {
    const cv::Point2d centre_px = camera.Undistort({0.5 * w, 0.5 * h});
    const cv::Vec3d r = k_inv * cv::Vec3d(centre_px.x, centre_px.y, 1);
    const Eigen::Vector3d ray = rotation * Eigen::Vector3d(r[0], r[1], r[2]);
    const Eigen::Vector2d d = (c + (ground_up_m - c.z()) / ray.z() * ray - c).head<2>();
    const double span = max_side_px * gsd_m;
    auto clip = [span](double centre, double* lo, double* hi) {
      if (*hi - *lo <= span) return;
      const double start = std::clamp(centre - 0.5 * span, *lo, *hi - span);
      *lo = start;
      *hi = start + span;
    };
    clip(d.dot(axis_u), &min_a, &max_a);
    clip(d.dot(axis_v), &min_b, &max_b);
  }
  const int width = std::min(max_side_px, static_cast<int>(std::ceil((max_a - min_a) / gsd_m)));
  const int height = std::min(max_side_px, static_cast<int>(std::ceil((max_b - min_b) / gsd_m)));
  if (width < 16 || height < 16) return std::nullopt;
  KeyframeView view;
  view.rectified = true;
  view.gsd_m = gsd_m;
  // View pixel (x, y) centre -> ENU, then the plane-induced homography to undistorted pixels:
  // x_cam ~ R_cw (X - C) with X = (E, N, ground_up) = M (E, N, 1).
  const Eigen::Vector2d origin =
      c.head<2>() + (min_a + 0.5 * gsd_m) * axis_u + (min_b + 0.5 * gsd_m) * axis_v;
  view.enu_from_view = cv::Matx33d(gsd_m * axis_u.x(), gsd_m * axis_v.x(), origin.x(),
                                   gsd_m * axis_u.y(), gsd_m * axis_v.y(), origin.y(), 0, 0, 1);
  const cv::Matx33d m(1, 0, -c.x(), 0, 1, -c.y(), 0, 0, ground_up_m - c.z());
  view.undistorted_from_view =
      camera.K * CamFromEnuRotation(prior_enu_from_cam) * m * view.enu_from_view;
  // Remap tables: each view pixel's raw keyframe pixel, computed exactly on a lattice every
  // kStep pixels and interpolated bilinearly in between (the mapping is smooth).
  constexpr int kStep = 8;
  const int nx = (width - 1 + kStep - 1) / kStep + 1, ny = (height - 1 + kStep - 1) / kStep + 1;
  std::vector<cv::Point2f> lattice;
  lattice.reserve(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) lattice.emplace_back(float(i * kStep), float(j * kStep));
  }
  const std::vector<cv::Point2d> raw = view.RawPixels(lattice, camera);
  cv::Mat coarse_x(ny, nx, CV_32F), coarse_y(ny, nx, CV_32F);
  for (size_t i = 0; i < raw.size(); ++i) {
    coarse_x.at<float>(static_cast<int>(i)) = static_cast<float>(raw[i].x);
    coarse_y.at<float>(static_cast<int>(i)) = static_cast<float>(raw[i].y);
  }
  cv::Mat map_x(height, width, CV_32F), map_y(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    const int j = std::min(y / kStep, ny - 2);
    const float fy = static_cast<float>(y - j * kStep) / kStep;
    float* mx = map_x.ptr<float>(y);
    float* my = map_y.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const int i = std::min(x / kStep, nx - 2);
      const float fx = static_cast<float>(x - i * kStep) / kStep;
      auto lerp = [&](const cv::Mat& m) {
        const float a = m.at<float>(j, i), b = m.at<float>(j, i + 1);
        const float c = m.at<float>(j + 1, i), d = m.at<float>(j + 1, i + 1);
        return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d);
      };
      mx[x] = lerp(coarse_x);
      my[x] = lerp(coarse_y);
    }
  }
  cv::remap(gray, view.gray, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(cv::Mat(gray.size(), CV_8UC1, cv::Scalar(255)), view.valid, map_x, map_y,
            cv::INTER_NEAREST, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat source_mask = detections.empty() ? cv::Mat(gray.size(), CV_8UC1, cv::Scalar(255))
                                           : BoxMask(gray.size(), detections, margin_px);
  cv::remap(source_mask, view.mask, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  cv::erode(view.mask, view.mask, cv::Mat(), cv::Point(-1, -1), 3);  // no features on the rim
  return view;
}

}  // namespace geoloc
