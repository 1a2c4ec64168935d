// Tests of MatchDescriptors: a rotated, scaled copy of a texture is matched with mostly correct
// pairs (checked against the known warp), FLANN and brute force agree, the mutual check never
// keeps a train row twice, and mismatched inputs are refused.
#include "common/image/feature_matcher.h"

#include <set>

#include <opencv2/imgproc.hpp>

#include "common/image/feature_extractor.h"
#include "tests/testing/synthetic_texture.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

struct Pair {
  Features a, b;
  cv::Matx23d b_from_a;
};

Pair MakePair(FeatureDetector detector) {
  const cv::Mat image = testing::SyntheticAerialTexture(480, 400, 21);
  Pair pair;
  pair.b_from_a = cv::getRotationMatrix2D(cv::Point2f(240, 200), 30, 0.8);
  cv::Mat warped;
  cv::warpAffine(image, warped, pair.b_from_a, image.size());
  FeatureOptions options;
  options.detector = detector;
  options.max_features = 1500;
  pair.a = *ExtractFeatures(image, options);
  pair.b = *ExtractFeatures(warped, options);
  return pair;
}

double CorrectFraction(const Pair& pair, const std::vector<cv::DMatch>& matches) {
  int correct = 0;
  for (const cv::DMatch& m : matches) {
    const cv::Point2f p = pair.a.keypoints[m.queryIdx].pt;
    const cv::Matx23d& w = pair.b_from_a;
    const cv::Point2d expected(w(0, 0) * p.x + w(0, 1) * p.y + w(0, 2),
                               w(1, 0) * p.x + w(1, 1) * p.y + w(1, 2));
    if (cv::norm(cv::Point2d(pair.b.keypoints[m.trainIdx].pt) - expected) < 3) ++correct;
  }
  return matches.empty() ? 0 : static_cast<double>(correct) / matches.size();
}

TEST(FeatureMatcherTest, SiftMatchesAreMostlyCorrectWithBruteForceAndFlann) {
  const Pair pair = MakePair(FeatureDetector::kSift);
  const cv::Mat qa = MatchableDescriptors(pair.a.descriptors, FeatureDetector::kSift, true);
  const cv::Mat qb = MatchableDescriptors(pair.b.descriptors, FeatureDetector::kSift, true);
  MatchOptions brute;
  brute.flann_min_train = 1 << 30;
  MatchOptions flann;
  flann.flann_min_train = 0;
  auto m1 = MatchDescriptors(qa, qb, brute);
  auto m2 = MatchDescriptors(qa, qb, flann);
  ASSERT_TRUE(m1.ok() && m2.ok());
  EXPECT_GT(m1->size(), 150u);
  EXPECT_GT(CorrectFraction(pair, *m1), 0.9);
  EXPECT_GT(m2->size(), 0.8 * m1->size());
  EXPECT_GT(CorrectFraction(pair, *m2), 0.9);
  // Same seed, same answer.
  auto m3 = MatchDescriptors(qa, qb, flann);
  ASSERT_EQ(m3->size(), m2->size());
  for (size_t i = 0; i < m2->size(); ++i) EXPECT_EQ((*m3)[i].trainIdx, (*m2)[i].trainIdx);
}

TEST(FeatureMatcherTest, BinaryDetectorsMatchAndMutualKeepsTrainRowsUnique) {
  for (FeatureDetector detector : {FeatureDetector::kAkaze, FeatureDetector::kOrb}) {
    const Pair pair = MakePair(detector);
    auto matches = MatchDescriptors(pair.a.descriptors, pair.b.descriptors, MatchOptions());
    ASSERT_TRUE(matches.ok());
    EXPECT_GT(matches->size(), 60u) << FeatureDetectorName(detector);
    EXPECT_GT(CorrectFraction(pair, *matches), 0.8) << FeatureDetectorName(detector);
    std::set<int> trains;
    for (const cv::DMatch& m : *matches) EXPECT_TRUE(trains.insert(m.trainIdx).second);
  }
}

TEST(FeatureMatcherTest, RatioTestRemovesAmbiguousMatches) {
  const Pair pair = MakePair(FeatureDetector::kSift);
  const cv::Mat qa = MatchableDescriptors(pair.a.descriptors, FeatureDetector::kSift, false);
  const cv::Mat qb = MatchableDescriptors(pair.b.descriptors, FeatureDetector::kSift, false);
  MatchOptions loose;
  loose.ratio = 1;
  loose.mutual = false;
  MatchOptions strict;
  strict.ratio = 0.6;
  strict.mutual = false;
  auto all = MatchDescriptors(qa, qb, loose);
  auto few = MatchDescriptors(qa, qb, strict);
  ASSERT_TRUE(all.ok() && few.ok());
  EXPECT_EQ(all->size(), pair.a.keypoints.size());
  EXPECT_LT(few->size(), all->size());
  EXPECT_GT(CorrectFraction(pair, *few), CorrectFraction(pair, *all));
}

// Positions in the image of `a` predict those in `b` up to the warp; guided matching within a
// small radius keeps the correct pairs, and voting finds a common shift added to the predictions.
TEST(FeatureMatcherTest, GuidedMatchingAndTranslationVoting) {
  const Pair pair = MakePair(FeatureDetector::kSift);
  const cv::Mat qa = MatchableDescriptors(pair.a.descriptors, FeatureDetector::kSift, true);
  const cv::Mat qb = MatchableDescriptors(pair.b.descriptors, FeatureDetector::kSift, true);
  const cv::Point2f shift(37, -21);  // a wrong prior
  std::vector<cv::Point2f> predicted, train_xy;
  for (const cv::KeyPoint& kp : pair.a.keypoints) {
    const cv::Matx23d& w = pair.b_from_a;
    predicted.emplace_back(static_cast<float>(w(0, 0) * kp.pt.x + w(0, 1) * kp.pt.y + w(0, 2)),
                           static_cast<float>(w(1, 0) * kp.pt.x + w(1, 1) * kp.pt.y + w(1, 2)));
    predicted.back() -= shift;
  }
  for (const cv::KeyPoint& kp : pair.b.keypoints) train_xy.push_back(kp.pt);
  auto vote = VoteTranslation(qa, predicted, qb, train_xy, 80, 4, 4, MatchOptions());
  ASSERT_TRUE(vote.ok()) << vote.status();
  EXPECT_LT(cv::norm(vote->offset - shift), 3.0);
  EXPECT_GT(vote->votes, 2 * vote->runner_up_votes);
  for (cv::Point2f& p : predicted) p += vote->offset;
  auto guided = MatchDescriptorsGuided(qa, predicted, qb, train_xy, 6, MatchOptions());
  ASSERT_TRUE(guided.ok());
  EXPECT_GT(guided->size(), 150u);
  EXPECT_GT(CorrectFraction(pair, *guided), 0.95);
  EXPECT_FALSE(MatchDescriptorsGuided(qa, predicted, qb, train_xy, 0, MatchOptions()).ok());
  predicted.pop_back();
  EXPECT_FALSE(MatchDescriptorsGuided(qa, predicted, qb, train_xy, 6, MatchOptions()).ok());
}

TEST(FeatureMatcherTest, RefusesMismatchedDescriptors) {
  EXPECT_FALSE(MatchDescriptors(cv::Mat(3, 128, CV_32F), cv::Mat(3, 64, CV_32F), {}).ok());
  EXPECT_FALSE(MatchDescriptors(cv::Mat(3, 32, CV_8U), cv::Mat(3, 32, CV_32F), {}).ok());
  EXPECT_TRUE(MatchDescriptors(cv::Mat(0, 32, CV_8U), cv::Mat(3, 32, CV_8U), {})->empty());
  MatchOptions bad;
  bad.ratio = 0;
  EXPECT_FALSE(bad.Validate().ok());
}

}  // namespace
}  // namespace geoloc
