// ArUco detection, IPPE-square PnP and its covariance (see marker_detector.h).
#include "engine/localization/markers/marker_detector.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

Eigen::Matrix3d SkewExp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

std::vector<cv::Point3d> ObjectPoints(double size_m) {
  std::vector<cv::Point3d> out;
  for (const Eigen::Vector3d& c : MarkerCornersInMarker(size_m)) out.emplace_back(c.x(), c.y(), c.z());
  return out;
}

// Raw-pixel projections of the corners under (R, t).
std::vector<cv::Point2d> ProjectCorners(const Eigen::Matrix3d& rotation,
                                        const Eigen::Vector3d& translation, double size_m,
                                        const CameraModel& camera) {
  cv::Matx33d r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = rotation(i, j);
  cv::Vec3d rvec;
  cv::Rodrigues(r, rvec);
  const cv::Vec3d tvec(translation.x(), translation.y(), translation.z());
  std::vector<cv::Point2d> out;
  cv::projectPoints(ObjectPoints(size_m), rvec, tvec, camera.K, camera.dist, out);
  return out;
}

Rigid3d FromCv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rotation(i, j) = r(i, j);
  return Rigid3d(Eigen::Quaterniond(rotation).normalized(),
                 Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
}

double CornerRms(const std::vector<cv::Point2d>& a, const std::array<cv::Point2d, 4>& b) {
  double sum = 0;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = a[i] - b[i];
    sum += d.dot(d);
  }
  return std::sqrt(sum / 4);
}


double Bilinear(const cv::Mat& grey, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= grey.cols || y0 + 1 >= grey.rows) return -1;
  const double fx = x - x0, fy = y - y0;
  const uint8_t* r0 = grey.ptr<uint8_t>(y0);
  const uint8_t* r1 = grey.ptr<uint8_t>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) + fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

// Sub-pixel edge points along each side's outer border edge (dark inside, bright outside),
// a line per side, corners = intersections of adjacent lines. cornerSubPix is biased for the
// rounded L-corners of a blurred marker; the edges are not. Keeps the input when a side has
// too few edge points or a corner moves more than max_shift_px.
void RefineCornersByEdges(const cv::Mat& grey, int cells, double max_shift_px,
                          std::array<cv::Point2d, 4>* corners) {
  const std::array<cv::Point2d, 4> in = *corners;
  const cv::Point2d centre = (in[0] + in[1] + in[2] + in[3]) / 4;
  cv::Vec3d lines[4];  // a x + b y + c = 0, (a, b) unit
  for (int s = 0; s < 4; ++s) {
    const cv::Point2d p = in[s], q = in[(s + 1) % 4];
    const double len = cv::norm(q - p);
    if (len < 4) return;
    const cv::Point2d dir = (q - p) / len;
    cv::Point2d normal(dir.y, -dir.x);
    if (normal.dot((p + q) / 2 - centre) < 0) normal = -normal;
    const double search = std::clamp(0.8 * len / cells, 1.5, 4.0);
    const int samples = std::clamp(static_cast<int>(len / 2), 5, 30);
    std::vector<cv::Point2d> points;
    for (int i = 0; i < samples; ++i) {
      const double t = 0.15 + 0.7 * i / (samples - 1);
      const cv::Point2d base = p + t * (q - p);
      const double step = 0.25;
      const int m = static_cast<int>(search / step);
      std::vector<double> grad(2 * m + 1, 0);
      bool valid = true;
      double lo = 1e9, hi = -1e9;
      for (int k = -m; k <= m && valid; ++k) {
        const cv::Point2d a = base + (k * step - 0.5) * normal, b = base + (k * step + 0.5) * normal;
        const double ia = Bilinear(grey, a.x, a.y), ib = Bilinear(grey, b.x, b.y);
        if (ia < 0 || ib < 0) valid = false;
        grad[k + m] = ib - ia;
        lo = std::min(lo, ia), hi = std::max(hi, ib);
      }
      if (!valid) continue;
      const int best = static_cast<int>(std::max_element(grad.begin(), grad.end()) - grad.begin());
      if (best == 0 || best == 2 * m || grad[best] < 0.25 * (hi - lo) || hi - lo < 10) continue;
      const double gm = grad[best - 1], g0 = grad[best], gp = grad[best + 1];
      const double denom = gm - 2 * g0 + gp;
      const double offset = std::abs(denom) > 1e-12 ? 0.5 * (gm - gp) / denom : 0;
      points.push_back(base + ((best - m) + offset) * step * normal);
    }
    if (points.size() < 4) return;
    cv::Vec4f line;
    std::vector<cv::Point2f> pf(points.begin(), points.end());
    cv::fitLine(pf, line, cv::DIST_HUBER, 0, 0.01, 0.01);
    const double a = -line[1], b = line[0];
    lines[s] = cv::Vec3d(a, b, -(a * line[2] + b * line[3]));
  }
  std::array<cv::Point2d, 4> out;
  for (int k = 0; k < 4; ++k) {
    const cv::Vec3d& l1 = lines[(k + 3) % 4];
    const cv::Vec3d& l2 = lines[k];
    const cv::Vec3d x = l1.cross(l2);
    if (std::abs(x[2]) < 1e-12) return;
    out[k] = cv::Point2d(x[0] / x[2], x[1] / x[2]);
    if (cv::norm(out[k] - in[k]) > max_shift_px) return;
  }
  *corners = out;
}

}  // namespace

absl::StatusOr<cv::Ptr<cv::aruco::Dictionary>> MarkerDictionaryByName(const std::string& name) {
  static const std::pair<const char*, cv::aruco::PREDEFINED_DICTIONARY_NAME> kNames[] = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
      {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
      {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
      {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
      {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
      {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
      {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
      {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
      {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
      {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
  };
  for (const auto& [known, value] : kNames) {
    if (name == known) return cv::aruco::getPredefinedDictionary(value);
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown marker dictionary '", name, "'"));
}

absl::Status MarkerDetectorOptions::Validate() const {
  if (!MarkerDictionaryByName(dictionary).ok()) {
    return absl::InvalidArgumentError(absl::StrCat("unknown marker dictionary '", dictionary, "'"));
  }
  for (const auto& [id, size] : size_m_by_id) {
    if (!(size > 0) || !std::isfinite(size)) {
      return absl::InvalidArgumentError(absl::StrCat("marker ", id, ": size must be > 0"));
    }
  }
  if (!std::isfinite(default_size_m)) return absl::InvalidArgumentError("default_size_m not finite");
  if (!(min_sigma_px > 0)) return absl::InvalidArgumentError("min_sigma_px must be > 0");
  if (!(max_reprojection_px > 0)) return absl::InvalidArgumentError("max_reprojection_px must be > 0");
  if (threshold_window_min_px < 3 || threshold_window_max_px < threshold_window_min_px ||
      threshold_window_step_px < 1) {
    return absl::InvalidArgumentError("threshold windows: need 3 <= min <= max and step >= 1");
  }
  if (tracking_window_px < 3 || !(tracking_margin_px >= 0)) {
    return absl::InvalidArgumentError("tracking_window_px must be >= 3, tracking_margin_px >= 0");
  }
  if (use_aruco3 && aruco3_canonical_side_px < 4) {
    return absl::InvalidArgumentError("aruco3_canonical_side_px must be >= 4");
  }
  if (subpixel_window_px < 1) return absl::InvalidArgumentError("subpixel_window_px must be >= 1");
  if (!(min_side_px >= 0)) return absl::InvalidArgumentError("min_side_px must be >= 0");
  return absl::OkStatus();
}

std::array<Eigen::Vector3d, 4> MarkerCornersInMarker(double size_m) {
  const double h = size_m / 2;
  return {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0),
          Eigen::Vector3d(-h, -h, 0)};
}

Eigen::Matrix<double, 6, 6> MarkerPoseCovariance(const Rigid3d& cam_from_marker, double size_m,
                                                 const CameraModel& camera, double sigma_px) {
  const Eigen::Matrix3d rotation = cam_from_marker.rotation.toRotationMatrix();
  Eigen::Matrix<double, 8, 6> jacobian;
  const double step_t = 1e-6 * std::max(1.0, cam_from_marker.translation.norm());
  const double step_w = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Eigen::Vector3d dt = Eigen::Vector3d::Zero(), dw = Eigen::Vector3d::Zero();
    const double step = k < 3 ? step_t : step_w;
    (k < 3 ? dt : dw)[k % 3] = step;
    const auto plus = ProjectCorners(SkewExp(dw) * rotation, cam_from_marker.translation + dt,
                                     size_m, camera);
    const auto minus = ProjectCorners(SkewExp(-dw) * rotation, cam_from_marker.translation - dt,
                                      size_m, camera);
    for (int i = 0; i < 4; ++i) {
      jacobian(2 * i, k) = (plus[i].x - minus[i].x) / (2 * step);
      jacobian(2 * i + 1, k) = (plus[i].y - minus[i].y) / (2 * step);
    }
  }
  const Eigen::Matrix<double, 6, 6> information = jacobian.transpose() * jacobian;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(information);
  if (eigen.info() != Eigen::Success || eigen.eigenvalues().minCoeff() <= 1e-12) {
    return Eigen::Matrix<double, 6, 6>::Identity() * 1e6;
  }
  return sigma_px * sigma_px * information.inverse();
}

absl::StatusOr<MarkerPose> EstimateMarkerPose(const std::array<cv::Point2d, 4>& corners_px,
                                              double size_m, const CameraModel& camera,
                                              double min_sigma_px) {
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  if (!(size_m > 0) || !std::isfinite(size_m)) {
    return absl::InvalidArgumentError("marker size must be > 0");
  }
  for (const cv::Point2d& c : corners_px) {
    if (!std::isfinite(c.x) || !std::isfinite(c.y)) {
      return absl::InvalidArgumentError("marker corner not finite");
    }
  }
  const std::vector<cv::Point3d> object = ObjectPoints(size_m);
  const std::vector<cv::Point2d> image(corners_px.begin(), corners_px.end());
  MarkerPose pose;
  try {
    std::vector<cv::Mat> rvecs, tvecs;
    cv::Mat errors;
    const int solutions = cv::solvePnPGeneric(object, image, camera.K, camera.dist, rvecs, tvecs,
                                              false, cv::SOLVEPNP_IPPE_SQUARE, cv::noArray(),
                                              cv::noArray(), errors);
    if (solutions < 1) return absl::FailedPreconditionError("IPPE square found no pose");
    // Refine each solution with LM, keep the best, remember the other's RMS (ambiguity).
    std::vector<std::pair<double, Rigid3d>> refined;
    for (int i = 0; i < solutions; ++i) {
      cv::Mat rvec = rvecs[i].clone(), tvec = tvecs[i].clone();
      rvec.convertTo(rvec, CV_64F);
      tvec.convertTo(tvec, CV_64F);
      cv::solvePnPRefineLM(object, image, camera.K, camera.dist, rvec, tvec);
      const Rigid3d candidate = FromCv(rvec, tvec);
      const double rms = CornerRms(ProjectCorners(candidate.rotation.toRotationMatrix(),
                                                  candidate.translation, size_m, camera),
                                   corners_px);
      refined.emplace_back(rms, candidate);
    }
    std::sort(refined.begin(), refined.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    pose.cam_from_marker = refined[0].second;
    pose.rms_px = refined[0].first;
    pose.alternative_rms_px = refined.size() > 1 ? refined[1].first : 0;
  } catch (const cv::Exception& e) {
    return absl::FailedPreconditionError(absl::StrCat("marker PnP failed: ", e.what()));
  }
  if (!pose.cam_from_marker.translation.allFinite() || pose.cam_from_marker.translation.z() <= 0) {
    return absl::FailedPreconditionError("marker pose behind the camera or not finite");
  }
  // Marker normal must face the camera (z out of the marker towards the viewer).
  const Eigen::Vector3d normal_in_cam = pose.cam_from_marker.rotation * Eigen::Vector3d::UnitZ();
  if (normal_in_cam.dot(pose.cam_from_marker.translation) > 0) {
    return absl::FailedPreconditionError("marker seen from behind");
  }
  // 8 residuals, 6 parameters: sigma^2 = SSR / 2, floored.
  const double residual_sigma = std::sqrt(4 * pose.rms_px * pose.rms_px / 2.0);
  pose.sigma_px = std::max(min_sigma_px, residual_sigma);
  pose.covariance = MarkerPoseCovariance(pose.cam_from_marker, size_m, camera, pose.sigma_px);
  return pose;
}

absl::StatusOr<MarkerDetector> MarkerDetector::Create(const MarkerDetectorOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  MarkerDetector detector;
  detector.options_ = options;
  auto dictionary = MarkerDictionaryByName(options.dictionary);
  if (!dictionary.ok()) return dictionary.status();
  detector.dictionary_ = *dictionary;
  detector.parameters_ = cv::aruco::DetectorParameters::create();
  detector.parameters_->cornerRefinementMethod =
      options.subpixel_refinement ? cv::aruco::CORNER_REFINE_SUBPIX : cv::aruco::CORNER_REFINE_NONE;
  detector.parameters_->cornerRefinementWinSize = options.subpixel_window_px;
  detector.parameters_->adaptiveThreshWinSizeMin = options.threshold_window_min_px;
  detector.parameters_->adaptiveThreshWinSizeMax = options.threshold_window_max_px;
  detector.parameters_->adaptiveThreshWinSizeStep = options.threshold_window_step_px;
  return detector;
}

absl::StatusOr<std::vector<MarkerDetection>> MarkerDetector::Detect(
    const cv::Mat& image, const CameraModel& camera) const {
  return DetectTracked(image, camera, nullptr, /*full_search=*/true);
}

absl::StatusOr<std::vector<MarkerDetection>> MarkerDetector::DetectTracked(
    const cv::Mat& image, const CameraModel& camera, const std::vector<MarkerDetection>* previous,
    bool full_search) const {
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  if (image.empty()) return absl::InvalidArgumentError("empty image");
  if (image.cols != camera.width || image.rows != camera.height) {
    return absl::InvalidArgumentError(absl::StrCat("image is ", image.cols, "x", image.rows,
                                                   ", camera is ", camera.width, "x",
                                                   camera.height));
  }
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    return absl::InvalidArgumentError("image must be 8-bit grey or BGR");
  }
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::Mat grey = image;
  try {
    if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    const double max_dim = std::max(grey.cols, grey.rows);
    // Per image size (the rates are relative to it); a copy keeps Detect thread-safe.
    auto parameters_for = [&](double image_max_dim, bool all_windows) {
      auto p = cv::makePtr<cv::aruco::DetectorParameters>(*parameters_);
      if (options_.prune_small_contours) {
        p->minMarkerPerimeterRate = std::max(p->minMarkerPerimeterRate, 4 * options_.min_side_px / image_max_dim);
      }
      if (!all_windows) {
        p->adaptiveThreshWinSizeMin = p->adaptiveThreshWinSizeMax = options_.tracking_window_px;
      }
      if (options_.use_aruco3) {
        p->useAruco3Detection = true;
        p->minSideLengthCanonicalImg = options_.aruco3_canonical_side_px;
        p->minMarkerLengthRatioOriginalImg = static_cast<float>(
            std::max(0.0, options_.min_side_px - options_.aruco3_canonical_side_px) / image_max_dim);
      }
      return p;
    };
    cv::aruco::detectMarkers(grey, dictionary_, corners, ids, parameters_for(max_dim, full_search));
    // Tracking: markers of the previous keyframe not found by the one-pass search are searched
    // with every threshold window in a region around their previous corners.
    if (!full_search && previous != nullptr) {
      for (const MarkerDetection& p : *previous) {
        if (std::find(ids.begin(), ids.end(), p.marker_id) != ids.end()) continue;
        double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
        for (const cv::Point2d& q : p.corners_px) {
          x0 = std::min(x0, q.x), y0 = std::min(y0, q.y), x1 = std::max(x1, q.x), y1 = std::max(y1, q.y);
        }
        const double margin = std::max(options_.tracking_margin_px, 0.5 * std::max(x1 - x0, y1 - y0));
        const cv::Rect roi = cv::Rect(cv::Point(static_cast<int>(x0 - margin), static_cast<int>(y0 - margin)),
                                      cv::Point(static_cast<int>(x1 + margin) + 1, static_cast<int>(y1 + margin) + 1)) &
                             cv::Rect(0, 0, grey.cols, grey.rows);
        if (roi.width < 16 || roi.height < 16) continue;
        std::vector<std::vector<cv::Point2f>> roi_corners;
        std::vector<int> roi_ids;
        // Rates relative to the full image, so the same pixel sizes pass.
        auto p_roi = parameters_for(max_dim, true);
        const double roi_max = std::max(roi.width, roi.height);
        p_roi->minMarkerPerimeterRate *= max_dim / roi_max;
        p_roi->maxMarkerPerimeterRate *= max_dim / roi_max;
        cv::aruco::detectMarkers(grey(roi), dictionary_, roi_corners, roi_ids, p_roi);
        for (size_t i = 0; i < roi_ids.size(); ++i) {
          if (std::find(ids.begin(), ids.end(), roi_ids[i]) != ids.end()) continue;
          for (cv::Point2f& q : roi_corners[i]) q += cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
          ids.push_back(roi_ids[i]);
          corners.push_back(roi_corners[i]);
        }
      }
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("marker detection failed: ", e.what()));
  }
  std::vector<MarkerDetection> out;
  for (size_t i = 0; i < ids.size(); ++i) {
    if (corners[i].size() != 4) continue;
    MarkerDetection detection;
    detection.marker_id = ids[i];
    double min_side = 1e30;
    for (int k = 0; k < 4; ++k) {
      detection.corners_px[k] = cv::Point2d(corners[i][k].x, corners[i][k].y);
      const cv::Point2f d = corners[i][(k + 1) % 4] - corners[i][k];
      min_side = std::min(min_side, std::hypot(double{d.x}, double{d.y}));
    }
    if (min_side < options_.min_side_px) continue;
    if (options_.edge_refinement) {
      for (int pass = 0; pass < 2; ++pass) {
        RefineCornersByEdges(grey, dictionary_->markerSize + 2, 3.0, &detection.corners_px);
      }
    }
    const auto size_it = options_.size_m_by_id.find(ids[i]);
    detection.size_m = size_it != options_.size_m_by_id.end() ? size_it->second
                                                              : std::max(0.0, options_.default_size_m);
    if (detection.size_m > 0) {
      absl::StatusOr<MarkerPose> pose =
          EstimateMarkerPose(detection.corners_px, detection.size_m, camera, options_.min_sigma_px);
      if (pose.ok() && pose->rms_px <= options_.max_reprojection_px) {
        detection.has_pose = true;
        detection.pose = *std::move(pose);
      }
    }
    out.push_back(std::move(detection));
  }
  std::sort(out.begin(), out.end(), [](const MarkerDetection& a, const MarkerDetection& b) {
    return a.marker_id < b.marker_id;
  });
  return out;
}

absl::Status MarkerTrackerOptions::Validate() const {
  if (full_search_every < 1) return absl::InvalidArgumentError("full_search_every must be >= 1");
  return absl::OkStatus();
}

absl::StatusOr<MarkerTracker> MarkerTracker::Create(const MarkerDetector* detector,
                                                    const MarkerTrackerOptions& options) {
  if (detector == nullptr) return absl::InvalidArgumentError("no detector");
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  return MarkerTracker(detector, options);
}

absl::StatusOr<std::vector<MarkerDetection>> MarkerTracker::Detect(const cv::Mat& image,
                                                                   const CameraModel& camera) {
  const bool full = frames_since_full_ + 1 >= options_.full_search_every || first_;
  first_ = false;
  auto found = detector_->DetectTracked(image, camera, &previous_, full);
  if (!found.ok()) return found.status();
  frames_since_full_ = full ? 0 : frames_since_full_ + 1;
  previous_ = *found;
  return found;
}

absl::StatusOr<double> VoScaleFromDetection(const MarkerDetection& detection,
                                            const Rigid3d& vo_from_cam,
                                            const Eigen::Vector3d& marker_in_vo) {
  if (!detection.has_pose) return absl::InvalidArgumentError("detection has no pose");
  const double vo_range = (marker_in_vo - vo_from_cam.translation).norm();
  if (!std::isfinite(vo_range) || vo_range < 1e-12) {
    return absl::InvalidArgumentError("VO range is zero or not finite");
  }
  return detection.pose.cam_from_marker.translation.norm() / vo_range;
}

}  // namespace geoloc
