// CameraModel: distortion inverse and pixel <-> ray round trips.
#include "tests/sim/camera_model.h"

#include <gtest/gtest.h>

namespace geoloc::sim {
namespace {

TEST(CameraModelTest, PixelRayProjectsBackToThePixel) {
  const CameraModel cam = CameraModel::Default(640, 480);
  for (double v = 0; v < 480; v += 37.3) {
    for (double u = 0; u < 640; u += 41.7) {
      Eigen::Vector2d px;
      ASSERT_TRUE(cam.Project(3.7 * cam.PixelRay(u, v), &px));
      EXPECT_NEAR(px.x(), u, 1e-6);
      EXPECT_NEAR(px.y(), v, 1e-6);
    }
  }
}

TEST(CameraModelTest, DistortionMatchesOpenCvFormula) {
  CameraModel cam = CameraModel::Default(640, 480);
  const Eigen::Vector2d d = cam.Distort({0.3, -0.2});
  const double x = 0.3, y = -0.2, r2 = x * x + y * y;
  const double radial = 1 + cam.k1 * r2 + cam.k2 * r2 * r2 + cam.k3 * r2 * r2 * r2;
  EXPECT_NEAR(d.x(), x * radial + 2 * cam.p1 * x * y + cam.p2 * (r2 + 2 * x * x), 1e-15);
  EXPECT_NEAR(d.y(), y * radial + cam.p1 * (r2 + 2 * y * y) + 2 * cam.p2 * x * y, 1e-15);
  Eigen::Vector2d px;
  EXPECT_FALSE(cam.Project({0, 0, -1}, &px));
}

TEST(CameraModelTest, YamlHasEveryKey) {
  const std::string yaml = CameraModel::Default(320, 240).ToYaml();
  for (const char* key : {"width: 320", "height: 240", "fx:", "fy:", "cx:", "cy:", "distortion: ["})
    EXPECT_NE(yaml.find(key), std::string::npos) << key;
}

}  // namespace
}  // namespace geoloc::sim
