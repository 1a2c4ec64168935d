// Client detection tracks by ray convergence: noise-free boxes meet at the truth (the closed
// form), noisy ones at the brute-force minimum of the squared angular residuals, the covariance
// against Monte Carlo with correlated pose errors, near-parallel rays and too few keyframes
// refused, tracker switches rejected as outliers, the update rule, bad input.
#include "engine/localization/markers/track_rays.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

namespace geoloc {
namespace {

constexpr double kDeg = M_PI / 180;

CameraModel Camera() {
  CameraModel c;
  c.K = cv::Matx33d(500, 0, 320, 0, 500, 240, 0, 0, 1);
  c.dist = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
  c.width = 640;
  c.height = 480;
  return c;
}

// Camera at `eye` looking at `target` (x right, y down, z forward).
Rigid3d EnuFromCam(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
  Eigen::Matrix3d r;
  r << x, z.cross(x), z;
  return Rigid3d(Eigen::Quaterniond(r), eye);
}

Eigen::Quaterniond SmallRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

// Raw (distorted) pixel of `point` seen from `enu_from_cam`.
cv::Point2d Project(const CameraModel& camera, const Rigid3d& enu_from_cam, const Eigen::Vector3d& point) {
  const Eigen::Vector3d in_cam = enu_from_cam.Inverse() * point;
  std::vector<cv::Point3d> object = {cv::Point3d(in_cam.x(), in_cam.y(), in_cam.z())};
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera.K, camera.dist, image);
  return image[0];
}

DetectionBox BoxAt(uint64_t id, const cv::Point2d& centre, double half = 12) {
  return DetectionBox{id, "pole", centre.x - half, centre.y - 1.5 * half, centre.x + half,
                      centre.y + 1.5 * half, 0.9};
}

// A walk north along x = 0 at 1.6 m, looking at `point` with a small wobble.
std::vector<Rigid3d> Walk(const Eigen::Vector3d& point, int n, double step_m, std::mt19937_64* rng) {
  std::normal_distribution<double> gauss(0, 1);
  std::vector<Rigid3d> poses;
  for (int k = 0; k < n; ++k) {
    const Eigen::Vector3d eye(0, -4 + step_m * k, 1.6);
    Rigid3d pose = EnuFromCam(eye, point + Eigen::Vector3d(0.5 * gauss(*rng), 0.5 * gauss(*rng), 0));
    poses.push_back(pose);
  }
  return poses;
}

Eigen::Matrix<double, 6, 6> PoseCovariance(double position_sigma_m, double rotation_sigma_rad) {
  Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Zero();
  c.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity() * position_sigma_m * position_sigma_m;
  c.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * rotation_sigma_rad * rotation_sigma_rad;
  return c;
}

// Sum of squared angles between the rays and the camera -> `p` directions, computed directly.
double AngularCost(const std::vector<Ray>& rays, const Eigen::Vector3d& p) {
  double sum = 0;
  for (const Ray& r : rays) {
    const Eigen::Vector3d v = p - r.origin;
    const double s = r.direction.normalized().cross(v).norm() / v.norm();  // sin of the angle
    sum += s * s;
  }
  return sum;
}

// Brute force: coarse-to-fine grid search (11^3 points, half the width per level).
Eigen::Vector3d BruteForceMinimum(const std::vector<Ray>& rays, Eigen::Vector3d centre) {
  double half = 2.0;
  for (int level = 0; level < 120; ++level) {
    Eigen::Vector3d best = centre;
    double best_cost = AngularCost(rays, centre);
    for (int i = -5; i <= 5; ++i) {
      for (int j = -5; j <= 5; ++j) {
        for (int k = -5; k <= 5; ++k) {
          const Eigen::Vector3d q = centre + half / 5 * Eigen::Vector3d(i, j, k);
          const double c = AngularCost(rays, q);
          if (c < best_cost) {
            best_cost = c;
            best = q;
          }
        }
      }
    }
    centre = best;
    half *= 0.8;
  }
  return centre;
}

TEST(TrackRaysTest, NoiseFreeBoxesMeetAtThePoint) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d point(3.0, 6.0, 0.8);
  std::mt19937_64 rng(1);
  auto acc = TrackRayAccumulator::Create();
  ASSERT_TRUE(acc.ok()) << acc.status();
  for (const Rigid3d& pose : Walk(point, 12, 0.5, &rng)) {
    auto added = acc->AddKeyframe(pose, PoseCovariance(0.05, 0.1 * kDeg), camera,
                                  {BoxAt(7, Project(camera, pose, point))});
    ASSERT_TRUE(added.ok()) << added.status();
    EXPECT_EQ(*added, 1);
  }
  auto e = acc->Estimate(7);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_LT((e->enu - point).norm(), 1e-4) << e->enu.transpose();
  EXPECT_EQ(e->keyframes, 12);
  EXPECT_EQ(e->class_name, "pole");
  EXPECT_GT(e->baseline_deg, 10);
  // Noise-free rays: the covariance is the pose term alone (camera 5 cm, rotation 0.1 deg
  // fully correlated), at least the camera's 5 cm horizontally.
  EXPECT_GE(e->sigma_m, 0.05);
  EXPECT_LT(e->sigma_m, 0.05 + 8 * 0.1 * kDeg);
}

// Noisy boxes, plain least squares (no robust loss): with perpendicular-distance residuals the
// estimate is the closed form p = S^-1 C of seed 002 eq. 14 (S = sum I - n n^T, C = sum (I - n
// n^T) a), with angular ones (the default) the minimum of the sum of squared angles, found here
// by brute force. Its reweighting (weights 1 / range^2 at the current point) converges to a
// fixed point a little off that minimum along the depth (8 mm, 0.13 sigma, cost 0.1 % above the
// minimum here): bounded by a fifth of sigma and 1 % of the cost.
TEST(TrackRaysTest, NoisyBoxesGiveTheClosedFormAndBruteForceLeastSquaresPoints) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d point(2.5, 7.0, 0.3);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> pixel(0, 1.5);
  TrackRayOptions perpendicular, angular;
  perpendicular.rays.loss = angular.rays.loss = RayLoss::kNone;
  perpendicular.rays.angular_residuals = false;
  auto acc_perpendicular = TrackRayAccumulator::Create(perpendicular);
  auto acc_angular = TrackRayAccumulator::Create(angular);
  ASSERT_TRUE(acc_perpendicular.ok() && acc_angular.ok());
  std::vector<Ray> reference_rays;
  Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const Rigid3d& pose : Walk(point, 20, 0.4, &rng)) {
    cv::Point2d px = Project(camera, pose, point);
    px.x += pixel(rng);
    px.y += pixel(rng);
    for (auto* acc : {&*acc_perpendicular, &*acc_angular}) {
      ASSERT_TRUE(acc->AddKeyframe(pose, PoseCovariance(0.05, 0.1 * kDeg), camera, {BoxAt(3, px)}).ok());
    }
    // The reference ray through the same pixel, from its own undistortion.
    std::vector<cv::Point2d> raw = {px}, normalized;
    cv::undistortPoints(raw, normalized, camera.K, camera.dist, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT, 100, 0));
    const Eigen::Vector3d n =
        (pose.rotation * Eigen::Vector3d(normalized[0].x, normalized[0].y, 1)).normalized();
    reference_rays.push_back({pose.translation, n});
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - n * n.transpose();
    s += p;
    c += p * pose.translation;
  }
  auto e_perpendicular = acc_perpendicular->Estimate(3);
  auto e = acc_angular->Estimate(3);
  ASSERT_TRUE(e_perpendicular.ok()) << e_perpendicular.status();
  ASSERT_TRUE(e.ok()) << e.status();
  const Eigen::Vector3d closed_form = s.ldlt().solve(c);
  EXPECT_LT((e_perpendicular->enu - closed_form).norm(), 1e-5)
      << e_perpendicular->enu.transpose() << " vs " << closed_form.transpose();
  const Eigen::Vector3d brute_force = BruteForceMinimum(reference_rays, point);
  std::printf("measured: closed form off by %.2g m; angular estimate %.5f %.5f %.5f, brute force "
              "%.5f %.5f %.5f (%.4f m apart; cost %.8g against %.8g), truth error %.4f m, sigma "
              "%.4f m\n", (e_perpendicular->enu - closed_form).norm(), e->enu.x(), e->enu.y(),
              e->enu.z(), brute_force.x(), brute_force.y(), brute_force.z(),
              (e->enu - brute_force).norm(), AngularCost(reference_rays, e->enu),
              AngularCost(reference_rays, brute_force), (e->enu - point).norm(), e->sigma_m);
  EXPECT_GT((brute_force - point).norm(), 1e-3) << "the noise should move the minimum";
  EXPECT_LT((e->enu - brute_force).norm(), 0.2 * e->sigma_m);
  EXPECT_LT(AngularCost(reference_rays, e->enu), 1.01 * AngularCost(reference_rays, brute_force));
  EXPECT_LT((e->enu - point).head<2>().norm(), 3 * e->sigma_m);
}

// Monte Carlo with the errors the covariance models: 1.5 px box-centre noise per keyframe,
// a camera position offset (10 cm per axis) and rotation (0.3 deg per axis) common to the whole
// track (fully correlated), 5 % of the keyframes a tracker switch (the box on another object).
TEST(TrackRaysTest, CovarianceIsHonestUnderCorrelatedPoseErrorsAndOutliers) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d point(3.0, 8.0, 0.5);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uniform(0, 1);
  const double position_sigma = 0.10, rotation_sigma = 0.3 * kDeg, pixel_sigma = 1.5;
  const int trials = 200;
  int within_3_sigma = 0;
  double sum_e2 = 0, sum_s2 = 0, sum_nees = 0;
  for (int t = 0; t < trials; ++t) {
    auto acc = TrackRayAccumulator::Create();
    ASSERT_TRUE(acc.ok());
    const Eigen::Vector3d offset = position_sigma * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    const Eigen::Quaterniond rotation_error =
        SmallRotation(rotation_sigma * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
    for (const Rigid3d& truth : Walk(point, 25, 0.4, &rng)) {
      cv::Point2d px = Project(camera, truth, point);
      if (uniform(rng) < 0.05) px += cv::Point2d(60, -40);  // tracker switch
      px.x += pixel_sigma * gauss(rng);
      px.y += pixel_sigma * gauss(rng);
      // The pose the server answered: the truth moved by the common error.
      const Rigid3d answered((rotation_error * truth.rotation).normalized(), truth.translation + offset);
      ASSERT_TRUE(acc->AddKeyframe(answered, PoseCovariance(position_sigma, rotation_sigma), camera,
                                   {BoxAt(1, px)})
                      .ok());
    }
    auto e = acc->Estimate(1);
    ASSERT_TRUE(e.ok()) << e.status();
    const Eigen::Vector3d err = e->enu - point;
    const double horizontal = err.head<2>().norm();
    within_3_sigma += horizontal <= 3 * e->sigma_m;
    sum_e2 += horizontal * horizontal;
    sum_s2 += e->sigma_m * e->sigma_m;
    sum_nees += err.dot(e->covariance.inverse() * err);
  }
  const double rms_ratio = std::sqrt(sum_e2 / sum_s2);
  std::printf("measured: %d / %d within 3 sigma, horizontal RMS error / RMS sigma %.3f, mean "
              "NEES %.2f (3 = exact)\n", within_3_sigma, trials, rms_ratio, sum_nees / trials);
  EXPECT_GE(within_3_sigma, trials * 0.97);
  // sigma_m is the larger horizontal axis: the 2-D RMS error over it is at most sqrt(2).
  EXPECT_LT(rms_ratio, 1.45);
  EXPECT_GT(rms_ratio, 0.5) << "covariance far too conservative";
  EXPECT_LT(sum_nees / trials, 4.5);
  EXPECT_GT(sum_nees / trials, 0.5);
}

TEST(TrackRaysTest, NearParallelRaysAndTooFewKeyframesAreRefused) {
  const CameraModel camera = Camera();
  auto acc = TrackRayAccumulator::Create();
  ASSERT_TRUE(acc.ok());
  // Walking straight at a point 30 m ahead: every ray along the walk (0 deg baseline), and a
  // point 45 m away, 27 deg off the walk, seen over 0.6 m of it (0.3 deg).
  const Eigen::Vector3d ahead(0, 30, 1.6), far_side(20, 40, 0);
  for (int k = 0; k < 4; ++k) {
    const Rigid3d pose = EnuFromCam(Eigen::Vector3d(0, 0.2 * k, 1.6), Eigen::Vector3d(6, 20, 1.6));
    ASSERT_TRUE(acc->AddKeyframe(pose, PoseCovariance(0.05, 0.1 * kDeg), camera,
                                 {BoxAt(1, Project(camera, pose, ahead)),
                                  BoxAt(2, Project(camera, pose, far_side))})
                    .ok());
    if (k == 1) {
      auto early = acc->Estimate(1);
      EXPECT_EQ(early.status().code(), absl::StatusCode::kFailedPrecondition);
      EXPECT_NE(early.status().message().find("min_keyframes"), std::string::npos);
    }
  }
  for (uint64_t id : {1, 2}) {
    auto e = acc->Estimate(id);
    EXPECT_EQ(e.status().code(), absl::StatusCode::kFailedPrecondition) << id;
    EXPECT_NE(e.status().message().find("near-parallel"), std::string::npos) << e.status();
    absl::Status why;
    EXPECT_FALSE(acc->TakeIfChanged(id, &why).has_value());
    EXPECT_EQ(why.code(), absl::StatusCode::kFailedPrecondition);
  }
  EXPECT_EQ(acc->Estimate(99).status().code(), absl::StatusCode::kNotFound);
}

TEST(TrackRaysTest, AnsweredAgainOnlyWhenItMovesBeyondItsSigmaOrTightens) {
  const CameraModel camera = Camera();
  const Eigen::Vector3d point(4.0, 0.0, 0.5);  // passed at 4 m
  std::mt19937_64 rng(4);
  TrackRayOptions options;  // floors below the poses' sigmas used here
  options.camera_sigma_floor_m = 1e-3;
  options.rotation_sigma_floor_deg = 1e-4;
  options.max_keyframes_per_track = 40;  // the oldest (worse) sightings drop out
  auto acc = TrackRayAccumulator::Create(options);
  ASSERT_TRUE(acc.ok());
  const std::vector<Rigid3d> walk = Walk(point, 60, 0.15, &rng);
  for (int k = 0; k < 8; ++k) {
    ASSERT_TRUE(acc->AddKeyframe(walk[k], PoseCovariance(0.05, 0.1 * kDeg), camera,
                                 {BoxAt(5, Project(camera, walk[k], point))})
                    .ok());
  }
  absl::Status why;
  auto first = acc->TakeIfChanged(5, &why);
  ASSERT_TRUE(first.has_value()) << why;
  EXPECT_FALSE(acc->TakeIfChanged(5).has_value()) << "nothing changed";
  // The same camera covariance and noise-free boxes: more keyframes neither move it nor tighten
  // its sigma by a fifth (the pose term dominates) ...
  for (int k = 8; k < 15; ++k) {
    ASSERT_TRUE(acc->AddKeyframe(walk[k], PoseCovariance(0.05, 0.1 * kDeg), camera,
                                 {BoxAt(5, Project(camera, walk[k], point))})
                    .ok());
    EXPECT_FALSE(acc->TakeIfChanged(5).has_value()) << k;
  }
  // ... until it rests on twice the keyframes (16 against 8).
  ASSERT_TRUE(acc->AddKeyframe(walk[15], PoseCovariance(0.05, 0.1 * kDeg), camera,
                               {BoxAt(5, Project(camera, walk[15], point))})
                  .ok());
  auto doubled = acc->TakeIfChanged(5);
  ASSERT_TRUE(doubled.has_value());
  EXPECT_EQ(doubled->keyframes, 16);
  EXPECT_GT(doubled->sigma_m, 0.8 * first->sigma_m);
  EXPECT_LT((doubled->enu - first->enu).norm(), 1e-4);
  // Much better poses from here on (the last 40 kept): the sigma falls below half -> answered
  // again.
  for (int k = 16; k < 60; ++k) {
    ASSERT_TRUE(acc->AddKeyframe(walk[k], PoseCovariance(1e-3, 1e-4 * kDeg), camera,
                                 {BoxAt(5, Project(camera, walk[k], point))})
                    .ok());
  }
  auto tightened = acc->TakeIfChanged(5);
  ASSERT_TRUE(tightened.has_value());
  EXPECT_LT(tightened->sigma_m, 0.5 * first->sigma_m);
  EXPECT_FALSE(acc->TakeIfChanged(5).has_value()) << "nothing changed since";
  // A track whose object moved by 1 m (the newest sightings outnumber the old): answered again.
  auto moving = TrackRayAccumulator::Create(options);
  ASSERT_TRUE(moving.ok());
  const Eigen::Vector3d moved = point + Eigen::Vector3d(1, 0, 0);
  for (int k = 0; k < 30; ++k) {
    const Eigen::Vector3d at = k < 8 ? point : moved;
    ASSERT_TRUE(moving->AddKeyframe(walk[k], PoseCovariance(0.05, 0.1 * kDeg), camera,
                                    {BoxAt(6, Project(camera, walk[k], at))})
                    .ok());
    if (k == 7) ASSERT_TRUE(moving->TakeIfChanged(6).has_value());
  }
  auto again = moving->TakeIfChanged(6);
  ASSERT_TRUE(again.has_value());
  EXPECT_LT((again->enu - moved).norm(), 0.05) << again->enu.transpose();
}

TEST(TrackRaysTest, BeyondMaxTracksTheTrackSeenLongestAgoIsEvicted) {
  const CameraModel camera = Camera();
  TrackRayOptions options;
  options.max_tracks = 2;
  auto acc = TrackRayAccumulator::Create(options);
  ASSERT_TRUE(acc.ok());
  const Rigid3d pose = EnuFromCam({0, 0, 1.6}, {0, 5, 0});
  const auto add = [&](std::vector<uint64_t> ids) {
    std::vector<DetectionBox> boxes;
    for (uint64_t id : ids) boxes.push_back(BoxAt(id, {100.0 + 50 * id, 240}));
    auto added = acc->AddKeyframe(pose, PoseCovariance(0.05, 0.001), camera, boxes);
    ASSERT_TRUE(added.ok());
  };
  add({1, 2});
  add({2});
  add({3});  // evicts 1 (last seen two keyframes ago)
  EXPECT_EQ(acc->TrackIds(), (std::vector<uint64_t>{2, 3}));
  add({4, 5});  // 4 evicts 2, 5 evicts 3
  EXPECT_EQ(acc->TrackIds(), (std::vector<uint64_t>{4, 5}));
  add({6, 7});  // 6 evicts 4 (or 5), 7 the other
  EXPECT_EQ(acc->TrackIds(), (std::vector<uint64_t>{6, 7}));
  add({8, 9, 10});  // 8 and 9 evict 6 and 7; 10 meets two tracks of this keyframe: ignored
  EXPECT_EQ(acc->TrackIds(), (std::vector<uint64_t>{8, 9}));
}

TEST(TrackRaysTest, BadInputIsAnError) {
  TrackRayOptions bad;
  bad.min_keyframes = 1;
  EXPECT_EQ(TrackRayAccumulator::Create(bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.update_sigma_ratio = 0;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.update_keyframe_ratio = 1;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.rays.min_baseline_angle_deg = 95;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  auto acc = TrackRayAccumulator::Create();
  ASSERT_TRUE(acc.ok());
  const CameraModel camera = Camera();
  Rigid3d pose = EnuFromCam({0, 0, 1.6}, {0, 5, 0});
  Eigen::Matrix<double, 6, 6> cov = PoseCovariance(0.05, 0.001);
  cov(0, 0) = std::nan("");
  EXPECT_EQ(acc->AddKeyframe(pose, cov, camera, {BoxAt(1, {320, 240})}).status().code(),
            absl::StatusCode::kInvalidArgument);
  pose.translation.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(acc->AddKeyframe(pose, PoseCovariance(0.05, 0.001), camera, {BoxAt(1, {320, 240})})
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  pose.translation.x() = 0;
  CameraModel no_camera;
  EXPECT_EQ(acc->AddKeyframe(pose, PoseCovariance(0.05, 0.001), no_camera, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  DetectionBox inverted = BoxAt(2, {320, 240});
  std::swap(inverted.x_min_px, inverted.x_max_px);
  auto added = acc->AddKeyframe(pose, PoseCovariance(0.05, 0.001), camera, {inverted});
  ASSERT_TRUE(added.ok());
  EXPECT_EQ(*added, 0);
  EXPECT_EQ(acc->track_count(), 0);
}

}  // namespace
}  // namespace geoloc
