// LandmarkEngine: KeyframeInput -> candidate templates -> RecognizeLandmarks ->
// GeoreferenceFrame (PnP) -> FixCandidate.
#include "engine/localization/landmarks/landmark_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "engine/core/search_region.h"

namespace geoloc {

absl::Status LandmarkEngineOptions::Validate() const {
  if (absl::Status s = georeference.Validate(); !s.ok()) return s;
  if (absl::Status s = recognizer.Validate(); !s.ok()) return s;
  if (!std::isfinite(max_query_oversampling)) {
    return absl::InvalidArgumentError("landmark engine: max_query_oversampling must be finite");
  }
  if (max_candidates < 1 || !(search_sigma_factor > 0) || !(footprint_radius_m > 0)) {
    return absl::InvalidArgumentError(
        "landmark engine: max_candidates >= 1, search_sigma_factor > 0 and footprint_radius_m "
        "> 0 needed");
  }
  return absl::OkStatus();
}

absl::StatusOr<bool> LandmarkEngine::HasDataNear(const engine::KeyframeInput& input) const {
  if (!input.position && !options_.global_search) return false;
  return engine::HasReferencesIn(store_, SearchBox(input), kind());
}

absl::StatusOr<std::shared_ptr<const LandmarkTemplate>> LandmarkEngine::Template(
    int64_t id) const {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = templates_.find(id);
    if (it != templates_.end()) return it->second;
  }
  GEOLOC_ASSIGN_OR_RETURN(const MapMeta meta, store_->GetMapMeta());
  const LocalFrame frame(
      {meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  GEOLOC_ASSIGN_OR_RETURN(const LandmarkRecord record, store_->GetLandmark(id));
  absl::StatusOr<FeatureRecord> stored = store_->GetFeatures(ReferenceKind::kLandmark, id, "AKAZE");
  if (!stored.ok() && !absl::IsNotFound(stored.status())) return stored.status();
  GEOLOC_ASSIGN_OR_RETURN(LandmarkTemplate made,
                          LandmarkTemplateFromRecord(record, frame, options_.recognizer.features,
                                                     stored.ok() ? &*stored : nullptr));
  auto shared = std::make_shared<const LandmarkTemplate>(std::move(made));
  std::lock_guard<std::mutex> lock(mutex_);
  return templates_.try_emplace(id, shared).first->second;
}

absl::StatusOr<engine::EngineResult> LandmarkEngine::Localize(
    const engine::KeyframeInput& input) const {
  const auto start = std::chrono::steady_clock::now();
  if (!input.image) return absl::InvalidArgumentError("landmark engine: keyframe has no image");
  GEOLOC_RETURN_IF_ERROR(options_.Validate());
  engine::EngineResult result;
  auto done = [&]() -> absl::StatusOr<engine::EngineResult> {
    result.elapsed_ms = std::chrono::duration<double, std::milli>(
                            std::chrono::steady_clock::now() - start)
                            .count();
    return result;
  };
  GEOLOC_ASSIGN_OR_RETURN(
      const std::vector<ReferenceFootprint> rows,
      engine::CandidateReferences(store_, input, ReferenceKind::kLandmark, options_.search_sigma_factor,
                                  options_.footprint_radius_m, options_.global_search, options_.max_candidates,
                                  "landmark templates", &result.reason));
  if (rows.empty()) return done();
  std::vector<LandmarkTemplate> candidates;
  candidates.reserve(rows.size());
  for (const ReferenceFootprint& row : rows) {
    GEOLOC_ASSIGN_OR_RETURN(std::shared_ptr<const LandmarkTemplate> t, Template(row.id));
    candidates.push_back(*t);  // cv::Mat members share their data
  }
  // Predicted keyframe GSD from the camera height over the candidates' ground (GCP heights).
  double query_scale = 1;
  if (options_.max_query_oversampling > 0 && input.position && input.position->height_known &&
      input.camera.K(0, 0) > 0) {
    double finest = 0, ground = 0;
    int n = 0;
    for (const LandmarkTemplate& t : candidates) {
      if (t.gsd_m > 0 && (finest == 0 || t.gsd_m < finest)) finest = t.gsd_m;
      for (const Eigen::Vector3d& g : t.gcp_enu) ground += g.z(), ++n;
    }
    const double height = input.position->position_in_enu.z() - (n > 0 ? ground / n : 0);
    const double query_gsd = height / input.camera.K(0, 0);
    if (finest > 0 && query_gsd > 0) {
      const double s = options_.max_query_oversampling * query_gsd / finest;
      if (s < 1) query_scale = std::max(s, 0.1);
    }
  }
  cv::Mat grey = input.image->grey();
  if (query_scale < 1) {
    cv::Mat small;
    cv::resize(grey, small, cv::Size(), query_scale, query_scale, cv::INTER_AREA);
    // The exact factors of the rounded size (x and y may differ by a fraction of a pixel).
    grey = small;
  }
  const double sx = static_cast<double>(grey.cols) / input.image->grey().cols;
  const double sy = static_cast<double>(grey.rows) / input.image->grey().rows;
  GEOLOC_ASSIGN_OR_RETURN(const LandmarkQuery query, MakeLandmarkQuery(grey, options_.recognizer));
  std::shared_ptr<const LandmarkDescriptorIndex> index;
  if (candidates.size() > static_cast<size_t>(options_.recognizer.shortlist)) {
    std::vector<int64_t> ids;
    for (const LandmarkTemplate& t : candidates) ids.push_back(t.id);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (ids == index_ids_) index = index_;
    }
    if (index == nullptr) {
      index = std::make_shared<const LandmarkDescriptorIndex>(
          BuildDescriptorIndex(candidates, options_.recognizer));
      std::lock_guard<std::mutex> lock(mutex_);
      index_ids_ = std::move(ids);
      index_ = index;
    }
  }
  GEOLOC_ASSIGN_OR_RETURN(std::vector<LandmarkMatch> matches,
                          RecognizeLandmarks(query, candidates, options_.recognizer, index.get()));
  if (sx != 1 || sy != 1) {  // back to the keyframe's pixels
    Eigen::Matrix3d up = Eigen::Matrix3d::Identity();
    up(0, 0) = 1 / sx;
    up(1, 1) = 1 / sy;
    for (LandmarkMatch& m : matches) {
      m.query_from_template = up * m.query_from_template;
      for (Eigen::Vector2d& q : m.query_px) q = Eigen::Vector2d(q.x() / sx, q.y() / sy);
      m.inlier_rms_px /= std::sqrt(sx * sy);
    }
  }
  std::string reason;
  for (const LandmarkMatch& match : matches) {
    if (!match.recognized()) {
      if (reason.empty()) reason = absl::StrFormat("%s: %s", match.name, match.reason);
      continue;
    }
    const LandmarkTemplate* landmark = nullptr;
    for (const LandmarkTemplate& t : candidates) {
      if (t.id == match.landmark_id) landmark = &t;
    }
    if (landmark == nullptr) continue;
    // The attitude the aircraft knows ties the tilt: over a landmark a few hundred metres
    // across seen from 450 m, flat ground otherwise trades 1 degree of tilt for 8 m.
    LandmarkGeoreferenceOptions georeference = options_.georeference;
    if (input.attitude) {
      georeference.pose.prior_enu_from_cam = input.attitude->enu_from_cam.normalized();
      georeference.pose.prior_sigma_rad = input.attitude->tilt_sigma_deg * M_PI / 180;
      georeference.pose.prior_yaw_sigma_rad =
          std::min(input.attitude->yaw_sigma_deg, 180.0) * M_PI / 180;
    }
    absl::StatusOr<FrameGeoreference> geo = GeoreferenceFrame(
        match, *landmark, input.image->grey().size(), georeference, &input.camera, nullptr);
    if (!geo.ok() || !geo->pose) {
      reason = absl::StrFormat("%s recognized but %s", match.name,
                               geo.ok() ? "PnP failed" : std::string(geo.status().message()));
      continue;
    }
    engine::FixCandidate fix;
    fix.source = ReferenceKind::kLandmark;
    fix.reference_id = match.landmark_id;
    fix.enu_from_cam = geo->pose->enu_from_cam;
    fix.covariance = geo->pose->covariance;
    // The GCP fit's own error moves every ground point together (it does not average out).
    fix.covariance(0, 0) += geo->sigma_m * geo->sigma_m;
    fix.covariance(1, 1) += geo->sigma_m * geo->sigma_m;
    fix.inliers = match.inliers;
    fix.score = std::max(0.0, match.edge_correlation);
    fix.summary = absl::StrFormat(
        "landmark %s: %d/%d inliers (log10 NFA %.0f), edge correlation %.2f, GCP sigma %.2f m",
        match.name, match.inliers, match.matches, match.log_nfa, match.edge_correlation,
        geo->sigma_m);
    result.fixes.push_back(std::move(fix));
    return done();
  }
  result.reason = reason.empty() ? std::string("no landmark recognized") : reason;
  return done();
}

}  // namespace geoloc
