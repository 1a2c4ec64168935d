// Street view in the VO frame by PnP (engine/localization/streetview/street_view_pnp.h).
#include "engine/localization/streetview/street_view_pnp.h"

#include <cmath>
#include <unordered_map>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc::streetview {

absl::Status StreetViewPnpOptions::Validate() const {
  if (!(association_radius_px > 0) || !(reprojection_px > 0) || iterations < 1 ||
      !(confidence > 0 && confidence < 1) || min_inliers < 4) {
    return absl::InvalidArgumentError(
        "street-view PnP needs radius, threshold > 0, iterations >= 1, confidence in (0, 1), "
        "min_inliers >= 4");
  }
  return absl::OkStatus();
}

absl::StatusOr<StreetViewPnp> LocateStreetViewInVo(
    const std::vector<cv::Point2f>& keyframe_px, const std::vector<cv::Point2f>& street_view_px,
    const std::vector<MapPointObservation>& map_points, const cv::Matx33d& K_sv,
    const StreetViewPnpOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (keyframe_px.size() != street_view_px.size()) {
    return absl::InvalidArgumentError("street-view PnP: correspondence lists differ in length");
  }
  if (!(K_sv(0, 0) > 0) || !(K_sv(1, 1) > 0)) {
    return absl::InvalidArgumentError("street-view PnP: street view without a focal length");
  }
  // Map points bucketed by pixel cell for the radius search.
  const double cell = options.association_radius_px;
  auto key = [cell](double x, double y) {
    return (static_cast<int64_t>(std::floor(x / cell)) << 32) ^
           static_cast<int64_t>(static_cast<uint32_t>(std::floor(y / cell)));
  };
  std::unordered_multimap<int64_t, int> buckets;
  for (size_t i = 0; i < map_points.size(); ++i) {
    if (!map_points[i].point_in_vo.allFinite()) {
      return absl::InvalidArgumentError("street-view PnP: non-finite map point");
    }
    buckets.emplace(key(map_points[i].pixel.x, map_points[i].pixel.y), static_cast<int>(i));
  }
  // Nearest map point per correspondence, then one correspondence per map point (the closest).
  std::unordered_map<int, std::pair<int, double>> best_for_point;
  const double r2 = options.association_radius_px * options.association_radius_px;
  for (size_t c = 0; c < keyframe_px.size(); ++c) {
    const cv::Point2f& p = keyframe_px[c];
    const int64_t cx = static_cast<int64_t>(std::floor(p.x / cell));
    const int64_t cy = static_cast<int64_t>(std::floor(p.y / cell));
    int best = -1;
    double best_d2 = r2;
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const int64_t k = ((cx + dx) << 32) ^ static_cast<int64_t>(static_cast<uint32_t>(cy + dy));
        auto range = buckets.equal_range(k);
        for (auto it = range.first; it != range.second; ++it) {
          const cv::Point2f& q = map_points[it->second].pixel;
          const double d2 = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
          if (d2 <= best_d2) {
            best_d2 = d2;
            best = it->second;
          }
        }
      }
    }
    if (best < 0) continue;
    auto [it, inserted] = best_for_point.emplace(best, std::make_pair(static_cast<int>(c), best_d2));
    if (!inserted && best_d2 < it->second.second) it->second = {static_cast<int>(c), best_d2};
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const auto& [point, corr] : best_for_point) {
    const Eigen::Vector3d& x = map_points[point].point_in_vo;
    object.emplace_back(x.x(), x.y(), x.z());
    image.emplace_back(street_view_px[corr.first].x, street_view_px[corr.first].y);
  }
  StreetViewPnp out;
  out.associated = static_cast<int>(object.size());
  if (out.associated < options.min_inliers) {
    return absl::NotFoundError(absl::StrFormat(
        "street-view PnP: %d correspondences with a map point < %d", out.associated,
        options.min_inliers));
  }
  cv::Mat rvec, tvec, inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object, image, cv::Mat(K_sv), cv::Mat(), rvec, tvec, false,
                            options.iterations, options.reprojection_px, options.confidence,
                            inliers, cv::SOLVEPNP_EPNP);
    if (ok && inliers.rows >= 4) {
      std::vector<cv::Point3d> o;
      std::vector<cv::Point2d> i2;
      for (int r = 0; r < inliers.rows; ++r) {
        o.push_back(object[inliers.at<int>(r)]);
        i2.push_back(image[inliers.at<int>(r)]);
      }
      cv::solvePnPRefineLM(o, i2, cv::Mat(K_sv), cv::Mat(), rvec, tvec);
      std::vector<cv::Point2d> projected;
      cv::projectPoints(o, rvec, tvec, cv::Mat(K_sv), cv::Mat(), projected);
      double ss = 0;
      for (size_t k = 0; k < o.size(); ++k) {
        const cv::Point2d e = projected[k] - i2[k];
        ss += e.dot(e);
      }
      out.rms_px = std::sqrt(ss / o.size());
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("street-view PnP: ", e.what()));
  }
  out.inliers = ok ? inliers.rows : 0;
  if (out.inliers < options.min_inliers) {
    return absl::NotFoundError(absl::StrFormat("street-view PnP: %d inliers < %d", out.inliers,
                                               options.min_inliers));
  }
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  // solvePnP gives sv_from_vo; invert.
  Eigen::Matrix3d sv_from_vo;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) sv_from_vo(a, b) = R(a, b);
  }
  const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  out.vo_from_sv.rotation = Eigen::Quaterniond(sv_from_vo.transpose());
  out.vo_from_sv.translation = -(sv_from_vo.transpose() * t);
  return out;
}

}  // namespace geoloc::streetview
