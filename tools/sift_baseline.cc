#include "tools/sift_baseline.h"

#include <chrono>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "tools/map_crop.h"

namespace geoloc {

absl::StatusOr<BaselineResult> RegisterSiftBaseline(ReferenceStore* store,
                                                    const LocalFrame& frame, const cv::Mat& photo,
                                                    const Eigen::Vector2d& prior_enu,
                                                    double photo_gsd_m, double search_radius_m,
                                                    const BaselineOptions& options) {
  if (photo.empty()) return absl::InvalidArgumentError("empty photo");
  if (!(photo_gsd_m > 0)) return absl::InvalidArgumentError("photo GSD must be > 0");
  const auto start = std::chrono::steady_clock::now();
  BaselineResult result;
  const double footprint = 0.5 * std::hypot(photo.cols, photo.rows) * photo_gsd_m;
  auto ortho_gsd =
      OrthoGsdAround(store, frame, prior_enu.x(), prior_enu.y(), footprint + search_radius_m);
  if (!ortho_gsd.ok()) {
    if (!absl::IsNotFound(ortho_gsd.status())) return ortho_gsd.status();
    result.reason = std::string(ortho_gsd.status().message());
    return result;
  }
  double gsd = std::max({options.working_gsd_m, *ortho_gsd / options.max_ortho_upsample,
                         photo_gsd_m});
  const double photo_scale_cap =
      static_cast<double>(options.max_photo_px) / std::max(photo.cols, photo.rows);
  gsd = std::max(gsd, photo_gsd_m / photo_scale_cap);
  result.working_gsd_m = gsd;
  cv::Mat grey, small;
  if (photo.channels() == 1) {
    grey = photo;
  } else {
    cv::cvtColor(photo, grey, cv::COLOR_BGR2GRAY);
  }
  const double s = photo_gsd_m / gsd;  // <= 1
  cv::resize(grey, small, cv::Size(), s, s, cv::INTER_AREA);
  auto crop = CropOrtho(store, frame, prior_enu.x(), prior_enu.y(), footprint + search_radius_m,
                        gsd);
  if (!crop.ok()) {
    if (absl::IsNotFound(crop.status()) || absl::IsResourceExhausted(crop.status())) {
      result.reason = std::string(crop.status().message());
      return result;
    }
    return crop.status();
  }
  cv::Mat crop_grey;
  cv::cvtColor(crop->bgr, crop_grey, cv::COLOR_BGR2GRAY);
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<cv::KeyPoint> kp_photo, kp_map;
  cv::Mat d_photo, d_map;
  sift->detectAndCompute(small, cv::noArray(), kp_photo, d_photo);
  sift->detectAndCompute(crop_grey, crop->valid, kp_map, d_map);
  auto finish = [&]() {
    result.total_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  if (kp_photo.size() < 4 || kp_map.size() < 4) {
    result.reason = absl::StrCat("too few features (photo ", kp_photo.size(), ", ortho ",
                                 kp_map.size(), ")");
    return finish();
  }
  cv::BFMatcher matcher(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(d_photo, d_map, knn, 2);
  std::vector<cv::Point2f> from, to;
  for (const auto& m : knn) {
    if (m.size() == 2 && m[0].distance < options.ratio * m[1].distance) {
      from.push_back(kp_photo[m[0].queryIdx].pt);
      to.push_back(kp_map[m[0].trainIdx].pt);
    }
  }
  result.matches = static_cast<int>(from.size());
  if (from.size() < 4) {
    result.reason = absl::StrCat("only ", from.size(), " ratio-test matches");
    return finish();
  }
  std::vector<uchar> inlier_mask;
  cv::setRNGSeed(0);
  const cv::Mat h = cv::findHomography(from, to, cv::RANSAC, options.ransac_px, inlier_mask, 5000,
                                       0.999);
  result.inliers = cv::countNonZero(inlier_mask);
  if (h.empty() || result.inliers < options.min_inliers) {
    result.reason = absl::StrCat(result.inliers, " RANSAC inliers of ", from.size(),
                                 " matches (need ", options.min_inliers, ")");
    return finish();
  }
  std::vector<cv::Point2f> centre{{0.5f * (small.cols - 1), 0.5f * (small.rows - 1)}}, mapped;
  cv::perspectiveTransform(centre, mapped, h);
  result.centre_ground_enu = crop->EnuAt(mapped[0].x, mapped[0].y);
  result.success = true;
  result.reason = absl::StrCat(result.inliers, " inliers of ", from.size(), " matches at ", gsd,
                               " m/px");
  return finish();
}

}  // namespace geoloc
