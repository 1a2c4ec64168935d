// Tests of ExtractFeatures: every detector finds features on texture, masks and limits hold,
// keypoints land where a known warp puts them (ASIFT views map back to input pixels), and the
// blob codecs round-trip exactly.
#include "common/image/feature_extractor.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>

#include "tests/testing/synthetic_texture.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

TEST(FeatureExtractorTest, EveryDetectorFindsFeaturesWithinTheLimit) {
  const cv::Mat image = testing::SyntheticAerialTexture(480, 360, 7);
  for (FeatureDetector detector :
       {FeatureDetector::kSift, FeatureDetector::kAkaze, FeatureDetector::kOrb}) {
    FeatureOptions options;
    options.detector = detector;
    options.max_features = 300;
    auto features = ExtractFeatures(image, options);
    ASSERT_TRUE(features.ok()) << features.status();
    EXPECT_GT(features->keypoints.size(), 100u) << FeatureDetectorName(detector);
    EXPECT_LE(features->keypoints.size(), 300u);
    EXPECT_EQ(features->descriptors.rows, static_cast<int>(features->keypoints.size()));
    EXPECT_EQ(features->descriptors.type(), CV_8U);
    EXPECT_EQ(features->descriptors.cols, detector == FeatureDetector::kSift    ? 128
                                          : detector == FeatureDetector::kAkaze ? 61
                                                                                : 32);
    for (size_t i = 1; i < features->keypoints.size(); ++i) {
      ASSERT_GE(features->keypoints[i - 1].response, features->keypoints[i].response);
    }
  }
}

// CLAHE (clahe_clip_limit) against a dim, low-contrast copy of the image (a third of the
// contrast, darker): without it SIFT's contrast threshold loses most features there; with it the
// dim copy keeps about as many as the original and they sit at the same places.
TEST(FeatureExtractorTest, ClaheRecoversFeaturesOfALowContrastImage) {
  const cv::Mat bright = testing::SyntheticAerialTexture(480, 360, 7);
  cv::Mat dim;
  bright.convertTo(dim, -1, 0.33, 10);
  FeatureOptions plain;
  plain.max_features = 0;
  FeatureOptions clahe = plain;
  clahe.clahe_clip_limit = 2;
  clahe.clahe_tile_px = 96;
  const size_t n_bright = ExtractFeatures(bright, plain)->keypoints.size();
  const size_t n_dim = ExtractFeatures(dim, plain)->keypoints.size();
  auto eq_bright = ExtractFeatures(bright, clahe), eq_dim = ExtractFeatures(dim, clahe);
  ASSERT_TRUE(eq_bright.ok() && eq_dim.ok());
  EXPECT_LT(n_dim, n_bright / 2) << "the dim copy should lose features without CLAHE";
  EXPECT_GT(eq_dim->keypoints.size(), eq_bright->keypoints.size() * 6 / 10);
  // Repeatability: most dim-copy keypoints have a bright-image keypoint within 1.5 px.
  int repeated = 0;
  for (const cv::KeyPoint& k : eq_dim->keypoints) {
    for (const cv::KeyPoint& b : eq_bright->keypoints) {
      if (cv::norm(k.pt - b.pt) < 1.5) {
        ++repeated;
        break;
      }
    }
  }
  EXPECT_GT(repeated, static_cast<int>(eq_dim->keypoints.size()) * 6 / 10);
  FeatureOptions bad;
  bad.clahe_clip_limit = -1;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_NE(clahe.ToParams(), plain.ToParams());
}

TEST(FeatureExtractorTest, MaskExcludesRegion) {
  const cv::Mat image = testing::SyntheticAerialTexture(400, 300, 3);
  cv::Mat mask(image.size(), CV_8U, cv::Scalar(255));
  mask(cv::Rect(0, 0, 200, 300)).setTo(0);
  auto features = ExtractFeatures(image, FeatureOptions(), mask);
  ASSERT_TRUE(features.ok());
  ASSERT_FALSE(features->keypoints.empty());
  for (const cv::KeyPoint& kp : features->keypoints) EXPECT_GE(kp.pt.x, 195.f);
}

TEST(FeatureExtractorTest, AffineViewsMapKeypointsBackToInputPixels) {
  // A keypoint detected in a tilted view must lie on image structure: compare with the
  // untilted detections (most ASIFT keypoints have an untilted neighbour within 3 px).
  const cv::Mat image = testing::SyntheticAerialTexture(320, 240, 11);
  FeatureOptions plain;
  plain.max_features = 0;
  FeatureOptions tilted = plain;
  tilted.affine_tilts = 1;
  auto a = ExtractFeatures(image, plain);
  auto b = ExtractFeatures(image, tilted);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(b->keypoints.size(), a->keypoints.size());
  int near = 0;
  for (const cv::KeyPoint& kp : b->keypoints) {
    EXPECT_GE(kp.pt.x, -1.f);
    EXPECT_LE(kp.pt.x, 321.f);
    for (const cv::KeyPoint& ref : a->keypoints) {
      if (cv::norm(kp.pt - ref.pt) < 3.0) {
        ++near;
        break;
      }
    }
  }
  EXPECT_GT(near, static_cast<int>(0.5 * b->keypoints.size()));
}

TEST(FeatureExtractorTest, RejectsBadInput) {
  EXPECT_FALSE(ExtractFeatures(cv::Mat(), FeatureOptions()).ok());
  EXPECT_FALSE(ExtractFeatures(cv::Mat(10, 10, CV_32F), FeatureOptions()).ok());
  EXPECT_FALSE(
      ExtractFeatures(cv::Mat(10, 10, CV_8U), FeatureOptions(), cv::Mat(5, 5, CV_8U)).ok());
  FeatureOptions bad;
  bad.max_features = -1;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_FALSE(ParseFeatureDetector("SURF").ok());
  EXPECT_EQ(*ParseFeatureDetector("akaze"), FeatureDetector::kAkaze);
}

TEST(FeatureExtractorTest, BlobsRoundTrip) {
  auto features = ExtractFeatures(testing::SyntheticAerialTexture(200, 200, 5), FeatureOptions());
  ASSERT_TRUE(features.ok());
  const int n = static_cast<int>(features->keypoints.size());
  auto keypoints = DecodeKeypoints(EncodeKeypoints(features->keypoints), n);
  ASSERT_TRUE(keypoints.ok());
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ((*keypoints)[i].pt, features->keypoints[i].pt);
    EXPECT_EQ((*keypoints)[i].size, features->keypoints[i].size);
    EXPECT_EQ((*keypoints)[i].angle, features->keypoints[i].angle);
  }
  auto descriptors = DecodeDescriptors(EncodeDescriptors(features->descriptors), n, 128);
  ASSERT_TRUE(descriptors.ok());
  EXPECT_EQ(cv::norm(*descriptors, features->descriptors, cv::NORM_INF), 0.0);
  EXPECT_FALSE(DecodeKeypoints("abc", 1).ok());
  EXPECT_FALSE(DecodeDescriptors(std::string(10, 'x'), 1, 128).ok());
}

TEST(FeatureExtractorTest, RootSiftRowsHaveUnitL2Norm) {
  auto features = ExtractFeatures(testing::SyntheticAerialTexture(200, 200, 9), FeatureOptions());
  ASSERT_TRUE(features.ok());
  cv::Mat root = MatchableDescriptors(features->descriptors, FeatureDetector::kSift, true);
  ASSERT_EQ(root.type(), CV_32F);
  for (int r = 0; r < root.rows; ++r) EXPECT_NEAR(cv::norm(root.row(r)), 1.0, 1e-4);
}

// The SIMD RootSIFT equals the scalar definition bit for bit: 8-bit SIFT rows (random, all-zero,
// a single non-zero bin) and float rows, and the plain float conversion without RootSIFT.
TEST(FeatureExtractorTest, RootSiftMatchesTheScalarReferenceExactly) {
  auto reference = [](const cv::Mat& descriptors) {
    cv::Mat out;
    descriptors.convertTo(out, CV_32F);
    for (int r = 0; r < out.rows; ++r) {
      float* row = out.ptr<float>(r);
      double l1 = 0;
      for (int c = 0; c < out.cols; ++c) l1 += std::abs(row[c]);
      const double inv = l1 > 0 ? 1.0 / l1 : 0.0;
      for (int c = 0; c < out.cols; ++c) row[c] = static_cast<float>(std::sqrt(row[c] * inv));
    }
    return out;
  };
  auto same_bits = [](const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type()) return false;
    for (int r = 0; r < a.rows; ++r) {
      if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
    }
    return true;
  };
  cv::RNG rng(14);
  cv::Mat bytes(3001, 128, CV_8U);
  rng.fill(bytes, cv::RNG::UNIFORM, 0, 256);
  bytes.row(7).setTo(0);
  bytes.row(8).setTo(0);
  bytes.at<uchar>(8, 5) = 200;
  cv::Mat root = MatchableDescriptors(bytes, FeatureDetector::kSift, true);
  ASSERT_EQ(root.type(), CV_32F);
  EXPECT_TRUE(same_bits(root, reference(bytes)));
  EXPECT_EQ(root.at<float>(7, 0), 0.0f);
  EXPECT_EQ(root.at<float>(8, 5), 1.0f);
  cv::Mat floats(257, 128, CV_32F);
  rng.fill(floats, cv::RNG::UNIFORM, 0.0, 300.0);
  EXPECT_TRUE(same_bits(MatchableDescriptors(floats, FeatureDetector::kSift, true),
                        reference(floats)));
  cv::Mat plain;
  bytes.convertTo(plain, CV_32F);
  EXPECT_TRUE(same_bits(MatchableDescriptors(bytes, FeatureDetector::kSift, false), plain));
  EXPECT_TRUE(MatchableDescriptors(cv::Mat(0, 128, CV_8U), FeatureDetector::kSift, true).empty());
}

}  // namespace
}  // namespace geoloc
