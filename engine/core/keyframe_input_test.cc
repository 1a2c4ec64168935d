// KeyframeImage: decodes like the registrar (grey), features are computed once per options and
// shared across threads, bad bytes are refused.
#include "engine/core/keyframe_input.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/testing/synthetic_texture.h"

namespace geoloc::engine {
namespace {

std::string Jpeg(const cv::Mat& image) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", image, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
  return std::string(buf.begin(), buf.end());
}

TEST(KeyframeImage, DecodesToTheSameGreyAsImdecode) {
  const cv::Mat texture = testing::SyntheticAerialTexture(320, 240, 7);
  const std::string bytes = Jpeg(texture);
  auto image = KeyframeImage::Decode(bytes);
  ASSERT_TRUE(image.ok()) << image.status();
  const cv::Mat expected =
      cv::imdecode(std::vector<uchar>(bytes.begin(), bytes.end()), cv::IMREAD_GRAYSCALE);
  ASSERT_EQ((*image)->grey().type(), CV_8UC1);
  ASSERT_EQ((*image)->grey().size(), cv::Size(320, 240));
  EXPECT_EQ(cv::norm((*image)->grey(), expected, cv::NORM_INF), 0.0);
  EXPECT_GE((*image)->decode_ms(), 0.0);
}

TEST(KeyframeImage, RefusesBytesThatDoNotDecode) {
  auto image = KeyframeImage::Decode("definitely not a JPEG");
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(KeyframeImage::Decode("").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(KeyframeImage, FeaturesAreComputedOncePerOptionsAndShared) {
  cv::Mat grey;
  cv::cvtColor(testing::SyntheticAerialTexture(400, 300, 11), grey, cv::COLOR_BGR2GRAY);
  const KeyframeImage image(grey);
  FeatureOptions sift;
  sift.max_features = 500;
  FeatureOptions orb;
  orb.detector = FeatureDetector::kOrb;
  orb.max_features = 500;

  std::vector<std::shared_ptr<const Features>> seen(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i) {
    threads.emplace_back([&, i] {
      auto f = image.GetFeatures(sift);
      if (f.ok()) seen[i] = *f;
    });
  }
  for (std::thread& t : threads) t.join();
  ASSERT_NE(seen[0], nullptr);
  EXPECT_GT(seen[0]->keypoints.size(), 100u);
  EXPECT_LE(seen[0]->keypoints.size(), 500u);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(seen[i].get(), seen[0].get()) << i;  // one extraction

  auto orb_features = image.GetFeatures(orb);
  ASSERT_TRUE(orb_features.ok()) << orb_features.status();
  EXPECT_NE(orb_features->get(), seen[0].get());
  EXPECT_EQ((*orb_features)->detector, FeatureDetector::kOrb);
  EXPECT_EQ(image.GetFeatures(orb)->get(), orb_features->get());
  // Same result as extracting directly (the cache changes nothing).
  auto direct = ExtractFeatures(grey, sift);
  ASSERT_TRUE(direct.ok());
  EXPECT_EQ(direct->keypoints.size(), seen[0]->keypoints.size());

  FeatureOptions bad;
  bad.max_features = -1;
  EXPECT_EQ(image.GetFeatures(bad).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc::engine
