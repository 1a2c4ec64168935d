// The landmark recognizer + georeferencer (seed 003) as an engine::Engine: candidate templates
// under the position prior (all of the map's without one: the seed's global search), AKAZE
// recognition with the edge-correlation guard, GCP georeferencing, and the PnP camera pose as
// the fix. Decoded templates are cached per landmark id (thread-safe).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "engine/core/engine.h"
#include "engine/core/search_region.h"
#include "engine/localization/landmarks/landmark_georeferencer.h"
#include "engine/localization/landmarks/landmark_recognizer.h"
#include "engine/localization/landmarks/landmark_template.h"

namespace geoloc {

struct LandmarkEngineOptions {
  LandmarkRecognizerOptions recognizer;
  LandmarkGeoreferenceOptions georeference;
  int max_candidates = 100;  // templates verified per keyframe (nearest the prior first)
  // Candidates within search_sigma_factor * sigma + footprint_radius_m of the prior.
  double search_sigma_factor = 3;
  double footprint_radius_m = 300;
  bool global_search = true;  // without a position prior: every template of the map
  // With a known camera height, a keyframe whose predicted ground sampling is finer than
  // max_query_oversampling x the finest candidate template's is downsampled to that before
  // recognition (AKAZE then works at comparable scales, and costs less); <= 0: never.
  double max_query_oversampling = 2;
  absl::Status Validate() const;
};

class LandmarkEngine final : public engine::Engine {
 public:
  // `store` must outlive the engine.
  LandmarkEngine(ReferenceStore* store, LandmarkEngineOptions options)
      : store_(store), options_(std::move(options)) {}
  const char* name() const override { return "landmark"; }
  ReferenceKind kind() const override { return ReferenceKind::kLandmark; }
  // One R*Tree query around the prior (any landmark at all without one, when global_search).
  absl::StatusOr<bool> HasDataNear(const engine::KeyframeInput& input) const override;
  // The best recognized candidate's PnP pose (covariance from the GCP fit and the inliers);
  // no fix, with the best refusal's reason, when none is recognized or PnP fails.
  absl::StatusOr<engine::EngineResult> Localize(const engine::KeyframeInput& input) const override;

 private:
  EnuBox SearchBox(const engine::KeyframeInput& input) const {
    return engine::PriorSearchBox(input, options_.search_sigma_factor, options_.footprint_radius_m);
  }
  absl::StatusOr<std::shared_ptr<const LandmarkTemplate>> Template(int64_t id) const;

  ReferenceStore* store_;
  LandmarkEngineOptions options_;
  mutable std::mutex mutex_;
  mutable std::map<int64_t, std::shared_ptr<const LandmarkTemplate>> templates_;
  // The shortlist vote's index of the last candidate set (ids in candidate order): a flight
  // over one area, or every keyframe of a global search, reuses it.
  mutable std::vector<int64_t> index_ids_;
  mutable std::shared_ptr<const LandmarkDescriptorIndex> index_;
};

}  // namespace geoloc
