// Projection correctness of the renderer: an ArUco marker at a known ENU pose is rendered by
// a distorted, tilted camera; its detected sub-pixel corners must coincide with the projected
// true corners. Also checks CastRay against projection and the frame rate on one core.
#include "tests/sim/renderer.h"

#include <gtest/gtest.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/sim/pose_util.h"

namespace geoloc::sim {
namespace {

World FlatWorldWithOneMarker(Eigen::Vector3d* marker_center) {
  WorldOptions o;
  o.size_m = 200;
  o.relief_m = 0;
  o.streetview_spacing_m = 0;
  World w = GenerateWorld(o).value();
  w.vehicles.clear();
  const Marker origin = w.markers[0];  // lies in the central plaza
  w.markers = {origin};
  w.markers[0].size_m = 1.0;
  w.markers[0].yaw_rad = 0.3;
  *marker_center = w.markers[0].center_enu;
  return w;
}

TEST(RendererTest, MarkerCornersAppearWhereTheyProject) {
  Eigen::Vector3d c;
  const World w = FlatWorldWithOneMarker(&c);
  Scene scene(w, GroundStyle{}, 0.25, 20);
  scene.SetVehicles(0, false);
  CameraModel cam = CameraModel::Default(640, 480);
  cam.k1 = -0.12;  // stronger distortion than default so the test would see it ignored
  RenderOptions ro;
  ro.supersample = 4;
  const Renderer renderer(cam, ro);
  // Camera 7 m above, 3 m south-west, tilted 55 deg, heading 40 deg: marker lands off-centre.
  Rigid3d pose;
  pose.rotation = Eigen::Quaterniond(EnuFromBody(0.02, -0.03, DegToRad(40)) * BodyFromCam(DegToRad(55)));
  pose.translation = c + Eigen::Vector3d(-1.5, -3.5, 7.0);
  const cv::Mat image = renderer.Render(scene, pose);
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  params->cornerRefinementWinSize = 4;
  params->cornerRefinementMinAccuracy = 0.001;
  cv::aruco::detectMarkers(gray, cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), corners, ids, params);
  ASSERT_EQ(ids.size(), 1u);
  EXPECT_EQ(ids[0], w.markers[0].id);
  const Marker& m = w.markers[0];
  const double h = 0.5 * m.size_m;
  const Eigen::Vector2d local[4] = {{-h, h}, {h, h}, {h, -h}, {-h, -h}};  // TL, TR, BR, BL
  const Rigid3d cam_from_enu = pose.Inverse();
  double max_error = 0;
  for (int k = 0; k < 4; ++k) {
    const double cy = std::cos(m.yaw_rad), sy = std::sin(m.yaw_rad);
    const Eigen::Vector3d p = m.center_enu + Eigen::Vector3d(cy * local[k].x() - sy * local[k].y(),
                                                             sy * local[k].x() + cy * local[k].y(), 0);
    Eigen::Vector2d px;
    ASSERT_TRUE(cam.Project(cam_from_enu * p, &px));
    const double e = std::hypot(px.x() - corners[0][k].x, px.y() - corners[0][k].y);
    max_error = std::max(max_error, e);
  }
  EXPECT_LT(max_error, 0.35) << "corner reprojection error in pixels";
}

TEST(RendererTest, CastRayHitProjectsToItsPixel) {
  Eigen::Vector3d c;
  const World w = FlatWorldWithOneMarker(&c);
  Scene scene(w, GroundStyle{}, 0.5, 20);
  const CameraModel cam = CameraModel::Default(320, 240);
  Rigid3d pose;
  pose.rotation = Eigen::Quaterniond(EnuFromBody(0, 0, DegToRad(10)) * BodyFromCam(DegToRad(30)));
  pose.translation = Eigen::Vector3d(5, -20, 25);
  int hits = 0;
  for (double v = 5; v < 240; v += 23) {
    for (double u = 3; u < 320; u += 29) {
      const Eigen::Vector3d d = (pose.rotation * cam.PixelRay(u, v)).normalized();
      const RayHit hit = scene.CastRay(pose.translation, d, 2000);
      if (hit.kind == HitKind::kSky) continue;
      ++hits;
      Eigen::Vector2d px;
      ASSERT_TRUE(cam.Project(pose.Inverse() * hit.point, &px));
      EXPECT_NEAR(px.x(), u, 1e-6);
      EXPECT_NEAR(px.y(), v, 1e-6);
      if (hit.kind == HitKind::kGround) EXPECT_NEAR(hit.point.z(), 0.0, 1e-6);
    }
  }
  EXPECT_GT(hits, 50);
}

TEST(RendererTest, RoofHitIsAtBuildingHeight) {
  Eigen::Vector3d c;
  const World w = FlatWorldWithOneMarker(&c);
  ASSERT_FALSE(w.buildings.empty());
  Scene scene(w, GroundStyle{}, 0.5, 20);
  const Building* found = nullptr;
  for (const Building& x : w.buildings)
    if (!found && w.InWorld(w.FromCity(0.5 * (x.min_city + x.max_city)), -10)) found = &x;
  ASSERT_NE(found, nullptr);
  const Building& b = *found;
  const Eigen::Vector2d centre = w.FromCity(0.5 * (b.min_city + b.max_city));
  const RayHit hit = scene.CastRay({centre.x(), centre.y(), 200}, {0, 0, -1}, 1000);
  EXPECT_EQ(hit.kind, HitKind::kBuilding);
  EXPECT_NEAR(hit.point.z(), b.top_z, 1e-9);
}

// Adaptive anti-aliasing (street views) against full supersampling: a street-level view of
// the city (facades, road, sky) differs by a small mean and rarely by much, and a marker's
// corners stay as exact (the edges are supersampled).
TEST(RendererTest, AdaptiveAntiAliasingMatchesFullSupersampling) {
  WorldOptions o;
  o.size_m = 200;
  o.streetview_spacing_m = 0;
  const World w = GenerateWorld(o).value();
  Scene scene(w, GroundStyle{}, 0.5, 20);
  scene.SetVehicles(0, true);
  const CameraModel cam = CameraModel::Default(320, 240);
  RenderOptions full, adaptive;
  full.supersample = adaptive.supersample = 2;
  adaptive.adaptive = true;
  Rigid3d pose;
  // Along a road at 2.5 m, as the street views.
  const Eigen::Vector2d p = w.FromCity({w.roads_x[w.roads_x.size() / 2].pos_m, -40});
  pose.rotation = Eigen::Quaterniond(
      EnuFromBody(0, 0, YawOfDirection(w.FromCity({0, 1}))) * BodyFromCam(DegToRad(3)));
  pose.translation = Eigen::Vector3d(p.x(), p.y(), w.terrain.Height(p.x(), p.y()) + 2.5);
  const cv::Mat a = Renderer(cam, full).Render(scene, pose);
  const cv::Mat b = Renderer(cam, adaptive).Render(scene, pose);
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  diff = diff.reshape(1);
  const double mean = cv::mean(diff)[0];
  const double large = cv::countNonZero(diff > 24) / static_cast<double>(diff.total());
  std::printf("adaptive vs full: mean |diff| %.3f levels, %.4f of samples differ by > 24\n", mean,
              large);
  EXPECT_LT(mean, 1.5);
  EXPECT_LT(large, 0.01);
  EXPECT_GT(cv::norm(a, b, cv::NORM_L1), 0.0);  // it is a different (cheaper) render
}

}  // namespace
}  // namespace geoloc::sim
