// Tests of the registration model pieces: the seeded robust fit recovers a known homography /
// affine map under 40 % outliers (and is repeatable), overlapping tiles contribute each ground
// feature once, and on real image pairs with ground-truth homographies (Oxford graffiti, MAGSAC
// boat) SIFT + ratio/mutual matching + USAC_MAGSAC lands within a few pixels of the truth.
#include "engine/localization/ortho_model.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <opencv2/imgcodecs.hpp>

#include "common/image/feature_extractor.h"
#include "common/image/feature_matcher.h"
#include "gtest/gtest.h"
#include "tests/testing/data_dir.h"

namespace geoloc {
namespace {

cv::Point2f Apply(const cv::Matx33d& h, const cv::Point2f& p) {
  const cv::Vec3d q = h * cv::Vec3d(p.x, p.y, 1);
  return cv::Point2f(static_cast<float>(q[0] / q[2]), static_cast<float>(q[1] / q[2]));
}

TEST(FitModelTest, RecoversHomographyAndAffineUnderOutliers) {
  const cv::Matx33d truth(0.9, -0.2, 30, 0.25, 1.1, -12, 1e-4, -2e-4, 1);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> coord(0, 600);
  std::normal_distribution<float> noise(0, 0.5);
  std::vector<cv::Point2f> from, to;
  for (int i = 0; i < 300; ++i) {
    const cv::Point2f p(coord(rng), coord(rng));
    from.push_back(p);
    to.push_back(i % 5 < 2 ? cv::Point2f(coord(rng), coord(rng))  // 40 % outliers
                           : Apply(truth, p) + cv::Point2f(noise(rng), noise(rng)));
  }
  for (int method : {cv::USAC_MAGSAC, cv::USAC_DEFAULT, cv::USAC_ACCURATE, cv::RANSAC}) {
    OrthoRegistrarOptions options;
    options.usac_method = method;
    options.rng_seed = 9;
    std::vector<uchar> mask, again;
    const cv::Mat h = FitModel(from, to, options, &mask);
    ASSERT_FALSE(h.empty()) << method;
    int inliers = cv::countNonZero(mask);
    EXPECT_GT(inliers, 170) << method;
    EXPECT_LT(inliers, 190) << method;
    for (const cv::Point2f& p : {cv::Point2f(0, 0), cv::Point2f(600, 600), cv::Point2f(300, 50)}) {
      EXPECT_LT(cv::norm(Apply(cv::Matx33d(h), p) - Apply(truth, p)), 1.0) << method;
    }
    const cv::Mat h2 = FitModel(from, to, options, &again);  // same seed, same answer
    EXPECT_EQ(cv::norm(h, h2, cv::NORM_INF), 0.0) << method;
  }
  // Affine model of affine data.
  const cv::Matx33d affine(1.2, 0.1, 5, -0.1, 0.8, 7, 0, 0, 1);
  std::vector<cv::Point2f> affine_to;
  for (size_t i = 0; i < from.size(); ++i) {
    affine_to.push_back(i % 5 < 2 ? to[i] : Apply(affine, from[i]));
  }
  OrthoRegistrarOptions options;
  options.model = OrthoModel::kAffine;
  std::vector<uchar> mask;
  const cv::Mat a = FitModel(from, affine_to, options, &mask);
  ASSERT_EQ(a.rows, 3);
  EXPECT_EQ(a.at<double>(2, 0), 0.0);
  EXPECT_LT(cv::norm(Apply(cv::Matx33d(a), {600, 600}) - Apply(affine, {600, 600})), 0.5);
}

TEST(GatherReferenceTest, OverlappingTilesContributeEachFeatureOnce) {
  // Two tiles overlapping by 10 m, each holding the same features in the overlap.
  auto tile = [](int64_t id, double min_e) {
    auto t = std::make_shared<OrthoTileData>();
    t->id = id;
    t->footprint = {min_e, 0, min_e + 60, 60};
    t->centre = Eigen::Vector2d(min_e + 30, 30);
    for (double e = min_e + 0.5; e < min_e + 60; e += 1) t->keypoints_enu.emplace_back(e, 30);
    t->descriptors = cv::Mat(static_cast<int>(t->keypoints_enu.size()), 4, CV_32F,
                             cv::Scalar(static_cast<float>(id)));
    return std::shared_ptr<const OrthoTileData>(t);
  };
  const std::vector<std::shared_ptr<const OrthoTileData>> tiles = {tile(1, 0), tile(2, 50)};
  const ReferenceSet all = GatherReference(tiles, {-100, -100, 200, 200}, 1000);
  ASSERT_EQ(all.enu.size(), 110u);  // 0.5 .. 109.5, no duplicate in [50, 60]
  for (size_t i = 0; i < all.enu.size(); ++i) {
    const bool from_first = all.descriptors.at<float>(static_cast<int>(i), 0) == 1.0f;
    EXPECT_EQ(from_first, all.enu[i].x() < 55) << all.enu[i].x();  // nearest tile centre
  }
  EXPECT_EQ(GatherReference(tiles, {0, 0, 20, 60}, 1000).enu.size(), 20u);  // box clips
  EXPECT_LE(GatherReference(tiles, {-100, -100, 200, 200}, 30).enu.size(), 31u);
}

// Real pairs: SIFT -> RootSIFT ratio + mutual -> USAC_MAGSAC; mean transfer error vs the truth.
double TransferError(const cv::Mat& a, const cv::Mat& b, const cv::Matx33d& b_from_a) {
  FeatureOptions features;
  features.max_features = 4000;
  auto fa = ExtractFeatures(a, features);
  auto fb = ExtractFeatures(b, features);
  EXPECT_TRUE(fa.ok() && fb.ok());
  auto matches = MatchDescriptors(
      MatchableDescriptors(fa->descriptors, FeatureDetector::kSift, true),
      MatchableDescriptors(fb->descriptors, FeatureDetector::kSift, true), MatchOptions());
  EXPECT_TRUE(matches.ok());
  std::vector<cv::Point2f> from, to;
  for (const cv::DMatch& m : *matches) {
    from.push_back(fa->keypoints[m.queryIdx].pt);
    to.push_back(fb->keypoints[m.trainIdx].pt);
  }
  std::vector<uchar> mask;
  const cv::Mat h = FitModel(from, to, OrthoRegistrarOptions(), &mask);
  if (h.empty()) return 1e9;
  // Mean error over a grid of points of the first image that the truth maps into the second.
  double sum = 0;
  int n = 0;
  for (int i = 0; i <= 10; ++i) {
    for (int j = 0; j <= 10; ++j) {
      const cv::Point2f p(a.cols * i / 10.0f, a.rows * j / 10.0f);
      const cv::Point2f q = Apply(b_from_a, p);
      if (q.x < 0 || q.y < 0 || q.x > b.cols || q.y > b.rows) continue;
      sum += cv::norm(Apply(cv::Matx33d(h), p) - q);
      ++n;
    }
  }
  const double mean = n > 0 ? sum / n : 1e9;
  std::printf("real pair: %zu matches, %d inliers, mean grid error %.2f px over %d points\n",
              from.size(), cv::countNonZero(mask), mean, n);
  return mean;
}

cv::Matx33d ReadMatrix(const std::string& path) {
  std::ifstream in(path);
  cv::Matx33d h;
  for (int i = 0; i < 9; ++i) in >> h.val[i];
  return h;
}

TEST(FitModelRealDataTest, GroundTruthHomographies) {
  const auto data = testing::RealDataDir("homography_gt_pairs");
  if (!data) GTEST_SKIP() << testing::RealDataMissing("homography_gt_pairs");
  const std::string root = data->string();
  ASSERT_TRUE(std::filesystem::exists(root + "/oxford_graf_affnet/img1.png")) << root;
  const cv::Mat g1 = cv::imread(root + "/oxford_graf_affnet/img1.png", cv::IMREAD_GRAYSCALE);
  for (int n : {2, 3}) {  // 20 and 40 degrees of viewpoint change
    const cv::Mat gn = cv::imread(root + "/oxford_graf_affnet/img" + std::to_string(n) + ".png",
                                  cv::IMREAD_GRAYSCALE);
    const cv::Matx33d truth =
        ReadMatrix(root + "/oxford_graf_affnet/H1to" + std::to_string(n) + "p");
    EXPECT_LT(TransferError(g1, gn, truth), 2.0) << "graf 1 -> " << n;
  }
  // MAGSAC boat: the model maps B -> A; scale change ~2.3 and rotation.
  const cv::Mat a = cv::imread(root + "/magsac_homogr/boatA.png", cv::IMREAD_GRAYSCALE);
  const cv::Mat b = cv::imread(root + "/magsac_homogr/boatB.png", cv::IMREAD_GRAYSCALE);
  if (!a.empty() && !b.empty()) {
    EXPECT_LT(TransferError(b, a, ReadMatrix(root + "/magsac_homogr/boat_model.txt")), 3.0);
  }
}

}  // namespace
}  // namespace geoloc
