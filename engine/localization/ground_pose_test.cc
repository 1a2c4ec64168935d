// Tests of ground pose estimation: the homography decomposition and PnP recover a known pose
// from exact synthetic data to well under 1 cm, outliers are trimmed, and the covariance is
// consistent with the actual errors under pixel noise (Monte Carlo Mahalanobis check).
#include "engine/localization/ground_pose.h"

#include <random>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

CameraModel Camera(bool distorted) {
  CameraModel camera;
  camera.K = cv::Matx33d(1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1);
  camera.width = 1280;
  camera.height = 720;
  if (distorted) camera.dist = (cv::Mat_<double>(1, 5) << -0.08, 0.02, 0.0005, -0.0003, 0);
  return camera;
}

// Camera at (east, north, up) looking down, yawed and tilted by a few degrees.
Rigid3d Pose(double east, double north, double up, double yaw_deg, double tilt_deg) {
  const Eigen::Matrix3d down = (Eigen::Matrix3d() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished();
  const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitX()) *
                            down;
  return Rigid3d(Eigen::Quaterniond(r), Eigen::Vector3d(east, north, up));
}

cv::Point2d ProjectPoint(const Rigid3d& enu_from_cam, const Eigen::Vector3d& p,
                         const CameraModel& camera) {
  const Eigen::Vector3d c = enu_from_cam.Inverse() * p;
  std::vector<cv::Point3d> object = {{c.x(), c.y(), c.z()}};
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(camera.K), camera.dist,
                    image);
  return image[0];
}

// Ground points visible in the image on gently rolling terrain (heights up to 1.5 m).
void MakePoints(const Rigid3d& pose, const CameraModel& camera, int n, std::mt19937* rng,
                std::vector<cv::Point2d>* pixels, std::vector<Eigen::Vector3d>* points) {
  std::uniform_real_distribution<double> offset(-25, 25);
  while (static_cast<int>(points->size()) < n) {
    const double e = pose.translation.x() + offset(*rng), nn = pose.translation.y() + offset(*rng);
    const Eigen::Vector3d p(e, nn, 1.5 * std::sin(e / 7) * std::cos(nn / 9));
    const cv::Point2d px = ProjectPoint(pose, p, camera);
    if (px.x < 0 || px.y < 0 || px.x > camera.width - 1 || px.y > camera.height - 1) continue;
    pixels->push_back(px);
    points->push_back(p);
  }
}

double AngleDeg(const Rigid3d& a, const Rigid3d& b) {
  return a.rotation.angularDistance(b.rotation) * 180 / M_PI;
}

TEST(GroundPoseTest, HomographyDecompositionIsExact) {
  const CameraModel camera = Camera(false);
  const Rigid3d truth = Pose(120.5, -43.25, 47.0, 37, 12);
  // image_from_ground for the plane up = 3: K [r1 r2 (t + 3 r3)] of cam_from_enu.
  const Rigid3d cam_from_enu = truth.Inverse();
  const Eigen::Matrix3d r = cam_from_enu.rotation.toRotationMatrix();
  Eigen::Matrix3d m;
  m.col(0) = r.col(0);
  m.col(1) = r.col(1);
  m.col(2) = cam_from_enu.translation + 3.0 * r.col(2);
  Eigen::Matrix3d k;
  k << 1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1;
  const Eigen::Matrix3d h = -2.5 * k * m;  // any scale, even negative
  cv::Matx33d hm;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) hm(i, j) = h(i, j);
  auto pose = PoseFromGroundHomography(hm, camera.K, 3.0);
  ASSERT_TRUE(pose.ok()) << pose.status();
  EXPECT_LT((pose->translation - truth.translation).norm(), 1e-6);
  EXPECT_LT(AngleDeg(*pose, truth), 1e-6);
  EXPECT_FALSE(PoseFromGroundHomography(cv::Matx33d::zeros(), camera.K, 0).ok());
}

TEST(GroundPoseTest, PnpOnExactGroundPointsIsBelowOneCentimetre) {
  std::mt19937 rng(5);
  for (bool distorted : {false, true}) {
    const CameraModel camera = Camera(distorted);
    const Rigid3d truth = Pose(-310.0, 845.0, 38.0, 205, 8);
    std::vector<cv::Point2d> pixels;
    std::vector<Eigen::Vector3d> points;
    MakePoints(truth, camera, 60, &rng, &pixels, &points);
    auto pose = EstimateGroundPose(pixels, points, camera);
    ASSERT_TRUE(pose.ok()) << pose.status();
    EXPECT_LT((pose->enu_from_cam.translation - truth.translation).norm(), 0.01);
    EXPECT_LT(AngleDeg(pose->enu_from_cam, truth), 0.01);
    EXPECT_EQ(pose->inliers.size(), 60u);
    EXPECT_LT(pose->rms_px, 1e-3);
  }
}

TEST(GroundPoseTest, TrimsOutliersAndCovarianceMatchesErrors) {
  const CameraModel camera = Camera(true);
  const Rigid3d truth = Pose(10.0, 20.0, 40.0, 90, 5);
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, 0.7);
  std::uniform_real_distribution<double> wild(-60, 60);
  double mahalanobis_sum = 0;
  const int trials = 40;
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<cv::Point2d> pixels;
    std::vector<Eigen::Vector3d> points;
    MakePoints(truth, camera, 150, &rng, &pixels, &points);
    for (size_t i = 0; i < pixels.size(); ++i) {
      pixels[i] += cv::Point2d(noise(rng), noise(rng));
      if (i % 10 == 0) pixels[i] += cv::Point2d(wild(rng) + 20, wild(rng) - 20);  // 10 %
    }
    auto pose = EstimateGroundPose(pixels, points, camera);
    ASSERT_TRUE(pose.ok()) << pose.status();
    EXPECT_GE(pose->inliers.size(), 130u);
    EXPECT_NEAR(pose->sigma_px, 0.7, 0.2);
    Eigen::Matrix<double, 6, 1> error;
    error.head<3>() = pose->enu_from_cam.translation - truth.translation;
    const Eigen::AngleAxisd d(pose->enu_from_cam.rotation * truth.rotation.inverse());
    error.tail<3>() = d.angle() * d.axis();
    EXPECT_LT(error.head<3>().norm(), 0.3);
    mahalanobis_sum += error.dot(pose->covariance.inverse() * error);
  }
  // E[chi^2_6] = 6; allow for the trimming and the small sample.
  EXPECT_GT(mahalanobis_sum / trials, 2.5);
  EXPECT_LT(mahalanobis_sum / trials, 12.0);
}

TEST(GroundPoseTest, SplitTiltYawSeparatesHeadingFromTilt) {
  const Rigid3d base = Pose(0, 0, 40, 30, 4);
  // A pure heading change about ENU up: no tilt, the signed yaw.
  const Eigen::Quaterniond yawed =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ())) * base.rotation;
  Eigen::Vector2d tilt;
  double yaw = 0;
  SplitTiltYaw(yawed, base.rotation, &tilt, &yaw);
  EXPECT_NEAR(yaw, 0.2, 1e-12);
  EXPECT_LT(tilt.norm(), 1e-12);
  // 180 degrees of heading (a consumer gimbal's wrong yaw) plus 1 degree of tilt about east.
  const Eigen::Quaterniond flipped =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitX())) *
      base.rotation;
  SplitTiltYaw(flipped, base.rotation, &tilt, &yaw);
  EXPECT_NEAR(std::abs(yaw), M_PI, 1e-9);
  EXPECT_NEAR(tilt.norm(), M_PI / 180, 1e-9);
}

// Flat ground seen over a small part of the image (a low-texture scene: 14 features within
// +-6 m of the nadir point at 40 m): a tilt error and a position error explain the pixels almost
// equally well, so the unconstrained PnP trades one for the other. A correct tilt prior
// (0.5 deg, the prior itself drawn with that error) must cut the position error, a prior whose
// heading is 180 degrees wrong but declared unknown must help just as much, and the 95 %
// ellipse of the marginal horizontal covariance must contain the truth 88-98 % of the time.
TEST(GroundPoseTest, TiltPriorCutsFlatScenePositionErrorAndCovarianceCovers) {
  const CameraModel camera = Camera(true);
  std::mt19937 rng(21);
  std::normal_distribution<double> noise(0, 0.7), prior_noise(0, 0.5 * M_PI / 180);
  std::uniform_real_distribution<double> offset(-6, 6);
  const int trials = 300;
  double error_free = 0, error_prior = 0, error_flipped = 0;
  int inside_prior = 0, inside_free = 0, inside_flipped = 0;
  auto horizontal_nees = [](const GroundPose& pose, const Rigid3d& truth) {
    const Eigen::Vector2d e = (pose.enu_from_cam.translation - truth.translation).head<2>();
    return e.dot(pose.covariance.topLeftCorner<2, 2>().inverse() * e);
  };
  for (int trial = 0; trial < trials; ++trial) {
    const Rigid3d truth = Pose(5.0 * trial, -3.0 * trial, 40.0, 7.0 * trial, 3);
    std::vector<cv::Point2d> pixels;
    std::vector<Eigen::Vector3d> points;
    const Eigen::Vector3d ray = truth.rotation * Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d nadir = truth.translation - truth.translation.z() / ray.z() * ray;
    while (points.size() < 14) {
      const Eigen::Vector3d p(nadir.x() + offset(rng), nadir.y() + offset(rng), 0);
      const cv::Point2d px = ProjectPoint(truth, p, camera);
      if (px.x < 0 || px.y < 0 || px.x > camera.width - 1 || px.y > camera.height - 1) continue;
      pixels.push_back(px + cv::Point2d(noise(rng), noise(rng)));
      points.push_back(p);
    }
    const Eigen::Quaterniond prior =
        Eigen::Quaterniond(Eigen::AngleAxisd(prior_noise(rng), Eigen::Vector3d::UnitX()) *
                           Eigen::AngleAxisd(prior_noise(rng), Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(prior_noise(rng), Eigen::Vector3d::UnitZ())) *
        truth.rotation;
    GroundPoseOptions free_options;
    auto free_pose = EstimateGroundPose(pixels, points, camera, free_options);
    GroundPoseOptions prior_options;
    prior_options.prior_enu_from_cam = prior;
    prior_options.prior_sigma_rad = 0.5 * M_PI / 180;
    auto prior_pose = EstimateGroundPose(pixels, points, camera, prior_options);
    GroundPoseOptions flipped_options = prior_options;
    flipped_options.prior_enu_from_cam =
        Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())) * prior;
    flipped_options.prior_yaw_sigma_rad = M_PI;  // heading unknown
    auto flipped_pose = EstimateGroundPose(pixels, points, camera, flipped_options);
    ASSERT_TRUE(free_pose.ok() && prior_pose.ok() && flipped_pose.ok());
    error_free += (free_pose->enu_from_cam.translation - truth.translation).head<2>().norm();
    error_prior += (prior_pose->enu_from_cam.translation - truth.translation).head<2>().norm();
    error_flipped += (flipped_pose->enu_from_cam.translation - truth.translation).head<2>().norm();
    inside_free += horizontal_nees(*free_pose, truth) <= 5.991;
    inside_prior += horizontal_nees(*prior_pose, truth) <= 5.991;
    inside_flipped += horizontal_nees(*flipped_pose, truth) <= 5.991;
    // The flipped prior's heading is ignored: the estimate keeps the true heading.
    EXPECT_LT(AngleDeg(flipped_pose->enu_from_cam, truth), 3.0);
  }
  error_free /= trials, error_prior /= trials, error_flipped /= trials;
  std::printf(
      "flat scene, 14 points: mean horizontal error without prior %.3f m, tilt prior %.3f m, "
      "180-deg-wrong yaw (unknown) %.3f m; 95 %% ellipse coverage %.1f / %.1f / %.1f %%\n",
      error_free, error_prior, error_flipped, 100.0 * inside_free / trials,
      100.0 * inside_prior / trials, 100.0 * inside_flipped / trials);
  EXPECT_LT(error_prior, 0.6 * error_free);
  EXPECT_LT(error_flipped, 0.6 * error_free);
  for (int inside : {inside_free, inside_prior, inside_flipped}) {
    EXPECT_GE(inside, 0.88 * trials);
    EXPECT_LE(inside, 0.98 * trials);
  }
}

TEST(GroundPoseTest, RefusesTooFewOrMismatchedPoints) {
  const CameraModel camera = Camera(false);
  std::vector<cv::Point2d> pixels(5);
  std::vector<Eigen::Vector3d> points(5, Eigen::Vector3d::Zero());
  EXPECT_EQ(EstimateGroundPose(pixels, points, camera).status().code(),
            absl::StatusCode::kInvalidArgument);
  points.pop_back();
  EXPECT_EQ(EstimateGroundPose(pixels, points, camera).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc
