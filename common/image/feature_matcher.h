// Descriptor matching for registration: Lowe's ratio test plus an optional mutual
// (cross-check) test; brute force for small sets and binary descriptors, a FLANN KD-tree forest
// for large float sets. Deterministic: FLANN's tree randomness is seeded from the options.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace geoloc {

struct MatchOptions {
  double ratio = 0.8;          // keep when best < ratio * second best distance; 1 = off
  bool mutual = true;          // keep only pairs that are each other's nearest neighbour
  int flann_min_train = 3000;  // float descriptors: KD-tree from this many train rows
  int flann_trees = 4;
  int flann_checks = 64;
  uint32_t seed = 0;  // seeds the KD-tree construction

  absl::Status Validate() const;
};

// Matches each query row to a train row (queryIdx / trainIdx / distance); rows as returned by
// MatchableDescriptors (CV_32F) or binary CV_8U (Hamming). INVALID_ARGUMENT when types or
// widths differ, INTERNAL when OpenCV throws. Empty input gives no matches.
absl::StatusOr<std::vector<cv::DMatch>> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                                         const MatchOptions& options);

// Guided matching: each query row competes only for train rows whose positions lie within
// `radius` of the query's predicted position (same units as the positions, e.g. ENU metres
// from a pose prior); the ratio test runs among those candidates (a lone candidate passes) and
// the mutual check among the queries predicted within `radius` of the chosen train row. Far
// away repetitions of a pattern then never make a match ambiguous. INVALID_ARGUMENT when
// sizes or types disagree or radius <= 0.
absl::StatusOr<std::vector<cv::DMatch>> MatchDescriptorsGuided(
    const cv::Mat& query, const std::vector<cv::Point2f>& query_xy, const cv::Mat& train,
    const std::vector<cv::Point2f>& train_xy, double radius, const MatchOptions& options);

struct TranslationVote {
  cv::Point2f offset;       // train position - query prediction at the histogram peak
  int votes = 0;            // at the peak (3 x 3 cells)
  int runner_up_votes = 0;  // best peak at least 3 cells away
};

// Estimates the common offset between predicted query positions and train positions by
// histogram voting: each query's `k` nearest train descriptors (FLANN / brute force) within
// `radius` of its prediction vote for their offset in cells of `cell` (seed 000-style voting).
// For priors too coarse for guided matching: recentre the predictions, then match guided.
absl::StatusOr<TranslationVote> VoteTranslation(const cv::Mat& query,
                                                const std::vector<cv::Point2f>& query_xy,
                                                const cv::Mat& train,
                                                const std::vector<cv::Point2f>& train_xy,
                                                double radius, int k, double cell,
                                                const MatchOptions& options);

}  // namespace geoloc
