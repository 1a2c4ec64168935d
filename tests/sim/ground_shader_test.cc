// Cast shadows (ground_shader.h): the building part against a brute-force 3-D ray test over
// every building, on road points, and the shadowed ground is darker than the same ground lit.
#include "tests/sim/ground_shader.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace geoloc::sim
