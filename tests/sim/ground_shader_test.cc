// Cast shadows (ground_shader.h): the building part against a brute-force 3-D ray test over
// every building, on road points, and the shadowed ground is darker than the same ground lit.
#include "tests/sim/ground_shader.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace geoloc::sim {
namespace {

// Does the ray from ground point (east, north, 0) towards the sun hit any building box? Marches
// every building with an exact slab test in 3-D, in the city frame.
bool BruteForceShadow(const World& w, double east, double north, const SunLight& sun) {
  const double az = sun.azimuth_deg * M_PI / 180, el = sun.elevation_deg * M_PI / 180;
  const Eigen::Vector2d c = w.ToCity({east, north});
  const Eigen::Vector2d dh = w.ToCity({std::sin(az), std::cos(az)});  // rotation: no offset
  const Eigen::Vector3d o(c.x(), c.y(), 0), d(dh.x() * std::cos(el), dh.y() * std::cos(el),
                                              std::sin(el));
  for (const Building& b : w.buildings) {
    const Eigen::Vector3d lo(b.min_city.x(), b.min_city.y(), -1), hi(b.max_city.x(),
                                                                    b.max_city.y(), b.height_m);
    double t0 = 1e-9, t1 = 1e30;
    bool miss = false;
    for (int k = 0; k < 3 && !miss; ++k) {
      if (std::abs(d[k]) < 1e-12) {
        miss = o[k] < lo[k] || o[k] > hi[k];
        continue;
      }
      double a = (lo[k] - o[k]) / d[k], e = (hi[k] - o[k]) / d[k];
      if (a > e) std::swap(a, e);
      t0 = std::max(t0, a);
      t1 = std::min(t1, e);
      miss = t0 > t1;
    }
    if (!miss) return true;
  }
  return false;
}

TEST(GroundShaderTest, BuildingShadowsMatchABruteForceRayTest) {
  WorldOptions o;
  o.size_m = 400;
  o.streetview_spacing_m = 0;
  o.seed = 3;
  const World w = GenerateWorld(o).value();
  for (const SunLight sun : {SunLight{250, 28, 0.5}, SunLight{120, 55, 0.5}}) {
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-180, 180);
    int roads = 0, shadowed = 0, disagree = 0;
    while (roads < 3000) {
      const double e = u(rng), n = u(rng);
      if (w.BlockAt(w.ToCity({e, n})) != nullptr) continue;  // roads and sidewalks only
      ++roads;
      EXPECT_TRUE(!InBuildingShadow(w, e, n, sun) || InShadow(w, e, n, sun));
      const bool fast = InBuildingShadow(w, e, n, sun), brute = BruteForceShadow(w, e, n, sun);
      shadowed += brute;
      disagree += fast != brute;
    }
    // Roads next to buildings are partly in shadow at these elevations; the fast test agrees.
    EXPECT_GT(shadowed, 150) << "sun " << sun.azimuth_deg;
    EXPECT_LT(shadowed, 2700) << "sun " << sun.azimuth_deg;
    EXPECT_EQ(disagree, 0) << "sun " << sun.azimuth_deg << ": " << shadowed << " shadowed";
  }
}

TEST(GroundShaderTest, ShadowsDarkenTheGroundAndAreOffByDefault) {
  WorldOptions o;
  o.size_m = 300;
  o.streetview_spacing_m = 0;
  const World w = GenerateWorld(o).value();
  GroundStyle lit, shaded;
  shaded.sun = {250, 28, 0.5};
  EXPECT_EQ(ReferenceStyle(o).sun.shadow_strength, 0.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-140, 140);
  int checked = 0;
  for (int i = 0; i < 20000 && checked < 200; ++i) {
    const double e = u(rng), n = u(rng);
    EXPECT_FALSE(InShadow(w, e, n, lit.sun));
    if (!InShadow(w, e, n, shaded.sun)) continue;
    ++checked;
    const cv::Vec3f a = ShadeGround(w, e, n, lit), b = ShadeGround(w, e, n, shaded);
    EXPECT_LT(b[1], 0.6f * a[1] + 1.0f);  // green channel keeps 1 - strength
  }
  EXPECT_EQ(checked, 200);
}

// The facade of `face` of building `b` sampled at 0.1 m (u along the wall, z up from 0.3 m),
// grey, at most 16 x 12 m.
cv::Mat FacadeImage(const World& w, const Building& b, int face) {
  const FacadeStyle style = MakeFacadeStyle(w, b, face);
  const int cols = static_cast<int>(std::min(style.length_m, 16.0) / 0.1);
  const int rows = static_cast<int>((std::min(style.height_m, 12.3) - 0.3) / 0.1);
  cv::Mat grey(rows, cols, CV_32F);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const cv::Vec3f v = ShadeFacade(style, (c + 0.5) * 0.1, 0.3 + (rows - r - 0.5) * 0.1);
      grey.at<float>(r, c) = 0.114f * v[0] + 0.587f * v[1] + 0.299f * v[2];
    }
  }
  return grey;
}

// Facades are not one repeated texture: a 4 x 4 m patch of one wall, searched (normalised
// cross-correlation, gain and offset invariant) over the whole of another wall, matches it
// much worse than it matches its own wall; and a style is a pure function of the world.
TEST(GroundShaderTest, FacadesDifferFromWallToWall) {
  WorldOptions o;
  o.size_m = 300;
  o.streetview_spacing_m = 0;
  const World w = GenerateWorld(o).value();
  std::vector<cv::Mat> walls;
  for (const Building& b : w.buildings) {
    for (int face = 0; face < 4 && walls.size() < 24; ++face) {
      cv::Mat img = FacadeImage(w, b, face);
      if (img.cols >= 80 && img.rows >= 80) walls.push_back(img);
    }
  }
  ASSERT_GE(walls.size(), 20u);
  int pairs = 0, look_alike = 0;
  double worst = 0;
  for (size_t a = 0; a < walls.size(); ++a) {
    const cv::Rect roi(walls[a].cols / 2 - 20, walls[a].rows / 2 - 20, 40, 40);
    const cv::Mat patch = walls[a](roi).clone();
    cv::Mat self;
    cv::matchTemplate(walls[a], patch, self, cv::TM_CCOEFF_NORMED);
    double self_max;
    cv::minMaxLoc(self, nullptr, &self_max);
    EXPECT_GT(self_max, 0.999);
    for (size_t b = 0; b < walls.size(); ++b) {
      if (b == a) continue;
      cv::Mat score;
      cv::matchTemplate(walls[b], patch, score, cv::TM_CCOEFF_NORMED);
      double best;
      cv::minMaxLoc(score, nullptr, &best);
      ++pairs;
      look_alike += best > 0.9;
      worst = std::max(worst, best);
    }
  }
  // The single window pattern every wall had before (issue 11) put 400 of these 552 pairs above
  // 0.9 (worst 0.998); the per-wall styles: 0 (worst 0.85).
  EXPECT_LT(look_alike, pairs / 20) << look_alike << " of " << pairs << " pairs, worst " << worst;
  const Building& b = w.buildings.front();
  const cv::Mat again = FacadeImage(w, b, 0);
  EXPECT_EQ(cv::norm(again, FacadeImage(GenerateWorld(o).value(), b, 0), cv::NORM_INF), 0.0);
  const cv::Mat other = FacadeImage(w, b, 1);
  const cv::Rect common(0, 0, std::min(again.cols, other.cols), std::min(again.rows, other.rows));
  EXPECT_GT(cv::norm(again(common), other(common), cv::NORM_L1), 0.0);
}

}  // namespace
}  // namespace geoloc::sim
