// RefineOrthoPositions against ground truth: a view rendered from a synthetic ortho through a
// known model (plus a gamma change), inlier ortho positions disturbed as feature localisation
// would; the refined positions must land much closer to the truth, and a textureless ortho must
// leave every point unrefined.
#include "engine/localization/point_refinement.h"

#include <algorithm>
#include <random>

#include <opencv2/imgproc.hpp>

#include "gtest/gtest.h"
#include "tests/testing/synthetic_texture.h"

namespace geoloc {
namespace {

std::shared_ptr<const OrthoTileData> Tile(const cv::Mat& gray, double gsd) {
  auto tile = std::make_shared<OrthoTileData>();
  tile->gray = gray;
  tile->gsd_m = gsd;
  // (x, y) pixel centres -> east = -100 + gsd (x + 0.5), north = 100 - gsd (y + 0.5).
  tile->enu_from_pixel << gsd, 0, -100 + 0.5 * gsd, 0, -gsd, 100 - 0.5 * gsd;
  tile->footprint = {-100, 100 - gsd * gray.rows, -100 + gsd * gray.cols, 100};
  return tile;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct Case {
  KeyframeView view;
  cv::Matx33d enu_from_view_true;
  std::vector<cv::Point2f> px;
  std::vector<Eigen::Vector2d> truth, noisy;
};

Case MakeCase(const std::shared_ptr<const OrthoTileData>& tile) {
  Case c;
  // View at 0.1 m/px, rotated 20 degrees, over the middle of the tile.
  const double gsd = 0.1, a = 20 * M_PI / 180;
  c.enu_from_view_true = cv::Matx33d(gsd * std::cos(a), gsd * std::sin(a), -30,  //
                                     gsd * std::sin(a), -gsd * std::cos(a), 30, 0, 0, 1);
  const cv::Matx33d tile_from_enu = cv::Matx33d(1 / tile->gsd_m, 0, 100 / tile->gsd_m - 0.5,  //
                                                0, -1 / tile->gsd_m, 100 / tile->gsd_m - 0.5,
                                                0, 0, 1);
  cv::Mat view;
  cv::warpPerspective(tile->gray, view, tile_from_enu * c.enu_from_view_true, cv::Size(600, 500),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  cv::Mat lut(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) lut.at<uchar>(i) = cv::saturate_cast<uchar>(255 * std::pow(i / 255.0, 1.4));
  cv::LUT(view, lut, view);  // another exposure
  c.view.gray = view;
  c.view.rectified = true;
  c.view.gsd_m = gsd;
  c.view.enu_from_view = c.enu_from_view_true;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> ux(40, 560), uy(40, 460);
  std::normal_distribution<double> noise(0, 0.12);  // metres: ~0.6 ortho px
  for (int i = 0; i < 80; ++i) {
    const cv::Point2f p(ux(rng), uy(rng));
    const cv::Vec3d e = c.enu_from_view_true * cv::Vec3d(p.x, p.y, 1);
    c.px.push_back(p);
    c.truth.emplace_back(e[0], e[1]);
    c.noisy.push_back(c.truth.back() + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return c;
}

TEST(PointRefinementTest, RefinedOrthoPositionsAreCloserToTheTruth) {
  cv::Mat bgr = testing::SyntheticAerialTexture(1000, 1000, 17, 8), gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const auto tile = Tile(gray, 0.2);
  const Case c = MakeCase(tile);
  // The fitted model is off by 0.15 m and 0.3 degrees, as a RANSAC fit of noisy points is.
  const double d = 0.3 * M_PI / 180;
  const cv::Matx33d off(std::cos(d), -std::sin(d), 0.15, std::sin(d), std::cos(d), -0.1, 0, 0, 1);
  const RefinedPoints r = RefineOrthoPositions({tile}, {-100, -100, 100, 100}, c.view,
                                               off * c.enu_from_view_true, c.px, c.noisy, {});
  ASSERT_EQ(r.enu.size(), c.px.size());
  EXPECT_GE(r.refined_count, 60);
  std::vector<double> before, after;
  for (size_t i = 0; i < c.px.size(); ++i) {
    if (!r.refined[i]) continue;
    before.push_back((c.noisy[i] - c.truth[i]).norm());
    after.push_back((r.enu[i] - c.truth[i]).norm());
  }
  ASSERT_FALSE(after.empty());
  EXPECT_GT(Median(before), 0.1);
  std::printf("refined %d of %zu: median error %.3f -> %.3f m\n", r.refined_count, c.px.size(),
              Median(before), Median(after));
  EXPECT_LT(Median(after), 0.04);
  EXPECT_LT(Median(after), 0.3 * Median(before));
}

TEST(PointRefinementTest, FlatOrthoLeavesPointsAlone) {
  const auto tile = Tile(cv::Mat(1000, 1000, CV_8UC1, cv::Scalar(120)), 0.2);
  const Case c = MakeCase(tile);
  const RefinedPoints r = RefineOrthoPositions({tile}, {-100, -100, 100, 100}, c.view,
                                               c.enu_from_view_true, c.px, c.noisy, {});
  EXPECT_EQ(r.refined_count, 0);
  for (size_t i = 0; i < c.px.size(); ++i) EXPECT_EQ(r.enu[i], c.noisy[i]);
}

TEST(PointRefinementTest, OptionsAreValidated) {
  PointRefinementOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.search_px = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.min_zncc = 1.5;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace geoloc
