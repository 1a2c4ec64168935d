// Seed 000 Table 1: place recognition of a (low-flying aerial) query image in a database of
// geotagged street-level images.
//   1. database: ASIFT-style features of every street view (virtual_views.h), RootSIFT, one
//      FLANN KD-forest over all descriptors (global mode) or one per geographic cell when the
//      query has a position prior (prior mode); cells are built on first use from the street
//      views inside them (an in-memory list, or a StreetViewSource such as the map store's
//      footprint R*Tree) and kept in a least-recently-used cache under a memory cap;
//   2-3. query: features of the query and its virtual views (with an attitude prior, only the
//      views that can help), k approximate nearest neighbours of each in the database;
//   4. 2-D histogram voting over (database image, query virtual view): a query feature votes
//      once for each distinct database image among its k neighbours (distance within
//      vote_ratio of the k-th neighbour's); an image's score is its best view bin (the
//      features agreeing on one angular change); the top-c images are the candidates;
//   5. fine matching per candidate (ratio + mutual; by default from the k neighbours already
//      found), geometric verification by USAC on the fundamental matrix (plus the epipolar
//      check) and on a homography (planar facades), most matches first with an exact early exit;
//   6. the best match is the candidate with most verified inliers (>= min_inliers).
// Deterministic: FLANN and USAC are seeded from the options (the optional prefetch thread
// changes when a cell is built, never what it holds).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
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

// Axis-aligned box east / north in the map's ENU frame, metres.
struct PlaceBox {
  double min_east_m = 0, min_north_m = 0, max_east_m = 0, max_north_m = 0;
};

// Where a recognizer gets its street views, loaded by area when a query needs them (the
// server: the map store's footprint R*Tree, streetview_engine.cc). Must be thread-safe.
class StreetViewSource {
 public:
  virtual ~StreetViewSource() = default;
  // Ids of the street views whose camera centre may lie inside `box` (a superset is fine: the
  // loaded position decides), ascending.
  virtual absl::StatusOr<std::vector<int64_t>> IdsIn(const PlaceBox& box) = 0;
  // One street view with its SIFT features (CV_8U, 128 columns).
  virtual absl::StatusOr<StreetViewEntry> Load(int64_t id) = 0;
};

// Where the query is believed to be: database images farther than radius_m are not searched.
struct PlacePrior {
  cv::Point2d centre_enu;
  double radius_m = 50;
};

struct PlaceRecognizerOptions {
  VirtualViewOptions query_views;  // the query's virtual views (seed 000: 0, +-40 deg)
  // With the camera's attitude (Recognize's enu_from_cam): only the views that turn its optical
  // axis towards the horizon by more than attitude_margin_deg (ViewsForAttitude), plus tilt 0.
  bool views_from_attitude = true;
  double attitude_margin_deg = 5;
  bool root_sift = true;
  int flann_trees = 4;
  int flann_checks = 32;  // leaves checked per query feature in the voting search
  int knn = 5;              // neighbours per query feature in the voting search
  double vote_ratio = 0.9;  // a neighbour votes when its distance <= vote_ratio * k-th's
  // Each query feature splits one vote among the distinct images it votes for (1/n each), so a
  // generic feature (road marks, repeated detail found in many images) weighs less than one
  // that points at a single image; false: one full vote per image (seed 000's count).
  bool split_votes = false;
  int candidates = 5;       // c: verified candidates from the histogram
  // Per candidate: ANN (each database image's own KD-forest, built on first use and kept) with
  // the ratio test; `mutual` keeps one match per database keypoint (the best), which also
  // merges a point found in several virtual views. flann_min_train / seed as the matcher's.
  MatchOptions fine_match;
  // Fine matches from the voting search's k neighbours instead of a search per candidate: a
  // query feature's nearest row of the candidate among its k, ratio-tested against the
  // candidate's second among them or, when there is none, the k-th neighbour's distance (a
  // lower bound of the candidate's second: stricter than the exact test); mutual as below.
  // Saves a KD-forest search per candidate.
  bool fine_match_from_votes = true;
  // Verify the candidates in order of fine matches and stop once the best verified inlier count
  // exceeds every remaining candidate's matches (an upper bound of its inliers): the same best
  // candidate as verifying all c; candidates with fewer matches than min_inliers are not
  // verified (they cannot be a match). Unverified candidates report 0 inliers.
  bool early_exit = true;
  int usac_method = cv::USAC_MAGSAC;
  double verify_threshold_px = 3.0;  // USAC threshold and the epipolar check (Sampson, px)
  double confidence = 0.999;
  int max_iterations = 2000;
  int min_inliers = 20;  // a candidate with fewer verified inliers is no match
  // Prior mode: the images of a square cell of cell_size_m * 2^l with a margin of
  // cell_margin_m * 2^l share one index (level l: the smallest with radius <= its margin), built
  // on first use from the street views inside it, kept in a least-recently-used cache.
  double cell_size_m = 100;
  double cell_margin_m = 100;
  int max_cell_level = 6;        // a wider prior searches the global index
  // When a prior's centre comes within prefetch_m * 2^l of its cell's side, a background
  // thread builds the neighbouring cell(s) on that side, so that a flight crossing into them
  // finds them ready (results do not depend on it: the same build). 0 = off (default: the
  // thread competes with the queries for the one core of the latency goal, and keyframes more
  // than prefetch_m apart gain nothing).
  double prefetch_m = 0;
  // Memory cap of the cached indexes (descriptors, KD-forests, keypoints); the least recently
  // used are dropped first (the index in use is never dropped). The global index of
  // Create()'s in-memory database is outside the cache.
  size_t max_cache_bytes = size_t{1} << 30;
  // Source mode, no prior: the global index holds every street view of the source (about
  // 3 MB each with 3000 features, geoloc-streetview-scale --global); more than this many is
  // FAILED_PRECONDITION (a map too large to search without a prior).
  size_t max_global_views = 2000;
  uint32_t seed = 0;

  // The query's warped views at most the frame's pixel count (VirtualViewOptions allows 1.5x):
  // SIFT's time grows with the pixels, and the latency goal is per 640 x 480 keyframe.
  PlaceRecognizerOptions() {
    fine_match.flann_min_train = 500;
    query_views.max_area_ratio = 1.0;
  }
  absl::Status Validate() const;
};

struct PlaceCandidate {
  int64_t id = 0;
  int votes = 0;       // peak bin of the histogram (split_votes: its weight, rounded)
  int peak_view = 0;   // the query view of that bin
  int matches = 0;     // fine matches before verification
  int inliers = 0;     // verified
  std::string model;   // "F" or "H": the model that verified it ("" when none did)
  cv::Point2d position_enu;  // the street view's camera centre
  std::vector<cv::Point2f> query_px, reference_px;  // the verified correspondences
};

struct PlaceRecognition {
  std::vector<PlaceCandidate> candidates;  // the top-c, by inliers then votes (best first)
  bool found = false;                      // candidates[0] has >= min_inliers
  int query_features = 0;
  int query_views = 0;      // virtual views simulated (after the attitude selection)
  int searched_images = 0;  // images eligible (inside the prior, not excluded)
  int verified = 0;         // candidates that went through USAC
  bool index_built = false; // this query built (loaded) the index it searched
  double extract_ms = 0, index_ms = 0, search_ms = 0, match_ms = 0, verify_ms = 0;
  const PlaceCandidate* best() const { return found ? &candidates.front() : nullptr; }
};

struct PlaceCacheStats {
  size_t cells = 0;      // cached indexes
  size_t bytes = 0;      // their estimated memory
  size_t builds = 0;     // indexes built so far
  size_t evictions = 0;  // dropped by the memory cap
  size_t loaded_views = 0;  // street views loaded from the source so far (with repeats)
  double load_ms = 0;       // total time in the source (R*Tree + Load) for the builds
  double build_ms = 0;      // total time converting descriptors and building KD-forests
  size_t prefetched = 0;    // of the builds, those made ahead by the prefetch thread
};

class PlaceRecognizer {
 public:
  // In-memory database. INVALID_ARGUMENT for bad options, duplicate ids or an entry with
  // descriptors that are not SIFT's 128 bytes. The global index is built here.
  static absl::StatusOr<std::unique_ptr<PlaceRecognizer>> Create(
      std::vector<StreetViewEntry> entries, const PlaceRecognizerOptions& options);
  // Street views loaded from `source` by area when a query needs them (nothing is read here).
  // A view that fails to load fails the query that needed it. `source` must outlive this.
  static absl::StatusOr<std::unique_ptr<PlaceRecognizer>> CreateFromSource(
      StreetViewSource* source, const PlaceRecognizerOptions& options);

  // Full pipeline on an 8-bit grey query (K: its intrinsics, see ExtractViewFeatures).
  // `exclude_id` (when non-zero) is never voted for; `enu_from_cam` (the camera attitude, axes
  // OpenCV in ENU) selects the virtual views (views_from_attitude); `zero_view`: the tilt-0
  // features if already computed (query_views.features, max_features_per_view). Thread-safe.
  absl::StatusOr<PlaceRecognition> Recognize(
      const cv::Mat& grey, const cv::Matx33d& K, const std::optional<PlacePrior>& prior,
      int64_t exclude_id = 0, const std::optional<cv::Matx33d>& enu_from_cam = std::nullopt,
      const Features* zero_view = nullptr) const;
  // Steps 3-6 on query features already extracted (with any views).
  absl::StatusOr<PlaceRecognition> RecognizeFeatures(const ViewFeatures& query,
                                                     const std::optional<PlacePrior>& prior,
                                                     int64_t exclude_id = 0) const;

  ~PlaceRecognizer();
  const PlaceRecognizerOptions& options() const { return options_; }
  PlaceCacheStats cache_stats() const;

 private:
  struct Cell;
  using CellKey = std::tuple<int, int64_t, int64_t>;  // level (-1: global), cx, cy
  PlaceRecognizer(StreetViewSource* source, const PlaceRecognizerOptions& options)
      : source_(source), options_(options) {}
  absl::StatusOr<std::shared_ptr<const Cell>> BuildCell(const std::optional<PlaceBox>& box) const;
  absl::StatusOr<std::shared_ptr<const Cell>> CellFor(const std::optional<PlacePrior>& prior,
                                                      bool* built) const;
  int LevelFor(const std::optional<PlacePrior>& prior) const;  // -1: the global index
  PlaceBox CellBox(const CellKey& key) const;
  std::shared_ptr<const Cell> Insert(const CellKey& key, std::shared_ptr<const Cell> cell) const;
  void SchedulePrefetch(const CellKey& key, const cv::Point2d& centre) const;
  void PrefetchLoop() const;
  absl::StatusOr<std::vector<cv::DMatch>> FineMatch(const cv::Mat& query, const Cell& cell,
                                                    int entry) const;
  std::vector<cv::DMatch> MatchesFromVotes(const cv::Mat& indices, const cv::Mat& dists, int k,
                                           const Cell& cell, int view) const;

  std::unique_ptr<StreetViewSource> owned_source_;  // Create()'s in-memory database
  StreetViewSource* source_;
  PlaceRecognizerOptions options_;
  std::shared_ptr<const Cell> pinned_global_;  // Create(): built at creation, never evicted
  mutable std::mutex cells_mutex_;
  mutable std::map<CellKey, std::pair<std::shared_ptr<const Cell>, uint64_t>> cells_;  // + use
  mutable uint64_t tick_ = 0;
  mutable size_t cache_bytes_ = 0, builds_ = 0, evictions_ = 0, loaded_views_ = 0;
  mutable double load_ms_ = 0, build_ms_ = 0;
  mutable size_t prefetched_ = 0;
  // The prefetch thread (started by the first prefetch) and its queue.
  mutable std::mutex prefetch_mutex_;
  mutable std::condition_variable prefetch_wake_, prefetch_done_;
  mutable std::deque<CellKey> prefetch_queue_;
  mutable CellKey prefetch_running_{-2, 0, 0};
  mutable bool stop_ = false;
  mutable std::thread prefetch_thread_;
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
