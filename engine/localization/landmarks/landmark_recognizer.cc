// Landmark recognition (engine/localization/landmarks/landmark_recognizer.h).
#include "engine/localization/landmarks/landmark_recognizer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "engine/localization/ortho_model.h"
#include "engine/localization/registration_checks.h"

namespace geoloc {
namespace {

// Nearest and second nearest row (Hamming over 64-bit words) of `q` among `rows` rows.
void NearestTwo(const uint64_t* q, const uint64_t* w, size_t rows, int wpr, int* best,
                int* second, size_t* best_row) {
  for (size_t r = 0; r < rows; ++r, w += wpr) {
    int d = 0;
    for (int k = 0; k < wpr; ++k) d += __builtin_popcountll(q[k] ^ w[k]);
    if (d < *best) {
      *second = *best;
      *best = d;
      *best_row = r;
    } else if (d < *second) {
      *second = d;
    }
  }
}
// The same with the POPCNT instruction (chosen at run time when the CPU has it).
__attribute__((target("popcnt"))) void NearestTwoPopcnt(const uint64_t* q, const uint64_t* w,
                                                       size_t rows, int wpr, int* best,
                                                       int* second, size_t* best_row) {
  for (size_t r = 0; r < rows; ++r, w += wpr) {
    int d = 0;
    for (int k = 0; k < wpr; ++k) d += __builtin_popcountll(q[k] ^ w[k]);
    if (d < *best) {
      *second = *best;
      *best = d;
      *best_row = r;
    } else if (d < *second) {
      *second = d;
    }
  }
}

LandmarkMatch Refuse(LandmarkMatch m, LandmarkStatus status, std::string reason) {
  m.status = status;
  m.reason = std::move(reason);
  return m;
}

}  // namespace

double LandmarkEdgeCorrelation(const cv::Mat& template_gray, const cv::Mat& warped_query,
                               const cv::Mat& valid, const LandmarkRecognizerOptions& o) {
  // Never in place: the inputs share pixels with the caller's (const) template.
  cv::Mat a, b, mask = valid;
  if (o.edge_presmooth_px > 0) {
    cv::GaussianBlur(template_gray, a, cv::Size(0, 0), o.edge_presmooth_px);
    cv::GaussianBlur(warped_query, b, cv::Size(0, 0), o.edge_presmooth_px);
  } else {
    a = template_gray.clone();
    b = warped_query.clone();
  }
  if (o.edge_scale < 1) {
    cv::resize(a, a, cv::Size(), o.edge_scale, o.edge_scale, cv::INTER_AREA);
    cv::resize(b, b, a.size(), 0, 0, cv::INTER_AREA);
    cv::resize(mask, mask, a.size(), 0, 0, cv::INTER_NEAREST);
  }
  return EdgeCorrelation(a, b, mask, o.edge_blur_px);
}

LandmarkRecognizerOptions::LandmarkRecognizerOptions() {
  features.detector = FeatureDetector::kAkaze;
  features.max_features = 2000;
  features.akaze_threshold = 0.0001;  // aerial texture is low-contrast (NGI real-data check)
  match.ratio = 0.85;
  match.mutual = true;
}

absl::Status LandmarkRecognizerOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(features.Validate());
  GEOLOC_RETURN_IF_ERROR(match.Validate());
  if (usac_method != cv::RANSAC && usac_method != cv::USAC_DEFAULT &&
      usac_method != cv::USAC_MAGSAC && usac_method != cv::USAC_ACCURATE) {
    return absl::InvalidArgumentError("usac_method: RANSAC, USAC_DEFAULT, USAC_MAGSAC or "
                                      "USAC_ACCURATE");
  }
  if (!(ransac_threshold_px > 0)) return absl::InvalidArgumentError("ransac_threshold_px > 0");
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    return absl::InvalidArgumentError("ransac_confidence in (0, 1)");
  }
  if (ransac_max_iterations < 1) return absl::InvalidArgumentError("ransac_max_iterations >= 1");
  if (min_matches < 4 || min_inliers < 4) {
    return absl::InvalidArgumentError("min_matches and min_inliers must be >= 4");
  }
  if (!(min_scale > 0 && max_scale > min_scale)) {
    return absl::InvalidArgumentError("0 < min_scale < max_scale");
  }
  if (!(max_anisotropy >= 1)) return absl::InvalidArgumentError("max_anisotropy >= 1");
  if (!(min_coverage > 0 && min_coverage <= 1)) {
    return absl::InvalidArgumentError("min_coverage in (0, 1]");
  }
  if (!(edge_threshold > -1 && edge_threshold < 1)) {
    return absl::InvalidArgumentError("edge_threshold in (-1, 1)");
  }
  if (!(edge_blur_px >= 0)) return absl::InvalidArgumentError("edge_blur_px >= 0");
  if (!(edge_presmooth_px >= 0)) return absl::InvalidArgumentError("edge_presmooth_px >= 0");
  if (!(edge_scale > 0.05 && edge_scale <= 1)) {
    return absl::InvalidArgumentError("edge_scale in (0.05, 1]");
  }
  if (shortlist < 1) return absl::InvalidArgumentError("shortlist >= 1");
  if (vote_features < 1) return absl::InvalidArgumentError("vote_features >= 1");
  if (min_votes < 0) return absl::InvalidArgumentError("min_votes >= 0");
  if (!(accept_edge_correlation > -1)) {
    return absl::InvalidArgumentError("accept_edge_correlation > -1");
  }
  if (index_min_rows < 1 || index_branching < 2 || index_trees < 1 || index_leaf_size < 1 ||
      index_checks < 1) {
    return absl::InvalidArgumentError(
        "index_min_rows >= 1, index_branching >= 2, index_trees, index_leaf_size and "
        "index_checks >= 1");
  }
  return absl::OkStatus();
}

const char* LandmarkStatusName(LandmarkStatus status) {
  switch (status) {
    case LandmarkStatus::kRecognized: return "RECOGNIZED";
    case LandmarkStatus::kTooFewMatches: return "TOO_FEW_MATCHES";
    case LandmarkStatus::kModelFailed: return "MODEL_FAILED";
    case LandmarkStatus::kTooFewInliers: return "TOO_FEW_INLIERS";
    case LandmarkStatus::kHighNfa: return "HIGH_NFA";
    case LandmarkStatus::kIllConditioned: return "ILL_CONDITIONED";
    case LandmarkStatus::kLowEdgeCorrelation: return "LOW_EDGE_CORRELATION";
  }
  return "UNKNOWN";
}

absl::StatusOr<LandmarkQuery> MakeLandmarkQuery(const cv::Mat& image,
                                                const LandmarkRecognizerOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  if (image.empty()) return absl::InvalidArgumentError("empty query image");
  LandmarkQuery q;
  try {
    if (image.channels() == 1) {
      q.gray = image;
    } else {
      cv::cvtColor(image, q.gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    }
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(e.what());
  }
  FeatureOptions f = options.features;
  f.detector = FeatureDetector::kAkaze;
  GEOLOC_ASSIGN_OR_RETURN(Features features, ExtractFeatures(q.gray, f));
  q.keypoints = std::move(features.keypoints);
  q.descriptors = features.descriptors;
  return q;
}

absl::StatusOr<LandmarkMatch> RecognizeLandmark(const LandmarkQuery& query,
                                                const LandmarkTemplate& landmark,
                                                const LandmarkRecognizerOptions& o) {
  GEOLOC_RETURN_IF_ERROR(o.Validate());
  LandmarkMatch m;
  m.landmark_id = landmark.id;
  m.name = landmark.name;
  if (query.descriptors.empty() || landmark.descriptors.empty()) {
    return Refuse(m, LandmarkStatus::kTooFewMatches, "no features on one side");
  }
  GEOLOC_ASSIGN_OR_RETURN(std::vector<cv::DMatch> matches,
                          MatchDescriptors(query.descriptors, landmark.descriptors, o.match));
  m.matches = static_cast<int>(matches.size());
  if (m.matches < o.min_matches) {
    return Refuse(m, LandmarkStatus::kTooFewMatches,
                  absl::StrFormat("%d matches < %d", m.matches, o.min_matches));
  }
  std::sort(matches.begin(), matches.end(),
            [](const cv::DMatch& a, const cv::DMatch& b) { return a.distance < b.distance; });
  std::vector<cv::Point2f> tpl, qry;
  for (const cv::DMatch& d : matches) {
    tpl.push_back(landmark.keypoints[d.trainIdx].pt);
    qry.push_back(query.keypoints[d.queryIdx].pt);
  }
  const bool homography = o.model == LandmarkModel::kHomography;
  cv::Mat model;
  std::vector<uchar> mask;
  try {
    // OpenCV's robust estimators also draw from the thread's cv::theRNG(): reseed it so that the
    // answer does not depend on what ran before on this thread.
    cv::setRNGSeed(static_cast<int>(o.rng_seed));
    if (o.usac_method == cv::RANSAC) {
      model = homography ? cv::findHomography(tpl, qry, cv::RANSAC, o.ransac_threshold_px, mask,
                                              o.ransac_max_iterations, o.ransac_confidence)
                         : cv::estimateAffine2D(tpl, qry, mask, cv::RANSAC,
                                                o.ransac_threshold_px, o.ransac_max_iterations,
                                                o.ransac_confidence);
    } else {
      const cv::UsacParams params = UsacPreset(o.usac_method, o.ransac_threshold_px, o.ransac_confidence,
                                             o.ransac_max_iterations, o.rng_seed, homography);
      model = homography ? cv::findHomography(tpl, qry, mask, params)
                         : cv::estimateAffine2D(tpl, qry, mask, params);
    }
  } catch (const cv::Exception& e) {
    return Refuse(m, LandmarkStatus::kModelFailed, e.what());
  }
  if (model.empty() || mask.size() != tpl.size()) {
    return Refuse(m, LandmarkStatus::kModelFailed, "no model");
  }
  Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  for (int r = 0; r < model.rows; ++r) {
    for (int c = 0; c < 3; ++c) h(r, c) = model.at<double>(r, c);
  }
  m.query_from_template = h;
  double ssr = 0;
  for (size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    const Eigen::Vector2d t(tpl[i].x, tpl[i].y), q(qry[i].x, qry[i].y);
    m.template_px.push_back(t);
    m.query_px.push_back(q);
    ssr += ((h * t.homogeneous()).hnormalized() - q).squaredNorm();
  }
  m.inliers = static_cast<int>(m.template_px.size());
  m.inlier_rms_px = m.inliers > 0 ? std::sqrt(ssr / m.inliers) : 0;
  if (m.inliers < o.min_inliers) {
    return Refuse(m, LandmarkStatus::kTooFewInliers,
                  absl::StrFormat("%d inliers < %d", m.inliers, o.min_inliers));
  }
  const double area = static_cast<double>(query.gray.cols) * query.gray.rows;
  m.log_nfa = LogNfa(m.matches, m.inliers, homography ? 4 : 3, o.ransac_threshold_px, area);
  if (!(m.log_nfa < o.max_log_nfa)) {
    return Refuse(m, LandmarkStatus::kHighNfa,
                  absl::StrFormat("log10 NFA %.1f >= %.1f", m.log_nfa, o.max_log_nfa));
  }
  // Local linear part at the template centre: scale, mirror, anisotropy.
  const Eigen::Vector2d centre(landmark.gray.cols / 2.0, landmark.gray.rows / 2.0);
  const Eigen::Vector3d hc = h * centre.homogeneous();
  Eigen::Matrix2d jac;
  for (int r = 0; r < 2; ++r) {
    for (int k = 0; k < 2; ++k) jac(r, k) = (h(r, k) * hc(2) - hc(r) * h(2, k)) / (hc(2) * hc(2));
  }
  const double det = jac.determinant();
  Eigen::JacobiSVD<Eigen::Matrix2d> svd(jac);
  const double s0 = svd.singularValues()(0), s1 = svd.singularValues()(1);
  const double scale = std::sqrt(std::abs(det));
  if (!(det > 0) || !(scale >= o.min_scale && scale <= o.max_scale) ||
      !(s1 > 0 && s0 / s1 <= o.max_anisotropy)) {
    return Refuse(m, LandmarkStatus::kIllConditioned,
                  absl::StrFormat("scale %.3f, anisotropy %.2f, det %.3g", scale,
                                  s1 > 0 ? s0 / s1 : 1e9, det));
  }
  // Seed 003's guard: the query in the template's frame, cropped to its size.
  cv::Mat warped, valid;
  cv::Mat hq(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) hq.at<double>(r, c) = h(r, c);
  }
  try {
    const cv::Size size = landmark.gray.size();
    cv::warpPerspective(query.gray, warped, hq, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_CONSTANT, 0);
    cv::warpPerspective(cv::Mat(query.gray.size(), CV_8UC1, cv::Scalar(255)), valid, hq, size,
                        cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
    cv::erode(valid, valid, cv::Mat(), cv::Point(-1, -1), 3);
  } catch (const cv::Exception& e) {
    return Refuse(m, LandmarkStatus::kIllConditioned, e.what());
  }
  m.coverage = static_cast<double>(cv::countNonZero(valid)) / valid.total();
  if (m.coverage < o.min_coverage) {
    return Refuse(m, LandmarkStatus::kIllConditioned,
                  absl::StrFormat("template %.0f %% in view < %.0f %%", 100 * m.coverage,
                                  100 * o.min_coverage));
  }
  m.edge_correlation = LandmarkEdgeCorrelation(landmark.gray, warped, valid, o);
  if (!(m.edge_correlation >= o.edge_threshold)) {
    return Refuse(m, LandmarkStatus::kLowEdgeCorrelation,
                  absl::StrFormat("edge correlation %.3f < %.3f", m.edge_correlation,
                                  o.edge_threshold));
  }
  m.status = LandmarkStatus::kRecognized;
  m.reason = absl::StrFormat("%d inliers of %d, log10 NFA %.0f, edge correlation %.3f",
                             m.inliers, m.matches, m.log_nfa, m.edge_correlation);
  return m;
}

LandmarkDescriptorIndex BuildDescriptorIndex(const std::vector<LandmarkTemplate>& candidates) {
  return BuildDescriptorIndex(candidates, LandmarkRecognizerOptions());
}

LandmarkDescriptorIndex BuildDescriptorIndex(const std::vector<LandmarkTemplate>& candidates,
                                             const LandmarkRecognizerOptions& options) {
  LandmarkDescriptorIndex index;
  std::vector<cv::Mat> rows;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (candidates[i].descriptors.empty()) continue;
    rows.push_back(candidates[i].descriptors);
    index.owner.insert(index.owner.end(), candidates[i].descriptors.rows, static_cast<int>(i));
  }
  if (!rows.empty()) cv::vconcat(rows, index.descriptors);
  index.words_per_row = (index.descriptors.cols + 7) / 8;
  // Owned and continuous (cv::Mat copies of the index share it; the LSH tables point into it).
  index.padded = cv::Mat::zeros(index.descriptors.rows, index.words_per_row * 8, CV_8U);
  if (index.descriptors.rows > 0) {
    index.descriptors.copyTo(index.padded.colRange(0, index.descriptors.cols));
  }
  index.checks = options.index_checks;
  if (index.descriptors.rows >= options.index_min_rows && index.descriptors.type() == CV_8U) {
    // cvflann draws the cluster centres from std::rand(): seeded under one lock, the tree is a
    // function of the data and the seed.
    static std::mutex* mutex = new std::mutex;
    std::lock_guard<std::mutex> lock(*mutex);
    cvflann::seed_random(options.rng_seed);
    index.tree = std::make_shared<cv::flann::Index>(
        index.padded,
        cv::flann::HierarchicalClusteringIndexParams(options.index_branching,
                                                     cvflann::FLANN_CENTERS_RANDOM,
                                                     options.index_trees, options.index_leaf_size),
        cvflann::FLANN_DIST_HAMMING);
  }
  return index;
}

absl::StatusOr<std::vector<LandmarkMatch>> RecognizeLandmarks(
    const LandmarkQuery& query, const std::vector<LandmarkTemplate>& candidates,
    const LandmarkRecognizerOptions& options, const LandmarkDescriptorIndex* index) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  std::vector<int> chosen;
  if (candidates.size() <= static_cast<size_t>(options.shortlist)) {
    for (size_t i = 0; i < candidates.size(); ++i) chosen.push_back(static_cast<int>(i));
  } else {
    LandmarkDescriptorIndex own;
    if (index == nullptr) {
      own = BuildDescriptorIndex(candidates, options);
      index = &own;
    }
    std::vector<int> votes(candidates.size(), 0);
    // Ratio test of the strongest keyframe features against every row (popcount Hamming).
    const int wpr = index->words_per_row;
    if (index->tree != nullptr && !query.descriptors.empty() && query.descriptors.type() == CV_8U &&
        query.descriptors.cols <= wpr * 8) {
      const int nq = std::min(query.descriptors.rows, options.vote_features);
      cv::Mat qpad = cv::Mat::zeros(nq, wpr * 8, CV_8U), knn, dist;
      query.descriptors.rowRange(0, nq).copyTo(qpad.colRange(0, query.descriptors.cols));
      try {
        index->tree->knnSearch(qpad, knn, dist, 2, cv::flann::SearchParams(index->checks));
      } catch (const cv::Exception& e) {
        return absl::InternalError(absl::StrCat("landmark vote (tree): ", e.what()));
      }
      const double ratio = options.match.ratio;
      for (int i = 0; i < nq; ++i) {
        const int b = knn.at<int>(i, 0), s2 = knn.at<int>(i, 1);
        if (b < 0 || b >= static_cast<int>(index->owner.size())) continue;
        const double db = dist.type() == CV_32S ? dist.at<int>(i, 0) : dist.at<float>(i, 0);
        const double ds = dist.type() == CV_32S ? dist.at<int>(i, 1) : dist.at<float>(i, 1);
        const bool second = s2 >= 0 && s2 < static_cast<int>(index->owner.size());
        if (second && db < ratio * ds) {
          ++votes[index->owner[b]];
        }
      }
    } else if (!query.descriptors.empty() && !index->owner.empty() && wpr > 0 &&
        query.descriptors.cols <= wpr * 8 && query.descriptors.type() == CV_8U) {
      const int nq = std::min(query.descriptors.rows, options.vote_features);
      std::vector<uint64_t> qw(wpr);
      const size_t rows = index->owner.size();
      const double ratio = options.match.ratio;
      for (int i = 0; i < nq; ++i) {
        std::fill(qw.begin(), qw.end(), 0);
        std::memcpy(qw.data(), query.descriptors.ptr<uchar>(i), query.descriptors.cols);
        int best = 1 << 30, second = 1 << 30;
        size_t best_row = 0;
        if (__builtin_cpu_supports("popcnt")) {
          NearestTwoPopcnt(qw.data(), reinterpret_cast<const uint64_t*>(index->padded.data), rows, wpr, &best, &second, &best_row);
        } else {
          NearestTwo(qw.data(), reinterpret_cast<const uint64_t*>(index->padded.data), rows, wpr, &best, &second, &best_row);
        }
        if (best < ratio * second) ++votes[index->owner[best_row]];
      }
    }
    std::vector<int> order(candidates.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return votes[a] > votes[b]; });
    for (int i = 0; i < std::min<int>(options.shortlist, static_cast<int>(order.size())); ++i) {
      if (votes[order[i]] >= options.min_votes) chosen.push_back(order[i]);
    }
  }
  std::vector<LandmarkMatch> results;
  for (int i : chosen) {
    GEOLOC_ASSIGN_OR_RETURN(LandmarkMatch m, RecognizeLandmark(query, candidates[i], options));
    const bool sure = m.recognized() && m.edge_correlation >= options.accept_edge_correlation;
    results.push_back(std::move(m));
    if (sure) break;  // early exit: the rest of the shortlist is not verified
  }
  std::stable_sort(results.begin(), results.end(),
                   [](const LandmarkMatch& a, const LandmarkMatch& b) {
                     if (a.recognized() != b.recognized()) return a.recognized();
                     return a.edge_correlation > b.edge_correlation;
                   });
  return results;
}

}  // namespace geoloc
