// Seed 000 Table 1: place recognition of a (low-flying aerial) query image in a database of
// geotagged street-level images.
//   1. database: ASIFT-style features of every street view (virtual_views.h), RootSIFT, one
//      FLANN KD-forest over all descriptors (global mode) or one per geographic cell, built on
//      first use, when the query has a position prior (prior mode);
//   2-3. query: features of the query and its virtual views, k approximate nearest neighbours
//      of each in the database;
//   4. 2-D histogram voting over (database image, query virtual view): a query feature votes
//      once for each distinct database image among its k neighbours (distance within
//      vote_ratio of the k-th neighbour's); an image's score is its best view bin (the
//      features agreeing on one angular change); the top-c images are the candidates;
//   5. fine matching per candidate (ratio + mutual), geometric verification by USAC on the
//      fundamental matrix (plus the epipolar check) and on a homography (planar facades);
//   6. the best match is the candidate with most verified inliers (>= min_inliers).
// Deterministic: FLANN and USAC are seeded from the options.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/flann.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/feature_matcher.h"
#include "engine/localization/streetview/virtual_views.h"

namespace geoloc::streetview {

// One database image: its features (keypoints in its own pixels) and where it was taken.
struct StreetViewEntry {
  int64_t id = 0;
  cv::Point2d position_enu;  // camera centre east / north, metres
  ViewFeatures features;
};

// Where the query is believed to be: database images farther than radius_m are not searched.
struct PlacePrior {
  cv::Point2d centre_enu;
  double radius_m = 50;
};

struct PlaceRecognizerOptions {
  VirtualViewOptions query_views;  // the query's virtual views (seed 000: 0, +-40 deg)
  bool root_sift = true;
  int flann_trees = 4;
  int flann_checks = 64;
  int knn = 5;              // neighbours per query feature in the voting search
  double vote_ratio = 0.9;  // a neighbour votes when its distance <= vote_ratio * k-th's
  int candidates = 5;       // c: verified candidates from the histogram
  // Per candidate: ANN (each database image's own KD-forest, built on first use and kept) with
  // the ratio test; `mutual` keeps one match per database keypoint (the best), which also
  // merges a point found in several virtual views. flann_min_train / seed as the matcher's.
  MatchOptions fine_match;
  int usac_method = cv::USAC_MAGSAC;
  double verify_threshold_px = 3.0;  // USAC threshold and the epipolar check (Sampson, px)
  double confidence = 0.999;
  int max_iterations = 2000;
  int min_inliers = 20;  // a candidate with fewer verified inliers is no match
  // Prior mode: cells of cell_size_m, each index holding the images within cell_margin_m of
  // its cell; a prior with radius <= cell_margin_m searches one cell's index, else the
  // global one (with the radius still pruning votes).
  double cell_size_m = 200;
  double cell_margin_m = 150;
  uint32_t seed = 0;

  PlaceRecognizerOptions() { fine_match.flann_min_train = 500; }
  absl::Status Validate() const;
};

struct PlaceCandidate {
  int64_t id = 0;
  int votes = 0;       // peak bin of the histogram
  int peak_view = 0;   // the query view of that bin
  int matches = 0;     // fine matches before verification
  int inliers = 0;     // verified
  std::string model;   // "F" or "H": the model that verified it ("" when none did)
  std::vector<cv::Point2f> query_px, reference_px;  // the verified correspondences
};

struct PlaceRecognition {
  std::vector<PlaceCandidate> candidates;  // the top-c, by inliers then votes (best first)
  bool found = false;                      // candidates[0] has >= min_inliers
  int query_features = 0;
  int searched_images = 0;  // images eligible (inside the prior, not excluded)
  double extract_ms = 0, search_ms = 0, verify_ms = 0;
  const PlaceCandidate* best() const { return found ? &candidates.front() : nullptr; }
};

class PlaceRecognizer {
 public:
  // INVALID_ARGUMENT for bad options, duplicate ids or an entry with descriptors that are not
  // SIFT's 128 bytes. The global index is built here.
  static absl::StatusOr<std::unique_ptr<PlaceRecognizer>> Create(
      std::vector<StreetViewEntry> entries, const PlaceRecognizerOptions& options);

  // Full pipeline on an 8-bit grey query (K: its intrinsics, see ExtractViewFeatures).
  // `exclude_id` (when non-zero) is never voted for. Thread-safe.
  absl::StatusOr<PlaceRecognition> Recognize(const cv::Mat& grey, const cv::Matx33d& K,
                                             const std::optional<PlacePrior>& prior,
                                             int64_t exclude_id = 0) const;
  // Steps 3-6 on query features already extracted (with any views).
  absl::StatusOr<PlaceRecognition> RecognizeFeatures(const ViewFeatures& query,
                                                     const std::optional<PlacePrior>& prior,
                                                     int64_t exclude_id = 0) const;

  size_t size() const { return entries_.size(); }
  const StreetViewEntry& entry(size_t i) const { return entries_[i]; }
  const PlaceRecognizerOptions& options() const { return options_; }

 private:
  struct Index {
    std::vector<int> images;  // entry indices covered
    cv::Mat descriptors;      // CV_32F rows of those images
    std::vector<int> owner;   // entry index per row
    std::unique_ptr<cv::flann::Index> flann;
  };
  PlaceRecognizer(std::vector<StreetViewEntry> entries, const PlaceRecognizerOptions& options);
  std::shared_ptr<const Index> BuildIndex(const std::vector<int>& images) const;
  std::shared_ptr<const Index> IndexFor(const std::optional<PlacePrior>& prior) const;
  std::shared_ptr<cv::flann::Index> EntryIndex(int entry) const;
  absl::StatusOr<std::vector<cv::DMatch>> FineMatch(const cv::Mat& query, int entry) const;

  std::vector<StreetViewEntry> entries_;
  std::vector<cv::Mat> matchable_;  // RootSIFT rows per entry
  PlaceRecognizerOptions options_;
  std::shared_ptr<const Index> global_;
  mutable std::mutex entry_mutex_;
  mutable std::vector<std::shared_ptr<cv::flann::Index>> entry_index_;
  mutable std::mutex cells_mutex_;
  mutable std::map<std::pair<int64_t, int64_t>, std::shared_ptr<const Index>> cells_;
};

// Verification of one pair of images' correspondences (step 5): USAC fundamental matrix with
// the epipolar (Sampson) check and USAC homography; the model with more inliers wins (ties to
// H). Fewer than 8 correspondences verify nothing.
struct Verification {
  std::string model;
  std::vector<int> inliers;  // indices into the correspondences
};
Verification VerifyCorrespondences(const std::vector<cv::Point2f>& a,
                                   const std::vector<cv::Point2f>& b,
                                   const PlaceRecognizerOptions& options);

}  // namespace geoloc::streetview
