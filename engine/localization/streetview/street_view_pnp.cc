// Street view in the VO frame by PnP (engine/localization/streetview/street_view_pnp.h).
#include "engine/localization/streetview/street_view_pnp.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc::streetview {

absl::Status StreetViewPnpOptions::Validate() const {
  if (!(association_radius_px > 0) || !(reprojection_px > 0) || iterations < 1 ||
      !(confidence > 0 && confidence < 1) || min_inliers < 4 || !(interpolation_radius_px > 0) ||
      interpolation_min_points < 3 || interpolation_neighbours < interpolation_min_points ||
      !(interpolation_max_residual > 0)) {
    return absl::InvalidArgumentError(
        "street-view PnP needs radius, threshold > 0, iterations >= 1, confidence in (0, 1), "
        "min_inliers >= 4, interpolation radius and residual > 0, interpolation_min_points >= 3");
  }
  return absl::OkStatus();
}

namespace {

// Seeded USAC PnP + LM refinement of `object` (world) against `image` (undistorted pixels of
// K): fills out->vo_from_sv (world_from_cam), inliers, rms_px. NOT_FOUND under min_inliers.
absl::Status SolvePnp(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image,
                      const cv::Matx33d& K, const StreetViewPnpOptions& options,
                      StreetViewPnp* out) {
  cv::Mat rvec, tvec, inliers;
  bool ok = false;
  std::vector<int> idx;
  try {
    cv::UsacParams p;
    p.threshold = options.reprojection_px;
    p.confidence = options.confidence;
    p.maxIterations = options.iterations;
    p.randomGeneratorState = static_cast<int>(options.seed);
    p.isParallel = false;
    p.sampler = cv::SAMPLING_UNIFORM;
    p.score = cv::SCORE_METHOD_MSAC;
    p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
    cv::Mat Km(K);
    ok = cv::solvePnPRansac(object, image, Km, cv::Mat(), rvec, tvec, inliers, p);
    if (ok && !inliers.empty()) {
      // Indices (CV_32S) or a per-point mask (CV_8U), depending on the OpenCV path.
      if (inliers.type() == CV_8U && inliers.total() == object.size()) {
        for (size_t k = 0; k < object.size(); ++k) {
          if (inliers.at<uchar>(static_cast<int>(k))) idx.push_back(static_cast<int>(k));
        }
      } else {
        cv::Mat i32;
        inliers.convertTo(i32, CV_32S);
        for (size_t k = 0; k < i32.total(); ++k) idx.push_back(i32.at<int>(static_cast<int>(k)));
      }
    }
    if (ok && idx.size() >= 4) {
      std::vector<cv::Point3d> o;
      std::vector<cv::Point2d> i2;
      for (int r : idx) {
        o.push_back(object[r]);
        i2.push_back(image[r]);
      }
      cv::solvePnPRefineLM(o, i2, cv::Mat(K), cv::Mat(), rvec, tvec);
      std::vector<cv::Point2d> projected;
      cv::projectPoints(o, rvec, tvec, cv::Mat(K), cv::Mat(), projected);
      double ss = 0;
      for (size_t k = 0; k < o.size(); ++k) {
        const cv::Point2d e = projected[k] - i2[k];
        ss += e.dot(e);
      }
      out->rms_px = std::sqrt(ss / o.size());
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("PnP: ", e.what()));
  }
  out->inliers = ok ? static_cast<int>(idx.size()) : 0;
  if (out->inliers < options.min_inliers) {
    return absl::NotFoundError(absl::StrFormat("PnP: %d inliers < %d", out->inliers,
                                               options.min_inliers));
  }
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  // solvePnP gives cam_from_world; invert.
  Eigen::Matrix3d cam_from_world;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) cam_from_world(a, b) = R(a, b);
  }
  const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  out->vo_from_sv.rotation = Eigen::Quaterniond(cam_from_world.transpose());
  out->vo_from_sv.translation = -(cam_from_world.transpose() * t);
  return absl::OkStatus();
}

}  // namespace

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
  if (absl::Status s = SolvePnp(object, image, K_sv, options, &out); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat("street-view ", s.message()));
  }
  return out;
}

absl::StatusOr<StreetViewPnp> LocateKeyframeInVo(const std::vector<MapPointObservation>& map_points,
                                                 const cv::Matx33d& K,
                                                 const StreetViewPnpOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0)) {
    return absl::InvalidArgumentError("keyframe PnP: camera without a focal length");
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const MapPointObservation& m : map_points) {
    if (!m.point_in_vo.allFinite() || !std::isfinite(m.pixel.x) || !std::isfinite(m.pixel.y)) {
      return absl::InvalidArgumentError("keyframe PnP: non-finite map point");
    }
    object.emplace_back(m.point_in_vo.x(), m.point_in_vo.y(), m.point_in_vo.z());
    image.emplace_back(m.pixel.x, m.pixel.y);
  }
  StreetViewPnp out;
  out.associated = static_cast<int>(object.size());
  if (out.associated < options.min_inliers) {
    return absl::NotFoundError(absl::StrFormat("keyframe PnP: %d map points < %d",
                                               out.associated, options.min_inliers));
  }
  if (absl::Status s = SolvePnp(object, image, K, options, &out); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat("keyframe ", s.message()));
  }
  return out;
}

absl::StatusOr<StreetViewPnp> LocateStreetViewInVoInterpolated(
    const std::vector<cv::Point2f>& keyframe_px, const std::vector<cv::Point2f>& street_view_px,
    const std::vector<MapPointObservation>& map_points, const cv::Matx33d& K_kf,
    const Rigid3d& vo_from_kf, const cv::Matx33d& K_sv, const StreetViewPnpOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (keyframe_px.size() != street_view_px.size()) {
    return absl::InvalidArgumentError("street-view PnP: correspondence lists differ in length");
  }
  if (!(K_sv(0, 0) > 0) || !(K_sv(1, 1) > 0) || !(K_kf(0, 0) > 0) || !(K_kf(1, 1) > 0)) {
    return absl::InvalidArgumentError("street-view PnP: a camera without a focal length");
  }
  // Map points in the keyframe's camera: normalized coordinates and inverse depth.
  const Rigid3d kf_from_vo = vo_from_kf.Inverse();
  struct Near {
    cv::Point2f px;
    double xn, yn, inv_depth;
  };
  std::vector<Near> pts;
  for (const MapPointObservation& m : map_points) {
    if (!m.point_in_vo.allFinite()) {
      return absl::InvalidArgumentError("street-view PnP: non-finite map point");
    }
    const Eigen::Vector3d c = kf_from_vo * m.point_in_vo;
    if (!(c.z() > 0)) continue;
    pts.push_back({m.pixel, (m.pixel.x - K_kf(0, 2)) / K_kf(0, 0),
                   (m.pixel.y - K_kf(1, 2)) / K_kf(1, 1), 1.0 / c.z()});
  }
  const double cell = options.interpolation_radius_px;
  auto cell_of = [cell](double v) { return static_cast<int64_t>(std::floor(v / cell)); };
  auto key = [](int64_t cx, int64_t cy) {
    return (cx << 32) ^ static_cast<int64_t>(static_cast<uint32_t>(cy));
  };
  std::unordered_multimap<int64_t, int> buckets;
  for (size_t i = 0; i < pts.size(); ++i) {
    buckets.emplace(key(cell_of(pts[i].px.x), cell_of(pts[i].px.y)), static_cast<int>(i));
  }
  const double r2 = cell * cell;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  std::vector<int> near;
  for (size_t c = 0; c < keyframe_px.size(); ++c) {
    const cv::Point2f& p = keyframe_px[c];
    near.clear();
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        auto range = buckets.equal_range(key(cell_of(p.x) + dx, cell_of(p.y) + dy));
        for (auto it = range.first; it != range.second; ++it) {
          const cv::Point2f& q = pts[it->second].px;
          if ((q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y) <= r2) near.push_back(it->second);
        }
      }
    }
    auto d2 = [&](int i) {
      const cv::Point2f& q = pts[i].px;
      return (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
    };
    std::sort(near.begin(), near.end(), [&](int a, int b) { return d2(a) < d2(b) || (d2(a) == d2(b) && a < b); });
    if (static_cast<int>(near.size()) > options.interpolation_neighbours) {
      near.resize(options.interpolation_neighbours);
    }
    if (static_cast<int>(near.size()) < options.interpolation_min_points) continue;
    // inv_depth = a xn + b yn + c over the neighbours.
    Eigen::MatrixXd A(near.size(), 3);
    Eigen::VectorXd b(near.size());
    for (size_t k = 0; k < near.size(); ++k) {
      A(k, 0) = pts[near[k]].xn;
      A(k, 1) = pts[near[k]].yn;
      A(k, 2) = 1;
      b(k) = pts[near[k]].inv_depth;
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::Vector3d sv = svd.singularValues();
    if (!(sv(2) > 1e-6 * sv(0))) continue;  // neighbours on a line
    const Eigen::Vector3d abc = svd.solve(b);
    const Eigen::VectorXd residual = A * abc - b;
    bool ok = true;
    for (size_t k = 0; k < near.size() && ok; ++k) {
      ok = std::abs(residual(k)) <= options.interpolation_max_residual * b(k);
    }
    if (!ok) continue;  // a depth edge (or a wrong map point) around this pixel
    const double xn = (p.x - K_kf(0, 2)) / K_kf(0, 0), yn = (p.y - K_kf(1, 2)) / K_kf(1, 1);
    const double inv_depth = abc(0) * xn + abc(1) * yn + abc(2);
    if (!(inv_depth > 0)) continue;
    const Eigen::Vector3d x = vo_from_kf * (Eigen::Vector3d(xn, yn, 1.0) / inv_depth);
    object.emplace_back(x.x(), x.y(), x.z());
    image.emplace_back(street_view_px[c].x, street_view_px[c].y);
  }
  StreetViewPnp out;
  out.associated = static_cast<int>(object.size());
  if (out.associated < options.min_inliers) {
    return absl::NotFoundError(absl::StrFormat(
        "street-view PnP: %d correspondences with map points around them < %d", out.associated,
        options.min_inliers));
  }
  if (absl::Status s = SolvePnp(object, image, K_sv, options, &out); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat("street-view ", s.message()));
  }
  return out;
}

}  // namespace geoloc::streetview
