// Place recognition (engine/localization/streetview/place_recognizer.h).
#include "engine/localization/streetview/place_recognizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_format.h"

namespace geoloc::streetview {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// cvflann draws split dimensions from std::rand(): build under a lock with a fixed seed.
std::mutex& FlannBuildMutex() {
  static std::mutex* m = new std::mutex;
  return *m;
}

cv::UsacParams Usac(const PlaceRecognizerOptions& o, bool homography) {
  cv::UsacParams p;
  p.threshold = o.verify_threshold_px;
  p.confidence = o.confidence;
  p.maxIterations = o.max_iterations;
  p.randomGeneratorState = static_cast<int>(o.seed);
  p.isParallel = false;
  p.sampler = cv::SAMPLING_UNIFORM;
  p.score = cv::SCORE_METHOD_MSAC;
  p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
  p.loSampleSize = 16;
  p.loIterations = 15;
  if (o.usac_method == cv::USAC_MAGSAC) {
    p.score = cv::SCORE_METHOD_MAGSAC;
    p.loMethod = cv::LOCAL_OPTIM_SIGMA;
    p.loSampleSize = homography ? 75 : 50;
    p.loIterations = homography ? 15 : 10;
  } else if (o.usac_method == cv::USAC_ACCURATE) {
    p.loMethod = cv::LOCAL_OPTIM_GC;
    p.loSampleSize = 20;
    p.loIterations = 25;
  }
  return p;
}

double SampsonDistance(const cv::Matx33d& F, const cv::Point2f& a, const cv::Point2f& b) {
  const cv::Vec3d x(a.x, a.y, 1), y(b.x, b.y, 1);
  const cv::Vec3d Fx = F * x, Fty = F.t() * y;
  const double e = y.dot(Fx);
  const double d = Fx[0] * Fx[0] + Fx[1] * Fx[1] + Fty[0] * Fty[0] + Fty[1] * Fty[1];
  return d > 0 ? std::abs(e) / std::sqrt(d) : 1e300;
}

}  // namespace

absl::Status PlaceRecognizerOptions::Validate() const {
  if (absl::Status s = query_views.Validate(); !s.ok()) return s;
  if (absl::Status s = fine_match.Validate(); !s.ok()) return s;
  if (flann_trees < 1 || flann_checks < 1) {
    return absl::InvalidArgumentError("flann_trees and flann_checks must be >= 1");
  }
  if (knn < 1 || knn > 50) return absl::InvalidArgumentError("knn must be in [1, 50]");
  if (!(vote_ratio > 0 && vote_ratio <= 1)) {
    return absl::InvalidArgumentError("vote_ratio must be in (0, 1]");
  }
  if (candidates < 1) return absl::InvalidArgumentError("candidates (c) must be >= 1");
  if (usac_method != cv::USAC_DEFAULT && usac_method != cv::USAC_MAGSAC &&
      usac_method != cv::USAC_ACCURATE && usac_method != cv::USAC_FAST) {
    return absl::InvalidArgumentError("usac_method must be a cv::USAC_* flag");
  }
  if (!(verify_threshold_px > 0) || !(confidence > 0 && confidence < 1) || max_iterations < 1) {
    return absl::InvalidArgumentError(
        "verification needs threshold > 0, confidence in (0, 1), max_iterations >= 1");
  }
  if (min_inliers < 8) return absl::InvalidArgumentError("min_inliers must be >= 8");
  if (!(cell_size_m > 0) || !(cell_margin_m >= 0)) {
    return absl::InvalidArgumentError("cell_size_m must be > 0 and cell_margin_m >= 0");
  }
  return absl::OkStatus();
}

Verification VerifyCorrespondences(const std::vector<cv::Point2f>& a,
                                   const std::vector<cv::Point2f>& b,
                                   const PlaceRecognizerOptions& options) {
  Verification out;
  if (a.size() != b.size() || a.size() < 8) return out;
  std::vector<int> f_inliers, h_inliers;
  try {
    cv::Mat f_mask;
    cv::Mat F = cv::findFundamentalMat(a, b, f_mask, Usac(options, false));
    if (F.rows == 3 && F.cols == 3) {
      const cv::Matx33d Fm(F);
      for (size_t i = 0; i < a.size(); ++i) {
        // The epipolar check: USAC's inliers that also lie near their epipolar lines.
        if (f_mask.at<uchar>(static_cast<int>(i)) &&
            SampsonDistance(Fm, a[i], b[i]) <= options.verify_threshold_px) {
          f_inliers.push_back(static_cast<int>(i));
        }
      }
    }
  } catch (const cv::Exception&) {
    f_inliers.clear();
  }
  try {
    cv::Mat h_mask;
    cv::Mat H = cv::findHomography(a, b, h_mask, Usac(options, true));
    if (H.rows == 3 && H.cols == 3) {
      for (size_t i = 0; i < a.size(); ++i) {
        if (h_mask.at<uchar>(static_cast<int>(i))) h_inliers.push_back(static_cast<int>(i));
      }
    }
  } catch (const cv::Exception&) {
    h_inliers.clear();
  }
  if (h_inliers.size() >= 4 && h_inliers.size() >= f_inliers.size()) {
    out.model = "H";
    out.inliers = std::move(h_inliers);
  } else if (f_inliers.size() >= 8) {
    out.model = "F";
    out.inliers = std::move(f_inliers);
  }
  return out;
}

PlaceRecognizer::PlaceRecognizer(std::vector<StreetViewEntry> entries,
                                 const PlaceRecognizerOptions& options)
    : entries_(std::move(entries)), options_(options) {}

absl::StatusOr<std::unique_ptr<PlaceRecognizer>> PlaceRecognizer::Create(
    std::vector<StreetViewEntry> entries, const PlaceRecognizerOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::set<int64_t> ids;
  for (const StreetViewEntry& e : entries) {
    if (!ids.insert(e.id).second) {
      return absl::InvalidArgumentError(absl::StrFormat("duplicate street view id %d", e.id));
    }
    const ViewFeatures& f = e.features;
    if (!f.descriptors.empty() && (f.descriptors.cols != 128 || f.descriptors.type() != CV_8U)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("street view %d: descriptors are not SIFT's 128 bytes", e.id));
    }
    if (static_cast<size_t>(f.descriptors.rows) != f.keypoints.size()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("street view %d: %d descriptors for %d keypoints", e.id,
                          f.descriptors.rows, f.keypoints.size()));
    }
  }
  std::unique_ptr<PlaceRecognizer> r(new PlaceRecognizer(std::move(entries), options));
  r->matchable_.reserve(r->entries_.size());
  for (const StreetViewEntry& e : r->entries_) {
    r->matchable_.push_back(
        MatchableDescriptors(e.features.descriptors, FeatureDetector::kSift, options.root_sift));
  }
  r->entry_index_.resize(r->entries_.size());
  std::vector<int> all(r->entries_.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  r->global_ = r->BuildIndex(all);
  return r;
}

std::shared_ptr<const PlaceRecognizer::Index> PlaceRecognizer::BuildIndex(
    const std::vector<int>& images) const {
  auto index = std::make_shared<Index>();
  index->images = images;
  std::vector<cv::Mat> blocks;
  for (int i : images) {
    if (matchable_[i].empty()) continue;
    blocks.push_back(matchable_[i]);
    index->owner.insert(index->owner.end(), matchable_[i].rows, i);
  }
  if (blocks.empty()) return index;
  cv::vconcat(blocks, index->descriptors);
  std::lock_guard<std::mutex> lock(FlannBuildMutex());
  std::srand(options_.seed);
  index->flann = std::make_unique<cv::flann::Index>(
      index->descriptors, cv::flann::KDTreeIndexParams(options_.flann_trees),
      cvflann::FLANN_DIST_L2);
  return index;
}

std::shared_ptr<cv::flann::Index> PlaceRecognizer::EntryIndex(int entry) const {
  {
    std::lock_guard<std::mutex> lock(entry_mutex_);
    if (entry_index_[entry]) return entry_index_[entry];
  }
  std::shared_ptr<cv::flann::Index> index;
  {
    std::lock_guard<std::mutex> lock(FlannBuildMutex());
    std::srand(options_.fine_match.seed);
    index = std::make_shared<cv::flann::Index>(
        matchable_[entry], cv::flann::KDTreeIndexParams(options_.fine_match.flann_trees),
        cvflann::FLANN_DIST_L2);
  }
  std::lock_guard<std::mutex> lock(entry_mutex_);
  if (!entry_index_[entry]) entry_index_[entry] = index;
  return entry_index_[entry];
}

absl::StatusOr<std::vector<cv::DMatch>> PlaceRecognizer::FineMatch(const cv::Mat& query,
                                                                   int entry) const {
  const cv::Mat& train = matchable_[entry];
  if (train.rows < options_.fine_match.flann_min_train) {
    return MatchDescriptors(query, train, options_.fine_match);  // brute force, exact
  }
  cv::Mat indices, dists;
  EntryIndex(entry)->knnSearch(query, indices, dists, 2,
                               cv::flann::SearchParams(options_.fine_match.flann_checks));
  const double r2 = options_.fine_match.ratio * options_.fine_match.ratio;
  std::vector<cv::DMatch> matches;
  std::unordered_map<int, size_t> by_train;
  for (int i = 0; i < query.rows; ++i) {
    const int j = indices.at<int>(i, 0);
    if (j < 0) continue;
    const float d0 = dists.at<float>(i, 0), d1 = dists.at<float>(i, 1);
    if (options_.fine_match.ratio < 1 && !(d0 < r2 * d1)) continue;
    const cv::DMatch m(i, j, std::sqrt(std::max(0.0f, d0)));
    if (options_.fine_match.mutual) {
      auto [it, inserted] = by_train.emplace(j, matches.size());
      if (!inserted) {
        if (m.distance < matches[it->second].distance) matches[it->second] = m;
        continue;
      }
    }
    matches.push_back(m);
  }
  return matches;
}

std::shared_ptr<const PlaceRecognizer::Index> PlaceRecognizer::IndexFor(
    const std::optional<PlacePrior>& prior) const {
  if (!prior || prior->radius_m > options_.cell_margin_m) return global_;
  const double s = options_.cell_size_m;
  const int64_t cx = static_cast<int64_t>(std::floor(prior->centre_enu.x / s));
  const int64_t cy = static_cast<int64_t>(std::floor(prior->centre_enu.y / s));
  {
    std::lock_guard<std::mutex> lock(cells_mutex_);
    auto it = cells_.find({cx, cy});
    if (it != cells_.end()) return it->second;
  }
  const double m = options_.cell_margin_m;
  const double x0 = cx * s - m, x1 = (cx + 1) * s + m, y0 = cy * s - m, y1 = (cy + 1) * s + m;
  std::vector<int> images;
  for (size_t i = 0; i < entries_.size(); ++i) {
    const cv::Point2d& p = entries_[i].position_enu;
    if (p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1) images.push_back(static_cast<int>(i));
  }
  auto index = BuildIndex(images);
  std::lock_guard<std::mutex> lock(cells_mutex_);
  auto [it, inserted] = cells_.emplace(std::make_pair(cx, cy), index);
  return it->second;
}

absl::StatusOr<PlaceRecognition> PlaceRecognizer::Recognize(
    const cv::Mat& grey, const cv::Matx33d& K, const std::optional<PlacePrior>& prior,
    int64_t exclude_id) const {
  const auto t0 = std::chrono::steady_clock::now();
  auto features = ExtractViewFeatures(grey, K, options_.query_views);
  if (!features.ok()) return features.status();
  const double extract_ms = MsSince(t0);
  auto result = RecognizeFeatures(*features, prior, exclude_id);
  if (result.ok()) result->extract_ms = extract_ms;
  return result;
}

absl::StatusOr<PlaceRecognition> PlaceRecognizer::RecognizeFeatures(
    const ViewFeatures& query, const std::optional<PlacePrior>& prior, int64_t exclude_id) const {
  if (prior && !(prior->radius_m > 0)) {
    return absl::InvalidArgumentError("place prior radius must be > 0");
  }
  if (static_cast<size_t>(query.descriptors.rows) != query.keypoints.size() ||
      query.view.size() != query.keypoints.size() ||
      (!query.descriptors.empty() && query.descriptors.cols != 128)) {
    return absl::InvalidArgumentError("query view features are inconsistent (SIFT expected)");
  }
  PlaceRecognition out;
  out.query_features = query.descriptors.rows;
  std::vector<char> eligible(entries_.size(), 0);
  for (size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].id == exclude_id && exclude_id != 0) continue;
    if (prior) {
      const cv::Point2d d = entries_[i].position_enu - prior->centre_enu;
      if (std::hypot(d.x, d.y) > prior->radius_m) continue;
    }
    eligible[i] = 1;
    ++out.searched_images;
  }
  if (out.searched_images == 0 || query.descriptors.empty()) return out;

  // Steps 3-4: ANN over the database and the (image, query view) histogram.
  auto t0 = std::chrono::steady_clock::now();
  const cv::Mat q = MatchableDescriptors(query.descriptors, FeatureDetector::kSift,
                                         options_.root_sift);
  std::shared_ptr<const Index> index = IndexFor(prior);
  const int views = std::max<int>(1, static_cast<int>(query.views.size()));
  std::unordered_map<int, std::vector<int>> histogram;  // entry -> votes per query view
  if (index->flann) {
    const int k = std::min<int>(options_.knn, index->descriptors.rows);
    cv::Mat indices, dists;
    index->flann->knnSearch(q, indices, dists, k, cv::flann::SearchParams(options_.flann_checks));
    std::vector<int> seen;
    for (int r = 0; r < q.rows; ++r) {
      const float dk = dists.at<float>(r, k - 1);
      const double limit = options_.vote_ratio * options_.vote_ratio * dk;  // squared L2
      seen.clear();
      for (int j = 0; j < k; ++j) {
        const int row = indices.at<int>(r, j);
        if (row < 0) continue;
        if (k > 1 && dists.at<float>(r, j) > limit) break;
        const int image = index->owner[row];
        if (!eligible[image] || std::find(seen.begin(), seen.end(), image) != seen.end()) continue;
        seen.push_back(image);
        auto& bins = histogram[image];
        if (bins.empty()) bins.assign(views, 0);
        const int v = std::clamp(query.view[r], 0, views - 1);
        ++bins[v];
      }
    }
  }
  std::vector<PlaceCandidate> ranked;
  for (const auto& [image, bins] : histogram) {
    PlaceCandidate c;
    c.id = entries_[image].id;
    const auto peak = std::max_element(bins.begin(), bins.end());
    c.votes = *peak;
    c.peak_view = static_cast<int>(peak - bins.begin());
    c.matches = image;  // temporarily the entry index
    ranked.push_back(c);
  }
  std::sort(ranked.begin(), ranked.end(), [](const PlaceCandidate& a, const PlaceCandidate& b) {
    return a.votes != b.votes ? a.votes > b.votes : a.id < b.id;
  });
  if (ranked.size() > static_cast<size_t>(options_.candidates)) {
    ranked.resize(options_.candidates);
  }
  out.search_ms = MsSince(t0);

  // Steps 5-6: fine matching + verification per candidate, best by inliers.
  t0 = std::chrono::steady_clock::now();
  for (PlaceCandidate& c : ranked) {
    const int image = c.matches;
    c.matches = 0;
    auto matches = FineMatch(q, image);
    if (!matches.ok()) return matches.status();
    std::vector<cv::Point2f> a, b;
    std::unordered_set<int64_t> used;  // a point found in several views matches once
    const auto& ref = entries_[image].features.keypoints;
    for (const cv::DMatch& m : *matches) {
      const cv::Point2f pa = query.keypoints[m.queryIdx].pt, pb = ref[m.trainIdx].pt;
      const int64_t key = (static_cast<int64_t>(std::lround(pa.x)) * 8192 +
                           std::lround(pa.y)) * 67108864LL +
                          static_cast<int64_t>(std::lround(pb.x)) * 8192 + std::lround(pb.y);
      if (!used.insert(key).second) continue;
      a.push_back(pa);
      b.push_back(pb);
    }
    c.matches = static_cast<int>(a.size());
    Verification v = VerifyCorrespondences(a, b, options_);
    c.model = v.model;
    c.inliers = static_cast<int>(v.inliers.size());
    for (int i : v.inliers) {
      c.query_px.push_back(a[i]);
      c.reference_px.push_back(b[i]);
    }
  }
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const PlaceCandidate& a, const PlaceCandidate& b) {
                     return a.inliers != b.inliers ? a.inliers > b.inliers : a.votes > b.votes;
                   });
  out.verify_ms = MsSince(t0);
  out.candidates = std::move(ranked);
  out.found = !out.candidates.empty() && out.candidates.front().inliers >= options_.min_inliers;
  return out;
}

}  // namespace geoloc::streetview
