// Virtual views (engine/localization/streetview/virtual_views.h).
#include "engine/localization/streetview/virtual_views.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"

namespace geoloc::streetview {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

cv::Matx33d RotationAboutImpl(double longitude_deg, double tilt_deg) {
  const double phi = longitude_deg * kDegToRad;
  cv::Vec3d axis(std::cos(phi), std::sin(phi), 0);
  cv::Vec3d rvec = axis * (tilt_deg * kDegToRad);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  return R;
}

cv::Point2d Apply(const cv::Matx33d& H, double x, double y) {
  const cv::Vec3d p = H * cv::Vec3d(x, y, 1);
  return {p[0] / p[2], p[1] / p[2]};
}

cv::Matx33d Translate(double dx, double dy) { return {1, 0, dx, 0, 1, dy, 0, 0, 1}; }
cv::Matx33d Scale(double sx, double sy) { return {sx, 0, 0, 0, sy, 0, 0, 0, 1}; }

// Bounding box of the image border (sampled) under H; false when a border point maps to or
// behind the plane at infinity.
bool WarpedBounds(const cv::Matx33d& H, cv::Size size, cv::Rect2d* box) {
  double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300;
  const int steps = 16;
  for (int i = 0; i <= steps; ++i) {
    const double s = static_cast<double>(i) / steps;
    const double xs[4] = {s * (size.width - 1), s * (size.width - 1), 0, size.width - 1.0};
    const double ys[4] = {0, size.height - 1.0, s * (size.height - 1), s * (size.height - 1)};
    for (int k = 0; k < 4; ++k) {
      const cv::Vec3d p = H * cv::Vec3d(xs[k], ys[k], 1);
      if (!(p[2] > 1e-6)) return false;
      min_x = std::min(min_x, p[0] / p[2]);
      max_x = std::max(max_x, p[0] / p[2]);
      min_y = std::min(min_y, p[1] / p[2]);
      max_y = std::max(max_y, p[1] / p[2]);
    }
  }
  *box = cv::Rect2d(min_x, min_y, max_x - min_x, max_y - min_y);
  return std::isfinite(box->width) && std::isfinite(box->height);
}

}  // namespace

cv::Matx33d ViewFromCamera(const VirtualView& view) {
  return RotationAboutImpl(view.longitude_deg, view.tilt_deg);
}

std::vector<VirtualView> ViewsForAttitude(const std::vector<VirtualView>& views,
                                          const cv::Matx33d& enu_from_cam,
                                          ViewProjection projection, double margin_deg) {
  if (projection != ViewProjection::kPerspective) return views;
  auto elevation_deg = [](const cv::Vec3d& d) {
    return std::atan2(d[2], std::hypot(d[0], d[1])) / kDegToRad;
  };
  const double camera = std::abs(elevation_deg(enu_from_cam * cv::Vec3d(0, 0, 1)));
  std::vector<VirtualView> out;
  for (const VirtualView& v : views) {
    if (v.tilt_deg == 0) {
      out.push_back(v);
      continue;
    }
    // The virtual camera's optical axis: X_cam = view_from_cam^T X_view.
    const cv::Vec3d axis = enu_from_cam * (ViewFromCamera(v).t() * cv::Vec3d(0, 0, 1));
    if (std::abs(elevation_deg(axis)) < camera - margin_deg) out.push_back(v);
  }
  return out;
}

absl::Status VirtualViewOptions::Validate() const {
  if (tilts_deg.empty()) return absl::InvalidArgumentError("virtual views need at least one tilt");
  for (double t : tilts_deg) {
    if (!std::isfinite(t) || std::abs(t) >= 80) {
      return absl::InvalidArgumentError(
          absl::StrFormat("virtual view tilt %g deg is outside (-80, 80)", t));
    }
  }
  if (longitudes_deg.empty()) {
    return absl::InvalidArgumentError("virtual views need at least one longitude");
  }
  for (double l : longitudes_deg) {
    if (!std::isfinite(l)) return absl::InvalidArgumentError("virtual view longitude not finite");
  }
  if (!(max_area_ratio >= 0.1 && max_area_ratio <= 10)) {
    return absl::InvalidArgumentError("max_area_ratio must be in [0.1, 10]");
  }
  if (max_features_per_view < 0) {
    return absl::InvalidArgumentError("max_features_per_view must be >= 0");
  }
  if (features.affine_tilts != 0) {
    return absl::InvalidArgumentError(
        "features.affine_tilts must be 0: the virtual views are the affine simulation");
  }
  if (features.detector != FeatureDetector::kSift) {
    return absl::InvalidArgumentError("virtual views use SIFT (float descriptors for FLANN)");
  }
  return features.Validate();
}

std::vector<VirtualView> VirtualViewOptions::Views() const {
  std::vector<VirtualView> views;
  auto same = [&](const VirtualView& a, const VirtualView& b) {
    if (a.tilt_deg == 0 && b.tilt_deg == 0) return true;
    if (projection == ViewProjection::kAffine) {
      // t depends on |tilt| only; a longitude and longitude + 180 compress the same axis.
      const double dl = std::fmod(std::abs(a.longitude_deg - b.longitude_deg), 180.0);
      return std::abs(std::abs(a.tilt_deg) - std::abs(b.tilt_deg)) < 1e-9 &&
             (dl < 1e-9 || std::abs(dl - 180.0) < 1e-9);
    }
    return a.tilt_deg == b.tilt_deg && a.longitude_deg == b.longitude_deg;
  };
  auto add = [&](const VirtualView& v) {
    for (const VirtualView& w : views) {
      if (same(v, w)) return;
    }
    views.push_back(v);
  };
  for (double t : tilts_deg) {
    if (t == 0) add({0, 0});
  }
  for (double t : tilts_deg) {
    if (t == 0) continue;
    for (double l : longitudes_deg) add({t, l});
  }
  return views;
}

absl::StatusOr<ViewWarp> ComputeViewWarp(const VirtualView& view, cv::Size image_size,
                                         const cv::Matx33d& K, ViewProjection projection,
                                         double max_area_ratio) {
  if (image_size.width <= 0 || image_size.height <= 0) {
    return absl::InvalidArgumentError("virtual view of an empty image");
  }
  if (view.tilt_deg == 0) return ViewWarp{cv::Matx33d::eye(), image_size};
  cv::Matx33d H;
  if (projection == ViewProjection::kPerspective) {
    if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) {
      return absl::InvalidArgumentError("perspective virtual views need a focal length");
    }
    H = K * ViewFromCamera(view) * K.inv();
  } else {
    const double t = 1.0 / std::cos(std::abs(view.tilt_deg) * kDegToRad);
    const double phi = -view.longitude_deg * kDegToRad;  // rotate the tilt axis onto x
    const cv::Matx33d rot(std::cos(phi), -std::sin(phi), 0, std::sin(phi), std::cos(phi), 0, 0,
                          0, 1);
    H = Scale(1.0 / t, 1.0) * rot;
  }
  cv::Rect2d box;
  if (!WarpedBounds(H, image_size, &box)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "virtual view (tilt %g deg, longitude %g deg) turns the image past its field of view",
        view.tilt_deg, view.longitude_deg));
  }
  const double area = box.width * box.height;
  const double limit = max_area_ratio * image_size.area();
  const double s = area > limit ? std::sqrt(limit / area) : 1.0;
  const cv::Matx33d view_from_image = Scale(s, s) * Translate(-box.x, -box.y) * H;
  const cv::Size size(std::max(1, static_cast<int>(std::ceil(box.width * s))),
                      std::max(1, static_cast<int>(std::ceil(box.height * s))));
  return ViewWarp{view_from_image, size};
}

absl::StatusOr<ViewFeatures> ExtractViewFeatures(const cv::Mat& grey, const cv::Matx33d& K,
                                                 const VirtualViewOptions& options) {
  return ExtractViewFeatures(grey, K, options, options.Views(), nullptr);
}

absl::StatusOr<ViewFeatures> ExtractViewFeatures(const cv::Mat& grey, const cv::Matx33d& K_in,
                                                 const VirtualViewOptions& options,
                                                 const std::vector<VirtualView>& views,
                                                 const Features* zero_view) {
  if (views.empty()) return absl::InvalidArgumentError("virtual views: empty view list");
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  if (grey.empty() || grey.type() != CV_8UC1) {
    return absl::InvalidArgumentError("virtual views need a non-empty 8-bit grey image");
  }
  cv::Matx33d K = K_in;
  if (!(K(0, 0) > 0)) {
    K = cv::Matx33d(grey.cols, 0, (grey.cols - 1) / 2.0, 0, grey.cols, (grey.rows - 1) / 2.0, 0,
                    0, 1);
  }
  FeatureOptions fo = options.features;
  fo.max_features = options.max_features_per_view;
  ViewFeatures out;
  out.views = views;
  std::vector<cv::Mat> descriptor_blocks;
  for (size_t v = 0; v < out.views.size(); ++v) {
    const VirtualView& view = out.views[v];
    auto warp = ComputeViewWarp(view, grey.size(), K, options.projection, options.max_area_ratio);
    if (!warp.ok()) return warp.status();
    cv::Mat view_image, mask;
    if (view.tilt_deg == 0) {
      view_image = grey;
    } else {
      cv::Mat source = grey;
      if (options.projection == ViewProjection::kAffine) {
        // ASIFT's anti-aliasing: blur along the compressed direction before sampling.
        const double t = 1.0 / std::cos(std::abs(view.tilt_deg) * kDegToRad);
        const double sigma = 0.8 * std::sqrt(std::max(0.0, t * t - 1.0));
        const double phi = view.longitude_deg * kDegToRad;
        const double sx = std::max(0.01, sigma * std::abs(std::cos(phi)));
        const double sy = std::max(0.01, sigma * std::abs(std::sin(phi)));
        cv::GaussianBlur(grey, source, cv::Size(0, 0), sx, sy);
      }
      cv::warpPerspective(source, view_image, cv::Mat(warp->view_from_image), warp->size,
                          cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
      cv::Mat ones(grey.size(), CV_8U, cv::Scalar(255));
      cv::warpPerspective(ones, mask, cv::Mat(warp->view_from_image), warp->size,
                          cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
      cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(9, 9)));
    }
    absl::StatusOr<Features> features;
    if (view.tilt_deg == 0 && zero_view != nullptr) {
      if (zero_view->detector != FeatureDetector::kSift ||
          static_cast<size_t>(zero_view->descriptors.rows) != zero_view->keypoints.size()) {
        return absl::InvalidArgumentError("virtual views: shared tilt-0 features are not SIFT");
      }
      features = *zero_view;
    } else {
      features = ExtractFeatures(view_image, fo, mask);
    }
    if (!features.ok()) return features.status();
    const cv::Matx33d image_from_view = warp->view_from_image.inv();
    for (const cv::KeyPoint& kp : features->keypoints) {
      cv::KeyPoint back = kp;
      const cv::Point2d p = Apply(image_from_view, kp.pt.x, kp.pt.y);
      back.pt = cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y));
      if (p.x < 0 || p.y < 0 || p.x > grey.cols - 1 || p.y > grey.rows - 1) continue;
      back.class_id = static_cast<int>(v);
      out.keypoints.push_back(back);
      out.view.push_back(static_cast<int>(v));
    }
    // Keep the descriptor rows of the kept keypoints only.
    cv::Mat kept;
    for (size_t k = 0; k < features->keypoints.size(); ++k) {
      const cv::Point2d p =
          Apply(image_from_view, features->keypoints[k].pt.x, features->keypoints[k].pt.y);
      if (p.x < 0 || p.y < 0 || p.x > grey.cols - 1 || p.y > grey.rows - 1) continue;
      kept.push_back(features->descriptors.row(static_cast<int>(k)));
    }
    if (!kept.empty()) descriptor_blocks.push_back(kept);
  }
  if (!descriptor_blocks.empty()) cv::vconcat(descriptor_blocks, out.descriptors);
  return out;
}

}  // namespace geoloc::streetview
