// StreetViewEngine (engine/localization/streetview/streetview_engine.h).
#include "engine/localization/streetview/streetview_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "engine/core/search_region.h"

namespace geoloc {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// A street-view fix: the camera `distance` along the unit ray `d` from the street view at
// `origin_in_enu`, with `along_sigma` / `across_sigma` along and across the ray and an isotropic
// rotation sigma.
engine::FixCandidate RayFix(int64_t view_id, const Eigen::Vector3d& origin_in_enu,
                            const Eigen::Vector3d& d, double distance, double along_sigma,
                            double across_sigma, const Eigen::Quaterniond& enu_from_cam,
                            double rotation_sigma_rad) {
  engine::FixCandidate fix;
  fix.source = ReferenceKind::kStreetView;
  fix.reference_id = view_id;
  fix.enu_from_cam.rotation = enu_from_cam.normalized();
  fix.enu_from_cam.translation = origin_in_enu + distance * d;
  const Eigen::Matrix3d ddt = d * d.transpose();
  fix.covariance.setZero();
  fix.covariance.topLeftCorner<3, 3>() =
      along_sigma * along_sigma * ddt +
      across_sigma * across_sigma * (Eigen::Matrix3d::Identity() - ddt);
  fix.covariance.bottomRightCorner<3, 3>() =
      Eigen::Matrix3d::Identity() * rotation_sigma_rad * rotation_sigma_rad;
  return fix;
}

}  // namespace

absl::Status StreetViewEngineOptions::Validate() const {
  if (absl::Status s = recognizer.Validate(); !s.ok()) return s;
  if (absl::Status s = pnp.Validate(); !s.ok()) return s;
  if (!(search_sigma_factor > 0) || !(reach_m >= 0) || max_street_views < 1 ||
      min_pose_inliers < 5 || !(pose_threshold_px > 0) || !(rotation_sigma_deg > 0) ||
      !(angle_sigma_deg > 0) || !(street_view_sigma_m >= 0) || !(along_ray_sigma_m > 0) ||
      !(nominal_distance_m > 0) || min_map_points < 4 || !(pnp_angle_sigma_deg > 0) ||
      !(pnp_rotation_sigma_deg > 0) || !(scale_sigma_fraction > 0)) {
    return absl::InvalidArgumentError(
        "street-view engine options: sigma factor, thresholds and sigmas must be positive, "
        "min_pose_inliers >= 5");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<int64_t>> StoreStreetViewSource::IdsIn(
    const streetview::PlaceBox& box) {
  // A footprint holds its camera centre: every view inside the box is among these.
  const EnuBox b{box.min_east_m, box.min_north_m, box.max_east_m, box.max_north_m};
  absl::StatusOr<std::vector<ReferenceFootprint>> rows =
      store_->QueryFootprints(b, ReferenceKind::kStreetView, limit_);
  if (!rows.ok()) return rows.status();
  std::vector<int64_t> ids;
  ids.reserve(rows->size());
  for (const ReferenceFootprint& row : *rows) ids.push_back(row.id);
  return ids;
}

absl::StatusOr<streetview::StreetViewEntry> StoreStreetViewSource::Load(int64_t id) {
  absl::StatusOr<StreetViewRecord> sv = store_->GetStreetView(id);
  if (!sv.ok()) return sv.status();
  absl::StatusOr<FeatureRecord> fr = store_->GetFeatures(
      ReferenceKind::kStreetView, id, FeatureDetectorName(FeatureDetector::kSift));
  if (absl::IsNotFound(fr.status())) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "street view %d (%s) has no SIFT features: re-import it with geoloc-map "
        "import-streetview",
        id, sv->name));
  }
  if (!fr.ok()) return fr.status();
  absl::StatusOr<std::vector<cv::KeyPoint>> kps = DecodeKeypoints(fr->keypoints, fr->count);
  if (!kps.ok()) return kps.status();
  absl::StatusOr<cv::Mat> desc = DecodeDescriptors(fr->descriptors, fr->count, fr->descriptor_bytes);
  if (!desc.ok()) return desc.status();
  const Eigen::Vector3d p = frame_.ToEnu({sv->latitude_deg, sv->longitude_deg, sv->height_m});
  streetview::StreetViewEntry e;
  e.id = id;
  e.position_enu = cv::Point2d(p.x(), p.y());
  e.features.keypoints = std::move(*kps);
  e.features.descriptors = *desc;
  e.features.view.assign(e.features.keypoints.size(), 0);
  e.features.views = {streetview::VirtualView{}};
  return e;
}

absl::StatusOr<std::unique_ptr<StreetViewEngine>> StreetViewEngine::Create(
    ReferenceStore* store, const StreetViewEngineOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (store == nullptr) return absl::InvalidArgumentError("street-view engine needs a store");
  absl::StatusOr<MapMeta> meta = store->GetMapMeta();
  if (!meta.ok()) return meta.status();
  const LocalFrame frame(
      GeodeticPoint{meta->origin_latitude_deg, meta->origin_longitude_deg, meta->origin_height_m});
  std::unique_ptr<StreetViewEngine> engine(new StreetViewEngine(store, options, frame));
  absl::StatusOr<std::unique_ptr<streetview::PlaceRecognizer>> recognizer =
      streetview::PlaceRecognizer::CreateFromSource(&engine->source_, options.recognizer);
  if (!recognizer.ok()) return recognizer.status();
  engine->recognizer_ = std::move(*recognizer);
  return engine;
}

absl::StatusOr<bool> StreetViewEngine::HasDataNear(const engine::KeyframeInput& input) const {
  if (!input.position) {
    if (!options_.global_search) return false;
    return engine::HasReferencesIn(store_, EnuBox{-4e7, -4e7, 4e7, 4e7},
                                   ReferenceKind::kStreetView);
  }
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
  std::optional<streetview::PlacePrior> prior;
  if (input.position) {
    prior = streetview::PlacePrior{
        cv::Point2d(input.position->position_in_enu.x(), input.position->position_in_enu.y()),
        options_.search_sigma_factor * input.position->horizontal_sigma_m + options_.reach_m};
  } else if (!options_.global_search) {
    return done("needs a position prior (global search off)");
  }
  std::optional<cv::Matx33d> enu_from_cam;
  if (input.attitude) {
    const Eigen::Matrix3d R = input.attitude->enu_from_cam.normalized().toRotationMatrix();
    cv::Matx33d m;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) m(r, c) = R(r, c);
    }
    enu_from_cam = m;
  }
  // The tilt-0 view's SIFT through the keyframe's shared cache (computed once per keyframe
  // for every engine asking with the same options).
  FeatureOptions zero_options = options_.recognizer.query_views.features;
  zero_options.max_features = options_.recognizer.query_views.max_features_per_view;
  absl::StatusOr<std::shared_ptr<const Features>> zero = input.image->GetFeatures(zero_options);
  if (!zero.ok()) return zero.status();
  absl::StatusOr<streetview::PlaceRecognition> rec = recognizer_->Recognize(
      input.image->grey(), input.camera.K, prior, 0, enu_from_cam, zero->get());
  if (!rec.ok()) {
    // Too many street views for a search without a prior: no fix, not an error.
    if (!prior && absl::IsFailedPrecondition(rec.status())) {
      return done(std::string(rec.status().message()));
    }
    return rec.status();
  }
  if (rec->searched_images == 0) return done("no street view near the prior");
  if (!rec->found) {
    return done(absl::StrFormat(
        "no street view verified (%d searched, best %d inliers < %d)", rec->searched_images,
        rec->candidates.empty() ? 0 : rec->candidates.front().inliers,
        options_.recognizer.min_inliers));
  }
  const streetview::PlaceCandidate& best = *rec->best();
  absl::StatusOr<StreetViewRecord> sv = store_->GetStreetView(best.id);
  if (!sv.ok()) return sv.status();
  struct {
    int64_t id;
    Eigen::Vector3d position_in_enu;
    Eigen::Quaterniond enu_from_cam;
    cv::Matx33d K;
  } view;
  view.id = best.id;
  view.position_in_enu = frame_.ToEnu({sv->latitude_deg, sv->longitude_deg, sv->height_m});
  // The stored rotation is in the ENU frame at the view; bring it into the map's ENU axes.
  const Eigen::Matrix3d map_from_local =
      frame_.ThisEnuFromEnuAt({sv->latitude_deg, sv->longitude_deg, sv->height_m});
  view.enu_from_cam = Eigen::Quaterniond(
      map_from_local * Eigen::Quaterniond(sv->enu_from_cam_q[0], sv->enu_from_cam_q[1],
                                          sv->enu_from_cam_q[2], sv->enu_from_cam_q[3])
                           .normalized()
                           .toRotationMatrix());
  view.K = cv::Matx33d(sv->fx_px, 0, sv->cx_px, 0, sv->fy_px, sv->cy_px, 0, 0, 1);
  std::string pnp_note;
  if (options_.use_map_points && !input.map_points.empty()) {
    if (static_cast<int>(input.map_points.size()) < options_.min_map_points) {
      pnp_note = absl::StrFormat("%d map points < %d", static_cast<int>(input.map_points.size()),
                                 options_.min_map_points);
    } else {
      // Seed 000 section 4.1: the street view and the keyframe in the VO frame by PnP.
      std::vector<streetview::MapPointObservation> raw, undistorted;
      for (const engine::MapPointObservation& m : input.map_points) {
        const cv::Point2f px(static_cast<float>(m.pixel.x()), static_cast<float>(m.pixel.y()));
        raw.push_back({m.point_id, m.point_in_vo, px});
        const cv::Point2d u = input.camera.Undistort(cv::Point2d(px.x, px.y));
        undistorted.push_back(
            {m.point_id, m.point_in_vo, cv::Point2f(static_cast<float>(u.x), static_cast<float>(u.y))});
      }
      // The keyframe in VO from its own map points; the street view from the verified
      // correspondences that fall on a map point, else (sparse map points) from those with
      // map points around them (their depth interpolated).
      absl::StatusOr<streetview::StreetViewPnp> kf_in_vo =
          streetview::LocateKeyframeInVo(undistorted, input.camera.K, options_.pnp);
      if (!kf_in_vo.ok() && !absl::IsNotFound(kf_in_vo.status())) return kf_in_vo.status();
      absl::StatusOr<streetview::StreetViewPnp> sv_in_vo = kf_in_vo;
      if (kf_in_vo.ok()) {
        sv_in_vo = streetview::LocateStreetViewInVo(best.query_px, best.reference_px, raw, view.K,
                                                    options_.pnp);
        if (absl::IsNotFound(sv_in_vo.status())) {
          std::vector<cv::Point2f> query_undistorted;
          for (const cv::Point2f& q : best.query_px) {
            const cv::Point2d u = input.camera.Undistort(cv::Point2d(q.x, q.y));
            query_undistorted.emplace_back(static_cast<float>(u.x), static_cast<float>(u.y));
          }
          sv_in_vo = streetview::LocateStreetViewInVoInterpolated(
              query_undistorted, best.reference_px, undistorted, input.camera.K,
              kf_in_vo->vo_from_sv, view.K, options_.pnp);
        }
      }
      if (!sv_in_vo.ok() && !absl::IsNotFound(sv_in_vo.status())) return sv_in_vo.status();
      if (!sv_in_vo.ok() || !kf_in_vo.ok()) {
        pnp_note = std::string(kf_in_vo.ok() ? sv_in_vo.status().message()
                                             : kf_in_vo.status().message());
      } else {
        const Eigen::Matrix3d vo_from_sv = sv_in_vo->vo_from_sv.rotation.toRotationMatrix();
        const Eigen::Matrix3d vo_from_kf = kf_in_vo->vo_from_sv.rotation.toRotationMatrix();
        const Eigen::Vector3d offset_in_sv =  // keyframe centre in the street view (VO units)
            vo_from_sv.transpose() *
            (kf_in_vo->vo_from_sv.translation - sv_in_vo->vo_from_sv.translation);
        const Eigen::Matrix3d enu_from_sv = view.enu_from_cam.toRotationMatrix();
        const double vo_distance = offset_in_sv.norm();
        if (vo_distance > 0 && std::isfinite(vo_distance)) {
          const Eigen::Vector3d d = enu_from_sv * (offset_in_sv / vo_distance);
          double distance = options_.nominal_distance_m;
          double along_sigma = options_.along_ray_sigma_m;
          std::string how = "nominal";
          if (input.vo_metres_per_unit && *input.vo_metres_per_unit > 0) {
            distance = *input.vo_metres_per_unit * vo_distance;
            along_sigma = std::hypot(options_.street_view_sigma_m,
                                     distance * options_.scale_sigma_fraction);
            how = "the session's scale";
          } else if (input.position) {
            distance = std::max(1.0, d.dot(input.position->position_in_enu - view.position_in_enu));
            along_sigma = std::max(along_sigma, 3 * input.position->horizontal_sigma_m);
            how = "the prior";
          }
          const double across_sigma = std::hypot(
              options_.street_view_sigma_m, distance * options_.pnp_angle_sigma_deg * kDegToRad);
          engine::FixCandidate fix = RayFix(
              view.id, view.position_in_enu, d, distance, along_sigma, across_sigma,
              Eigen::Quaterniond(enu_from_sv * vo_from_sv.transpose() * vo_from_kf),
              options_.pnp_rotation_sigma_deg * kDegToRad);
          fix.inliers = sv_in_vo->inliers;
          fix.score = std::min(1.0, sv_in_vo->inliers / 50.0);
          fix.summary = absl::StrFormat(
              "street view %d: %d verified (%s), PnP against %d map points: %d associated, %d "
              "inliers (%.2f px), keyframe %d/%d inliers (%.2f px); %.1f m along the direction "
              "(%.3f VO units, by %s); %d searched, %d views; %.0f extract + %.0f index%s + %.0f "
              "search + %.0f verify ms",
              view.id, best.inliers, best.model, static_cast<int>(raw.size()),
              sv_in_vo->associated, sv_in_vo->inliers, sv_in_vo->rms_px, kf_in_vo->inliers,
              kf_in_vo->associated, kf_in_vo->rms_px, distance, vo_distance, how,
              rec->searched_images, rec->query_views, rec->extract_ms, rec->index_ms,
              rec->index_built ? " (built)" : "", rec->search_ms, rec->match_ms + rec->verify_ms);
          result.fixes.push_back(std::move(fix));
          return done("");
        }
        pnp_note = "street view and keyframe at the same VO position";
      }
    }
  }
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
  engine::FixCandidate fix =
      RayFix(view.id, view.position_in_enu, d, distance, along_sigma, across_sigma,
             Eigen::Quaterniond(enu_from_sv * q_from_sv.transpose()),
             options_.rotation_sigma_deg * kDegToRad);
  fix.inliers = pose_inliers;
  fix.score = std::min(1.0, pose_inliers / 100.0);
  fix.summary = absl::StrFormat(
      "street view %d: %d verified (%s), %d pose inliers, %.1f m along the ray; %d searched, "
      "%d views; %.0f extract + %.0f index%s + %.0f search + %.0f verify ms%s",
      view.id, best.inliers, best.model, pose_inliers, distance, rec->searched_images,
      rec->query_views, rec->extract_ms, rec->index_ms, rec->index_built ? " (built)" : "",
      rec->search_ms, rec->match_ms + rec->verify_ms,
      pnp_note.empty() ? "" : absl::StrCat("; no PnP: ", pnp_note).c_str());
  result.fixes.push_back(std::move(fix));
  return done("");
}

}  // namespace geoloc
