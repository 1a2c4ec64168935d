// World generation invariants: determinism, marker geometry, buildings off the roads.
#include "tests/sim/world.h"

#include <gtest/gtest.h>

#include "tests/sim/ground_shader.h"

namespace geoloc::sim {
namespace {

WorldOptions Small() {
  WorldOptions o;
  o.size_m = 300;
  o.streetview_spacing_m = 0;
  return o;
}

TEST(WorldTest, SameSeedSameWorldOtherSeedOtherWorld) {
  const World a = GenerateWorld(Small()).value(), b = GenerateWorld(Small()).value();
  ASSERT_EQ(a.buildings.size(), b.buildings.size());
  ASSERT_EQ(a.vehicles.size(), b.vehicles.size());
  for (size_t i = 0; i < a.buildings.size(); ++i) {
    EXPECT_EQ(a.buildings[i].min_city, b.buildings[i].min_city);
    EXPECT_EQ(a.buildings[i].top_z, b.buildings[i].top_z);
  }
  WorldOptions o = Small();
  o.seed = 5;
  const World c = GenerateWorld(o).value();
  EXPECT_NE(a.city_rotation_rad, c.city_rotation_rad);
}

TEST(WorldTest, OriginAndTargetMarkersAre16mApartOnTheGround) {
  const World w = GenerateWorld(Small()).value();
  const Marker* o = nullptr;
  const Marker* t = nullptr;
  for (const Marker& m : w.markers) {
    if (m.role == "origin") o = &m;
    if (m.role == "target") t = &m;
    EXPECT_NEAR(m.center_enu.z(), w.terrain.Height(m.center_enu.x(), m.center_enu.y()) + 0.01, 1e-9);
  }
  ASSERT_TRUE(o && t);
  EXPECT_NEAR((o->center_enu - t->center_enu).head<2>().norm(), 16.0, 1e-9);
}

TEST(WorldTest, BuildingsStayInsideTheirBlocksAndLandmarksExist) {
  const World w = GenerateWorld(Small()).value();
  EXPECT_GT(w.buildings.size(), 10u);
  EXPECT_GE(w.landmarks.size(), 3u);
  for (const Block& b : w.blocks) {
    for (int i : b.buildings) {
      const Building& x = w.buildings[i];
      EXPECT_GE(x.min_city.x(), b.min_city.x());
      EXPECT_LE(x.max_city.y(), b.max_city.y());
      EXPECT_GT(x.top_z - x.base_z, x.height_m);
    }
  }
  EXPECT_TRUE(GenerateWorld(WorldOptions{.size_m = 5}).status().code() == absl::StatusCode::kInvalidArgument);
}

TEST(WorldTest, GroundTextureIsNotFlat) {
  const World w = GenerateWorld(Small()).value();
  const cv::Mat g = RasterizeGround(w, -50, 50, 0.25, 400, 400, GroundStyle{});
  cv::Scalar mean, stddev;
  cv::meanStdDev(g, mean, stddev);
  EXPECT_GT(stddev[0], 15.0);
  // Local texture (not a checkerboard of flat patches): neighbouring pixels differ.
  cv::Mat diff;
  cv::absdiff(g(cv::Rect(0, 0, 399, 400)), g(cv::Rect(1, 0, 399, 400)), diff);
  EXPECT_GT(cv::mean(diff)[1], 2.0);
}

TEST(WorldTest, MovingVehiclesMoveAlongTheirTrack) {
  const World w = GenerateWorld(Small()).value();
  int moving = 0;
  for (const Vehicle& v : w.vehicles) {
    if (!v.moving) continue;
    ++moving;
    Eigen::Vector2d a, b;
    double ya, yb;
    v.PoseAt(0, &a, &ya);
    v.PoseAt(1, &b, &yb);
    const double d = (b - a).norm();
    EXPECT_TRUE(std::abs(d - v.speed_mps) < 1e-9 || d > v.track_length_m - 2 * v.speed_mps);
  }
  EXPECT_GT(moving, 0);
}

}  // namespace
}  // namespace geoloc::sim
