// Landmark recognition (seed 003 sec. 2.1): AKAZE on the query, ratio + mutual matching against
// a candidate template, a general affine (the seed) or a homography by USAC seeded from the
// options, then the seed's false-positive guard: the query warped into the template's frame,
// cropped to its size, Canny edges of both and their normalized correlation against a
// calibrated threshold, together with an inlier-count floor and an a-contrario (NFA) test.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/feature_extractor.h"
#include "common/image/feature_matcher.h"
#include "engine/localization/landmarks/landmark_template.h"

namespace cv::flann {
class Index;
}  // namespace cv::flann

namespace geoloc {

enum class LandmarkModel { kAffine, kHomography };

struct LandmarkRecognizerOptions {
  FeatureOptions features;    // AKAZE (detector forced), query max_features
  MatchOptions match;         // ratio + mutual, Hamming
  LandmarkModel model = LandmarkModel::kAffine;
  int usac_method = 38;       // cv::USAC_MAGSAC (cv::RANSAC = 8 for plain RANSAC)
  double ransac_threshold_px = 3.0;   // query pixels
  double ransac_confidence = 0.999;
  int ransac_max_iterations = 1000;
  uint32_t rng_seed = 1;
  int min_matches = 10;
  int min_inliers = 10;
  double max_log_nfa = -2;            // accept only NFA < 10^max_log_nfa
  double min_scale = 0.2, max_scale = 5;  // query px per template px
  double max_anisotropy = 3;
  double min_coverage = 0.5;          // fraction of the template inside the query
  double edge_threshold = 0.2;        // calibrated: landmark_recognizer_test.cc
  double edge_blur_px = 1.5;          // softening of the edge maps (EdgeCorrelation)
  double edge_presmooth_px = 1.0;     // Gaussian on both images before Canny (sensor noise)
  double edge_scale = 0.5;            // edges at this scale of the template (resolution gaps)
  int shortlist = 8;                  // more candidates than this: verify the best by votes
  int vote_features = 2000;           // strongest keyframe features that vote
  int min_votes = 4;                  // shortlisted candidates with fewer votes are skipped
  // Verification in vote order stops at the first candidate recognized with at least this
  // edge correlation (> 1: verify every shortlisted candidate).
  double accept_edge_correlation = 0.5;
  // The vote's nearest neighbours: exact (popcount brute force) below index_min_rows stacked
  // template descriptors, from there FLANN's hierarchical clustering tree for binary
  // descriptors (Hamming; seeded by rng_seed), searched with index_checks leaf visits.
  int index_min_rows = 4000;
  int index_branching = 32, index_trees = 4, index_leaf_size = 100, index_checks = 64;
  LandmarkRecognizerOptions();
  absl::Status Validate() const;
};

// The query frame's features (extracted once, shared by all candidates).
struct LandmarkQuery {
  cv::Mat gray;
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

// Grey image -> features with options.features (AKAZE). INVALID_ARGUMENT for an empty image.
absl::StatusOr<LandmarkQuery> MakeLandmarkQuery(const cv::Mat& image,
                                                const LandmarkRecognizerOptions& options);

enum class LandmarkStatus {
  kRecognized = 0,
  kTooFewMatches,
  kModelFailed,
  kTooFewInliers,
  kHighNfa,
  kIllConditioned,   // scale / anisotropy / mirror / coverage out of range
  kLowEdgeCorrelation,
};
const char* LandmarkStatusName(LandmarkStatus status);

struct LandmarkMatch {
  LandmarkStatus status = LandmarkStatus::kTooFewMatches;
  std::string reason;
  int64_t landmark_id = 0;
  std::string name;
  Eigen::Matrix3d query_from_template = Eigen::Matrix3d::Identity();  // pixels, (x, y, 1)
  int matches = 0, inliers = 0;
  double log_nfa = 0;
  double edge_correlation = 0;
  double coverage = 0;
  double inlier_rms_px = 0;                     // query pixels
  std::vector<Eigen::Vector2d> template_px, query_px;  // the inlier pairs
  bool recognized() const { return status == LandmarkStatus::kRecognized; }
};

// Seed 003 eq. 1 as used here: both images pre-smoothed and resampled by options.edge_*, then
// EdgeCorrelation (auto-Canny, softened, Pearson over `valid`).
double LandmarkEdgeCorrelation(const cv::Mat& template_gray, const cv::Mat& warped_query,
                               const cv::Mat& valid, const LandmarkRecognizerOptions& options);

// Recognition of one template in the query; never an error for a wrong candidate (status).
absl::StatusOr<LandmarkMatch> RecognizeLandmark(const LandmarkQuery& query,
                                                const LandmarkTemplate& landmark,
                                                const LandmarkRecognizerOptions& options);

// All candidates' descriptors stacked, for the shortlist vote (build once per candidate set and
// reuse across keyframes: the tree is the expensive part).
struct LandmarkDescriptorIndex {
  cv::Mat descriptors;
  std::vector<int> owner;        // candidate index of each row
  int words_per_row = 0;
  cv::Mat padded;  // the rows zero-padded to 64-bit words, CV_8U (popcount Hamming, tree data)
  std::shared_ptr<cv::flann::Index> tree;  // set when rows >= options.index_min_rows
  int checks = 64;
};
// Default options: the tree from LandmarkRecognizerOptions().index_min_rows rows.
LandmarkDescriptorIndex BuildDescriptorIndex(const std::vector<LandmarkTemplate>& candidates);
LandmarkDescriptorIndex BuildDescriptorIndex(const std::vector<LandmarkTemplate>& candidates,
                                             const LandmarkRecognizerOptions& options);

// Every candidate (or, when there are more than options.shortlist, the shortlist with the most
// ratio-test votes, at least options.min_votes, in one match of the query against `index`,
// built here when null), verified in that order until one is recognized with
// options.accept_edge_correlation; the verified ones best first: recognized before refused,
// then by edge correlation.
absl::StatusOr<std::vector<LandmarkMatch>> RecognizeLandmarks(
    const LandmarkQuery& query, const std::vector<LandmarkTemplate>& candidates,
    const LandmarkRecognizerOptions& options, const LandmarkDescriptorIndex* index = nullptr);

}  // namespace geoloc
