// Tests of object geolocation: DBSCAN against hand-made clusters, the per-track estimate keeps
// the largest cluster with the right centre and PCA axes, ground points of pixels through a
// pose (OML) and the ODL baseline's sensitivity to a GNSS error, and change-driven reporting.
#include "engine/localization/object_geolocator.h"

#include <random>

#include <Eigen/Geometry>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

CameraModel Camera() {
  CameraModel camera;
  camera.K = cv::Matx33d(1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1);
  camera.width = 1280;
  camera.height = 720;
  return camera;
}

Rigid3d Nadir(double east, double north, double up) {
  const Eigen::Matrix3d down = (Eigen::Matrix3d() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished();
  return Rigid3d(Eigen::Quaterniond(down), Eigen::Vector3d(east, north, up));
}

TEST(DbscanTest, FindsClustersAndNoise) {
  std::vector<Eigen::Vector2d> points = {{0, 0},   {1, 0},   {0, 1},   {1, 1},  // cluster A
                                         {20, 20}, {21, 20}, {20, 21},          // cluster B
                                         {50, 50},                              // noise
                                         {3.5, 1}};                             // border of A
  const std::vector<int> label = Dbscan(points, 2.6, 3);
  for (int i = 1; i < 4; ++i) EXPECT_EQ(label[i], label[0]);
  EXPECT_EQ(label[8], label[0]);
  EXPECT_EQ(label[5], label[4]);
  EXPECT_EQ(label[6], label[4]);
  EXPECT_NE(label[4], label[0]);
  EXPECT_GE(label[0], 0);
  EXPECT_EQ(label[7], -1);
  EXPECT_TRUE(Dbscan({}, 1, 3).empty());
  EXPECT_EQ(Dbscan({{0, 0}}, 1, 3)[0], -1);
}

TEST(ObjectGeolocatorTest, LargestClusterCentreAndAxes) {
  ObjectGeolocator geolocator;
  std::mt19937 rng(3);
  std::normal_distribution<double> along(0, 0.8), across(0, 0.2);
  const Eigen::Vector2d axis = Eigen::Vector2d(1, 1).normalized(), normal(-axis.y(), axis.x());
  for (int i = 0; i < 60; ++i) {
    ObjectObservation o;
    o.track_id = 7;
    o.class_name = "car";
    const Eigen::Vector2d p = Eigen::Vector2d(10, 20) + along(rng) * axis + across(rng) * normal;
    o.point_enu = Eigen::Vector3d(p.x(), p.y(), 1.0);
    o.sigma_m = 0.3;
    geolocator.Add(o);
  }
  for (int i = 0; i < 15; ++i) {  // a wrong registration's worth of far-away points
    ObjectObservation o;
    o.track_id = 7;
    o.point_enu = Eigen::Vector3d(40 + i * 0.1, -5, 1.0);
    o.sigma_m = 0.3;
    geolocator.Add(o);
  }
  auto e = geolocator.Estimate(7);
  ASSERT_TRUE(e.has_value());
  EXPECT_EQ(e->observations, 75);
  EXPECT_EQ(e->inliers, 60);
  EXPECT_EQ(e->class_name, "car");
  EXPECT_LT((e->position_enu.head<2>() - Eigen::Vector2d(10, 20)).norm(), 0.25);
  EXPECT_NEAR(e->position_enu.z(), 1.0, 1e-9);
  EXPECT_GT(std::abs(e->major_axis.dot(axis)), 0.97);
  EXPECT_NEAR(e->major_sigma_m, 0.8, 0.2);
  EXPECT_NEAR(e->minor_sigma_m, 0.2, 0.07);
  EXPECT_GT(e->sigma_m, 0.1);  // floor
  EXPECT_LT(e->sigma_m, 0.3);
  EXPECT_FALSE(geolocator.Estimate(8).has_value());
}

TEST(ObjectGeolocatorTest, GroundPointsOmlVersusOdl) {
  const CameraModel camera = Camera();
  const Rigid3d truth = Nadir(100, 50, 42);
  FlatTerrain ground(2.0);
  auto centre = GroundPointFromPose(truth, camera, {639.5, 359.5}, ground);
  ASSERT_TRUE(centre.has_value());
  EXPECT_LT((*centre - Eigen::Vector3d(100, 50, 2)).norm(), 1e-3);
  auto corner = GroundPointFromPose(truth, camera, {1279.5, 719.5}, ground);
  ASSERT_TRUE(corner.has_value());
  EXPECT_NEAR(corner->x(), 100 + 40 * 0.64, 2e-3);  // 640 px * 40 m / 1000 px
  EXPECT_NEAR(corner->y(), 50 - 40 * 0.36, 2e-3);   // image down = south
  // ODL with a GNSS error of (5, -3) m moves the object by the same amount; OML through a
  // registration (here the true pose) does not.
  Rigid3d gnss = truth;
  gnss.translation += Eigen::Vector3d(5, -3, 0);
  auto odl = GroundPointFromPose(gnss, camera, {900, 200}, ground);
  OrthoRegistration registration;
  registration.success = true;
  registration.enu_from_cam = truth;
  registration.ground_up_m = 2.0;
  auto oml = GroundPointThroughRegistration(registration, camera, {900, 200}, nullptr);
  auto exact = GroundPointFromPose(truth, camera, {900, 200}, ground);
  ASSERT_TRUE(odl && oml && exact);
  EXPECT_LT((*oml - *exact).norm(), 1e-6);
  EXPECT_NEAR((*odl - *exact).head<2>().norm(), std::hypot(5, 3), 1e-3);
  registration.success = false;
  EXPECT_FALSE(GroundPointThroughRegistration(registration, camera, {900, 200}, nullptr));
  // A pixel above the horizon of a camera looking at it sideways has no ground point.
  const Rigid3d level(Eigen::Quaterniond(Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX())),
                      Eigen::Vector3d(0, 0, 10));
  EXPECT_FALSE(GroundPointFromPose(level, camera, {639.5, 100}, ground).has_value());
}

TEST(ObjectGeolocatorTest, AddDetectionsAndChangeDrivenReports) {
  const CameraModel camera = Camera();
  OrthoRegistration registration;
  registration.success = true;
  registration.enu_from_cam = Nadir(0, 0, 40);
  registration.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-4;
  ObjectGeolocator geolocator;
  DetectionBox box;
  box.track_id = 3;
  box.class_name = "car";
  box.x_min_px = 600, box.x_max_px = 680, box.y_min_px = 340, box.y_max_px = 380;
  EXPECT_EQ(geolocator.AddDetections(registration, camera, {box}, nullptr), 1);
  auto first = geolocator.TakeIfChanged(3);
  ASSERT_TRUE(first.has_value());
  // Nadir: the box centre (640, 360) is ~0 m from the camera's ground point.
  EXPECT_LT(first->position_enu.head<2>().norm(), 0.05);
  EXPECT_FALSE(geolocator.TakeIfChanged(3).has_value());  // unchanged
  box.x_min_px += 500, box.x_max_px += 500;               // 20 m east
  for (int i = 0; i < 5; ++i) geolocator.AddDetections(registration, camera, {box}, nullptr);
  EXPECT_TRUE(geolocator.TakeIfChanged(3).has_value());
  EXPECT_EQ(geolocator.TrackIds(), std::vector<uint64_t>{3});
  // Contact points.
  EXPECT_EQ(ContactPixel(box, GroundContact::kBottomCentre, true), cv::Point2d(1140, 380));
  EXPECT_EQ(ContactPixel(box, GroundContact::kAuto, true), cv::Point2d(1140, 360));
  EXPECT_EQ(ContactPixel(box, GroundContact::kAuto, false), cv::Point2d(1140, 380));
  ObjectGeolocatorOptions bad;
  bad.dbscan_eps_m = 0;
  EXPECT_FALSE(bad.Validate().ok());
}

// The observation sigma from the pose covariance against Monte Carlo: poses drawn from the
// registration's 6-DoF covariance (a 25 deg oblique camera, 3 m of height sigma as when the
// height came from GNSS, 0.3 deg of rotation), each detection's ray cast onto the ground; the
// propagated per-axis variance matches the sampled one within 10 %. Then the weighted centre:
// a track seen once by a poor registration (5 m off) and four times by good ones lands nearer
// the good ones than the plain mean does.
TEST(ObjectGeolocatorTest, PoseCovarianceCarriedToTheGroundPoint) {
  const CameraModel camera = Camera();
  OrthoRegistration registration;
  registration.success = true;
  registration.enu_from_cam = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(25 * M_PI / 180, Eigen::Vector3d::UnitX())) *
          Nadir(0, 0, 0).rotation,
      Eigen::Vector3d(10, -5, 40));
  Eigen::Matrix<double, 6, 1> sd;
  sd << 0.2, 0.15, 3.0, 0.3 * M_PI / 180, 0.3 * M_PI / 180, 0.2 * M_PI / 180;
  Eigen::Matrix<double, 6, 6> cov = sd.cwiseAbs2().asDiagonal();
  cov(0, 4) = cov(4, 0) = 0.5 * sd(0) * sd(4);  // some coupling
  registration.covariance = cov;
  DetectionBox box;
  box.track_id = 1;
  box.x_min_px = 900, box.x_max_px = 960, box.y_min_px = 150, box.y_max_px = 190;
  ObjectGeolocatorOptions options;
  options.pixel_sigma_px = 1e-6;
  options.min_sigma_m = 0;
  const FlatTerrain ground(0.0);
  ObjectGeolocator geolocator(options);
  ASSERT_EQ(geolocator.AddDetections(registration, camera, {box}, &ground), 1);
  const std::optional<ObjectEstimate> one = geolocator.Estimate(1);
  ASSERT_TRUE(one.has_value());
  const double propagated_var = one->sigma_m * one->sigma_m;  // one observation, no floor

  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(cov);
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  const std::optional<Eigen::Vector3d> centre =
      ObjectGroundPoint(registration.enu_from_cam, camera, box, ground, options);
  ASSERT_TRUE(centre.has_value());
  Eigen::Matrix2d sampled = Eigen::Matrix2d::Zero();
  const int kSamples = 20000;
  for (int i = 0; i < kSamples; ++i) {
    Eigen::Matrix<double, 6, 1> z;
    for (int k = 0; k < 6; ++k) z(k) = n01(rng);
    const Eigen::Matrix<double, 6, 1> d = llt.matrixL() * z;
    Rigid3d pose = registration.enu_from_cam;
    pose.translation += d.head<3>();
    pose.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(d.tail<3>().norm(),
                                                         d.tail<3>().normalized())) *
                    pose.rotation;
    const std::optional<Eigen::Vector3d> p = ObjectGroundPoint(pose, camera, box, ground, options);
    ASSERT_TRUE(p.has_value());
    const Eigen::Vector2d e = p->head<2>() - centre->head<2>();
    sampled += e * e.transpose() / kSamples;
  }
  const double sampled_var = 0.5 * sampled.trace();
  EXPECT_NEAR(propagated_var / sampled_var, 1.0, 0.10)
      << "propagated " << propagated_var << " sampled " << sampled_var;
  // The height sigma dominates for this tilted ray: far more than the 0.25 m of position alone.
  EXPECT_GT(std::sqrt(propagated_var), 1.0);

  // Weighted centre: four good observations near (0, 0), one poor one 3 m east.
  ObjectGeolocator weighted(options);
  ObjectGeolocatorOptions plain_options = options;
  plain_options.propagate_pose_covariance = false;
  ObjectGeolocator plain(plain_options);
  for (int i = 0; i < 5; ++i) {
    ObjectObservation o;
    o.track_id = 2;
    o.point_enu = i < 4 ? Eigen::Vector3d(0.05 * i, 0, 0) : Eigen::Vector3d(3, 0, 0);
    o.sigma_m = i < 4 ? 0.2 : 2.0;
    weighted.Add(o);
    plain.Add(o);
  }
  EXPECT_LT(weighted.Estimate(2)->position_enu.x(), 0.2);
  EXPECT_NEAR(plain.Estimate(2)->position_enu.x(), (0.3 + 3) / 5, 1e-9);
}

}  // namespace
}  // namespace geoloc
