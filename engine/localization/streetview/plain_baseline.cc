// Plain SIFT baseline (engine/localization/streetview/plain_baseline.h).
#include "engine/localization/streetview/plain_baseline.h"

#include <opencv2/calib3d.hpp>

namespace geoloc::streetview {

absl::Status PlainBaselineOptions::Validate() const {
  if (absl::Status s = match.Validate(); !s.ok()) return s;
  if (!(ransac_threshold_px > 0) || !(confidence > 0 && confidence < 1) || min_inliers < 8) {
    return absl::InvalidArgumentError(
        "baseline needs threshold > 0, confidence in (0, 1), min_inliers >= 8");
  }
  return absl::OkStatus();
}

absl::StatusOr<PlainRetrieval> PlainRetrieve(const Features& query,
                                             const std::vector<PlainEntry>& database,
                                             const PlainBaselineOptions& options,
                                             int64_t exclude_id) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (query.detector != FeatureDetector::kSift) {
    return absl::InvalidArgumentError("the plain baseline matches SIFT features");
  }
  const cv::Mat q = MatchableDescriptors(query.descriptors, FeatureDetector::kSift, true);
  PlainRetrieval out;
  for (const PlainEntry& e : database) {
    if (exclude_id != 0 && e.id == exclude_id) continue;
    if (e.features.detector != FeatureDetector::kSift) {
      return absl::InvalidArgumentError("the plain baseline matches SIFT features");
    }
    const cv::Mat t = MatchableDescriptors(e.features.descriptors, FeatureDetector::kSift, true);
    auto matches = MatchDescriptors(q, t, options.match);
    if (!matches.ok()) return matches.status();
    if (matches->size() < 8) continue;
    std::vector<cv::Point2f> a, b;
    for (const cv::DMatch& m : *matches) {
      a.push_back(query.keypoints[m.queryIdx].pt);
      b.push_back(e.features.keypoints[m.trainIdx].pt);
    }
    cv::Mat mask;
    cv::Mat F = cv::findFundamentalMat(a, b, cv::FM_RANSAC, options.ransac_threshold_px,
                                       options.confidence, mask);
    if (F.empty()) continue;
    const int inliers = cv::countNonZero(mask);
    if (inliers >= options.min_inliers && inliers > out.best_inliers) {
      out.best_inliers = inliers;
      out.best_id = e.id;
    }
  }
  return out;
}

}  // namespace geoloc::streetview
