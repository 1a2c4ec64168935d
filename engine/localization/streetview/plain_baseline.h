// The plain retrieval baseline the street-view recognizer is compared with: SIFT on the
// original image only (no virtual views), ratio + mutual matching against every database
// image, a RANSAC fundamental matrix per pair, best by inliers. Exhaustive, so its latency
// grows with the database; used by the real-data check and the benchmark.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "common/image/feature_extractor.h"
#include "common/image/feature_matcher.h"

namespace geoloc::streetview {

struct PlainBaselineOptions {
  MatchOptions match;           // ratio 0.8 + mutual
  double ransac_threshold_px = 3.0;
  double confidence = 0.999;
  int min_inliers = 15;

  absl::Status Validate() const;
};

struct PlainEntry {
  int64_t id = 0;
  Features features;  // SIFT
};

struct PlainRetrieval {
  int64_t best_id = 0;  // 0 when no pair reached min_inliers
  int best_inliers = 0;
};

// `exclude_id` (non-zero) is skipped. INVALID_ARGUMENT for non-SIFT features or bad options.
absl::StatusOr<PlainRetrieval> PlainRetrieve(const Features& query,
                                             const std::vector<PlainEntry>& database,
                                             const PlainBaselineOptions& options,
                                             int64_t exclude_id = 0);

}  // namespace geoloc::streetview
