// StreetViewEngine (engine/localization/streetview/streetview_engine.h).
#include "engine/localization/streetview/streetview_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_format.h"
#include "engine/core/search_region.h"

namespace geoloc {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

}  // namespace

absl::Status StreetViewEngineOptions::Validate() const {
  if (absl::Status s = recognizer.Validate(); !s.ok()) return s;
  if (!(search_sigma_factor > 0) || !(reach_m >= 0) || max_street_views < 1 ||
      min_pose_inliers < 5 || !(pose_threshold_px > 0) || !(rotation_sigma_deg > 0) ||
      !(angle_sigma_deg > 0) || !(street_view_sigma_m >= 0) || !(along_ray_sigma_m > 0) ||
      !(nominal_distance_m > 0)) {
    return absl::InvalidArgumentError(
        "street-view engine options: sigma factor, thresholds and sigmas must be positive, "
        "min_pose_inliers >= 5");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<StreetViewEngine>> StreetViewEngine::Create(
    ReferenceStore* store, const StreetViewEngineOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (store == nullptr) return absl::InvalidArgumentError("street-view engine needs a store");
  absl::StatusOr<MapMeta> meta = store->GetMapMeta();
  if (!meta.ok()) return meta.status();
  const LocalFrame frame(
      GeodeticPoint{meta->origin_latitude_deg, meta->origin_longitude_deg, meta->origin_height_m});
  const EnuBox everything{-4e7, -4e7, 4e7, 4e7};
  absl::StatusOr<std::vector<ReferenceFootprint>> rows =
      store->QueryFootprints(everything, ReferenceKind::kStreetView, options.max_street_views);
  if (!rows.ok()) return rows.status();
  std::unique_ptr<StreetViewEngine> engine(new StreetViewEngine(store, options));
  std::vector<streetview::StreetViewEntry> entries;
  for (const ReferenceFootprint& row : *rows) {
    absl::StatusOr<StreetViewRecord> sv = store->GetStreetView(row.id);
    if (!sv.ok()) return sv.status();
    absl::StatusOr<FeatureRecord> fr =
        store->GetFeatures(ReferenceKind::kStreetView, row.id, FeatureDetectorName(FeatureDetector::kSift));
    if (absl::IsNotFound(fr.status())) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "street view %d (%s) has no SIFT features: re-import it with geoloc-map "
          "import-streetview",
          row.id, sv->name));
    }
    if (!fr.ok()) return fr.status();
    absl::StatusOr<std::vector<cv::KeyPoint>> kps = DecodeKeypoints(fr->keypoints, fr->count);
    if (!kps.ok()) return kps.status();
    absl::StatusOr<cv::Mat> desc =
        DecodeDescriptors(fr->descriptors, fr->count, fr->descriptor_bytes);
    if (!desc.ok()) return desc.status();
    View v;
    v.id = row.id;
    v.position_in_enu = frame.ToEnu({sv->latitude_deg, sv->longitude_deg, sv->height_m});
    // The stored rotation is in the ENU frame at the view; bring it into the map's ENU axes.
    const Eigen::Matrix3d map_from_local =
        frame.ThisEnuFromEnuAt({sv->latitude_deg, sv->longitude_deg, sv->height_m});
    v.enu_from_cam = Eigen::Quaterniond(
        map_from_local * Eigen::Quaterniond(sv->enu_from_cam_q[0], sv->enu_from_cam_q[1],
                                            sv->enu_from_cam_q[2], sv->enu_from_cam_q[3])
                             .normalized()
                             .toRotationMatrix());
    v.K = cv::Matx33d(sv->fx_px, 0, sv->cx_px, 0, sv->fy_px, sv->cy_px, 0, 0, 1);
    streetview::StreetViewEntry e;
    e.id = row.id;
    e.position_enu = cv::Point2d(v.position_in_enu.x(), v.position_in_enu.y());
    e.features.keypoints = std::move(*kps);
    e.features.descriptors = *desc;
    e.features.view.assign(e.features.keypoints.size(), 0);
    e.features.views = {streetview::VirtualView{}};
    entries.push_back(std::move(e));
    engine->views_.push_back(v);
  }
  absl::StatusOr<std::unique_ptr<streetview::PlaceRecognizer>> recognizer =
      streetview::PlaceRecognizer::Create(std::move(entries), options.recognizer);
  if (!recognizer.ok()) return recognizer.status();
  engine->recognizer_ = std::move(*recognizer);
  return engine;
}

absl::StatusOr<bool> StreetViewEngine::HasDataNear(const engine::KeyframeInput& input) const {
  if (views_.empty()) return false;
  if (!input.position) return options_.global_search;
  return engine::HasReferencesIn(
      store_, engine::PriorSearchBox(input, options_.search_sigma_factor, options_.reach_m),
      ReferenceKind::kStreetView);
}

absl::StatusOr<engine::EngineResult> StreetViewEngine::Localize(
    const engine::KeyframeInput& input) const {
  const auto t0 = std::chrono::steady_clock::now();
  engine::EngineResult result;
  auto done = [&](std::string reason) {
    result.reason = std::move(reason);
    result.elapsed_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return result;
  };
  if (input.image == nullptr || input.image->grey().empty()) {
    return absl::InvalidArgumentError("street-view engine: keyframe without an image");
  }
  if (absl::Status s = input.camera.Validate(); !s.ok()) return s;
  if (views_.empty()) return done("the map holds no street views");
  std::optional<streetview::PlacePrior> prior;
  if (input.position) {
    prior = streetview::PlacePrior{
        cv::Point2d(input.position->position_in_enu.x(), input.position->position_in_enu.y()),
        options_.search_sigma_factor * input.position->horizontal_sigma_m + options_.reach_m};
  } else if (!options_.global_search) {
    return done("needs a position prior (global search off)");
  }
  absl::StatusOr<streetview::PlaceRecognition> rec =
      recognizer_->Recognize(input.image->grey(), input.camera.K, prior);
  if (!rec.ok()) return rec.status();
  if (rec->searched_images == 0) return done("no street view near the prior");
  if (!rec->found) {
    return done(absl::StrFormat(
        "no street view verified (%d searched, best %d inliers < %d)", rec->searched_images,
        rec->candidates.empty() ? 0 : rec->candidates.front().inliers,
        options_.recognizer.min_inliers));
  }
  const streetview::PlaceCandidate& best = *rec->best();
  const auto it = std::lower_bound(views_.begin(), views_.end(), best.id,
                                   [](const View& v, int64_t id) { return v.id < id; });
  if (it == views_.end() || it->id != best.id) {
    return absl::InternalError("street-view engine: recognized id not loaded");
  }
  const View& view = *it;
  // Relative pose from the essential matrix, in normalised coordinates of both cameras.
  std::vector<cv::Point2d> ref_n, query_n;
  const cv::Matx33d Kq = input.camera.K;
  for (size_t i = 0; i < best.query_px.size(); ++i) {
    const cv::Point2d q = input.camera.Undistort(best.query_px[i]);
    query_n.emplace_back((q.x - Kq(0, 2)) / Kq(0, 0), (q.y - Kq(1, 2)) / Kq(1, 1));
    const cv::Point2f& r = best.reference_px[i];
    ref_n.emplace_back((r.x - view.K(0, 2)) / view.K(0, 0), (r.y - view.K(1, 2)) / view.K(1, 1));
  }
  const double threshold = options_.pose_threshold_px / Kq(0, 0);
  cv::Mat mask, R, t;
  int pose_inliers = 0;
  try {
    cv::Mat E = cv::findEssentialMat(ref_n, query_n, cv::Mat::eye(3, 3, CV_64F), cv::RANSAC,
                                     0.999, threshold, mask);
    if (E.rows == 3 && E.cols == 3) {
      pose_inliers = cv::recoverPose(E, ref_n, query_n, cv::Mat::eye(3, 3, CV_64F), R, t, mask);
    }
  } catch (const cv::Exception& e) {
    return done(absl::StrFormat("street view %d: relative pose failed (%s)", view.id, e.what()));
  }
  if (pose_inliers < options_.min_pose_inliers) {
    return done(absl::StrFormat("street view %d recognized (%d inliers) but its relative pose "
                                "has %d inliers < %d",
                                view.id, best.inliers, pose_inliers, options_.min_pose_inliers));
  }
  Eigen::Matrix3d q_from_sv;
  Eigen::Vector3d t_q;
  for (int r = 0; r < 3; ++r) {
    t_q(r) = t.at<double>(r);
    for (int c = 0; c < 3; ++c) q_from_sv(r, c) = R.at<double>(r, c);
  }
  const Eigen::Matrix3d enu_from_sv = view.enu_from_cam.toRotationMatrix();
  const Eigen::Vector3d centre_in_sv = -(q_from_sv.transpose() * t_q).normalized();
  const Eigen::Vector3d d = enu_from_sv * centre_in_sv;  // unit ray from the street view
  double distance = options_.nominal_distance_m;
  double along_sigma = options_.along_ray_sigma_m;
  if (input.position) {
    distance = std::max(1.0, d.dot(input.position->position_in_enu - view.position_in_enu));
    along_sigma = std::max(along_sigma, 3 * input.position->horizontal_sigma_m);
  }
  const double across_sigma =
      std::hypot(options_.street_view_sigma_m, distance * options_.angle_sigma_deg * kDegToRad);
  engine::FixCandidate fix;
  fix.source = ReferenceKind::kStreetView;
  fix.reference_id = view.id;
  fix.enu_from_cam.rotation = Eigen::Quaterniond(enu_from_sv * q_from_sv.transpose()).normalized();
  fix.enu_from_cam.translation = view.position_in_enu + distance * d;
  const Eigen::Matrix3d ddt = d * d.transpose();
  fix.covariance.setZero();
  fix.covariance.topLeftCorner<3, 3>() =
      along_sigma * along_sigma * ddt +
      across_sigma * across_sigma * (Eigen::Matrix3d::Identity() - ddt);
  const double rs = options_.rotation_sigma_deg * kDegToRad;
  fix.covariance.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * rs * rs;
  fix.inliers = pose_inliers;
  fix.score = std::min(1.0, pose_inliers / 100.0);
  fix.summary = absl::StrFormat(
      "street view %d: %d verified (%s), %d pose inliers, %.1f m along the ray; %d searched, "
      "%.0f + %.0f + %.0f ms",
      view.id, best.inliers, best.model, pose_inliers, distance, rec->searched_images,
      rec->extract_ms, rec->search_ms, rec->verify_ms);
  result.fixes.push_back(std::move(fix));
  return done("");
}

}  // namespace geoloc
