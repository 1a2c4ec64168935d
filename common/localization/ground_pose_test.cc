// Tests of ground pose estimation: the homography decomposition and PnP recover a known pose
// from exact synthetic data to well under 1 cm, outliers are trimmed, and the covariance is
// consistent with the actual errors under pixel noise (Monte Carlo Mahalanobis check).
#include "common/localization/ground_pose.h"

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
