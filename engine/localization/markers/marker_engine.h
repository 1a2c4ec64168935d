// Surveyed ArUco markers (seed 002's known markers) as an engine::Engine: the map's markers near
// the position prior (all of them without one) are detected in the keyframe with their
// dictionary and printed size, and each detection of a surveyed marker gives a camera-pose fix
// (enu_from_marker * marker_from_cam) with the detection's and the survey's covariance. Every
// marker of those dictionaries that is seen, surveyed or not, is also reported in
// EngineResult::markers (the session geolocates the unknown ones, server/session.h).
#pragma once

#include "engine/core/engine.h"
#include "engine/core/search_region.h"
#include "engine/localization/markers/marker_detector.h"

namespace geoloc {

struct MarkerEngineOptions {
  MarkerDetectorOptions detector;  // dictionary and sizes come from the map's markers
  double search_sigma_factor = 3;  // markers within this many prior sigmas ...
  double visibility_m = 60;        // ... plus this range of the prior
  bool global_search = true;       // without a position prior: every marker of the map
  int max_markers = 256;           // map markers considered per keyframe
  double survey_position_sigma_m = 0.02;   // of the surveyed marker centres
  double survey_rotation_sigma_deg = 0.6;  // of their orientation
  // Printed size assumed for markers that are not in the map (their PnP pose and depth); 0:
  // unknown, they are reported without a pose (bearing only, geolocated from rays).
  double unknown_size_m = 0;
  absl::Status Validate() const;
};

class MarkerEngine final : public engine::Engine {
 public:
  // `store` must outlive the engine.
  MarkerEngine(ReferenceStore* store, MarkerEngineOptions options)
      : store_(store), options_(std::move(options)) {}
  const char* name() const override { return "marker"; }
  ReferenceKind kind() const override { return ReferenceKind::kMarker; }
  absl::StatusOr<bool> HasDataNear(const engine::KeyframeInput& input) const override;
  // One fix per detected surveyed marker with a pose, most precise first; none (with the
  // reason) when no surveyed marker is seen. `markers` lists every detection.
  absl::StatusOr<engine::EngineResult> Localize(const engine::KeyframeInput& input) const override;

 private:
  EnuBox SearchBox(const engine::KeyframeInput& input) const {
    return engine::PriorSearchBox(input, options_.search_sigma_factor, options_.visibility_m);
  }
  ReferenceStore* store_;
  MarkerEngineOptions options_;
};

}  // namespace geoloc
