// MarkerEngine: KeyframeInput -> surveyed markers near the prior -> MarkerDetector per
// dictionary -> CameraFixFromKnownMarker -> FixCandidates.
#include "engine/localization/markers/marker_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "engine/core/search_region.h"
#include "engine/localization/markers/marker_frames.h"

namespace geoloc {

absl::Status MarkerEngineOptions::Validate() const {
  if (!(search_sigma_factor > 0) || !(visibility_m > 0) || max_markers < 1 ||
      !(survey_position_sigma_m > 0) || !(survey_rotation_sigma_deg > 0)) {
    return absl::InvalidArgumentError(
        "marker engine: search_sigma_factor, visibility_m, max_markers and the survey sigmas "
        "must be positive");
  }
  if (!(unknown_size_m >= 0) || !std::isfinite(unknown_size_m)) {
    return absl::InvalidArgumentError("marker engine: unknown_size_m must be >= 0 (0: unknown)");
  }
  return absl::OkStatus();
}

absl::StatusOr<bool> MarkerEngine::HasDataNear(const engine::KeyframeInput& input) const {
  if (!input.position && !options_.global_search) return false;
  return engine::HasReferencesIn(store_, SearchBox(input), kind());
}

absl::StatusOr<engine::EngineResult> MarkerEngine::Localize(
    const engine::KeyframeInput& input) const {
  const auto start = std::chrono::steady_clock::now();
  if (!input.image) return absl::InvalidArgumentError("marker engine: keyframe has no image");
  GEOLOC_RETURN_IF_ERROR(options_.Validate());
  engine::EngineResult result;
  auto done = [&]() -> absl::StatusOr<engine::EngineResult> {
    result.elapsed_ms = std::chrono::duration<double, std::milli>(
                            std::chrono::steady_clock::now() - start)
                            .count();
    if (result.fixes.empty() && result.reason.empty()) {
      result.reason = "no surveyed marker seen";
    }
    return result;
  };
  GEOLOC_ASSIGN_OR_RETURN(
      const std::vector<ReferenceFootprint> rows,
      engine::CandidateReferences(store_, input, ReferenceKind::kMarker, options_.search_sigma_factor,
                                  options_.visibility_m, options_.global_search, options_.max_markers,
                                  "surveyed markers", &result.reason));
  if (rows.empty()) return done();
  GEOLOC_ASSIGN_OR_RETURN(const MapMeta meta, store_->GetMapMeta());
  const LocalFrame frame(
      {meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  // The surveyed markers by dictionary and id.
  std::map<std::string, std::map<int, MarkerRecord>> by_dictionary;
  for (const ReferenceFootprint& row : rows) {
    GEOLOC_ASSIGN_OR_RETURN(MarkerRecord record, store_->GetMarker(row.id));
    by_dictionary[record.dictionary][record.marker_id] = std::move(record);
  }
  std::vector<std::pair<double, engine::FixCandidate>> fixes;
  int seen = 0;
  for (const auto& [dictionary, markers] : by_dictionary) {
    MarkerDetectorOptions detector_options = options_.detector;
    detector_options.dictionary = dictionary;
    detector_options.size_m_by_id.clear();
    for (const auto& [id, record] : markers) detector_options.size_m_by_id[id] = record.size_m;
    detector_options.default_size_m = options_.unknown_size_m;  // markers not in the map
    GEOLOC_ASSIGN_OR_RETURN(const MarkerDetector detector,
                            MarkerDetector::Create(detector_options));
    GEOLOC_ASSIGN_OR_RETURN(const std::vector<MarkerDetection> detections,
                            detector.Detect(input.image->grey(), input.camera));
    for (const MarkerDetection& detection : detections) {
      auto it = markers.find(detection.marker_id);
      engine::MarkerSighting sighting;
      sighting.dictionary = dictionary;
      sighting.marker_id = detection.marker_id;
      sighting.surveyed = it != markers.end();
      for (int c = 0; c < 4; ++c) {
        sighting.corners_px[c] = {detection.corners_px[c].x, detection.corners_px[c].y};
      }
      sighting.size_m = detection.size_m;
      sighting.has_pose = detection.has_pose;
      if (detection.has_pose) {
        sighting.cam_from_marker = detection.pose.cam_from_marker;
        sighting.covariance = detection.pose.covariance;
      }
      result.markers.push_back(std::move(sighting));
      if (it == markers.end()) continue;
      ++seen;
      if (!detection.has_pose) continue;
      GEOLOC_ASSIGN_OR_RETURN(const Rigid3d enu_from_marker, EnuFromMarker(it->second, frame));
      absl::StatusOr<CameraFix> fix = CameraFixFromKnownMarker(
          detection, enu_from_marker, options_.survey_position_sigma_m,
          options_.survey_rotation_sigma_deg * M_PI / 180);
      if (!fix.ok()) continue;
      engine::FixCandidate candidate;
      candidate.source = ReferenceKind::kMarker;
      candidate.reference_id = it->second.id;
      candidate.enu_from_cam = fix->enu_from_cam;
      candidate.covariance = fix->covariance;
      candidate.inliers = 4;
      const double sigma = std::sqrt(fix->covariance.topLeftCorner<3, 3>().trace());
      candidate.score = 1.0 / (1.0 + sigma);
      candidate.summary =
          absl::StrFormat("marker %s #%d (%.2f m): corner RMS %.2f px, position sigma %.3f m",
                          dictionary, detection.marker_id, detection.size_m,
                          detection.pose.rms_px, sigma);
      fixes.emplace_back(sigma, std::move(candidate));
    }
  }
  std::stable_sort(fixes.begin(), fixes.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (auto& f : fixes) result.fixes.push_back(std::move(f.second));
  if (result.fixes.empty() && seen > 0) {
    result.reason = absl::StrFormat("%d surveyed marker(s) seen, none with a pose", seen);
  } else if (result.fixes.empty() && !result.markers.empty()) {
    result.reason = absl::StrFormat("no surveyed marker seen (%d other marker(s))",
                                    result.markers.size());
  }
  return done();
}

}  // namespace geoloc
