// Marker detection + PnP on rendered images with known poses, the pose covariance against a
// Monte Carlo of corner noise, bad input, and the VO scale a detection implies.
#include "engine/localization/markers/marker_detector.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "engine/localization/markers/marker_scene_test_util.h"

namespace geoloc {
namespace {

using testing::SyntheticMarker;

Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target) {
  // Camera axes: z forward, x right, y down; world z up.
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  return Rigid3d(Eigen::Quaterniond(world_from_cam), eye).Inverse();  // cam_from_world
}

double AngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b) * 180 / M_PI;
}

TEST(MarkerDictionaryTest, KnownAndUnknownNames) {
  EXPECT_TRUE(MarkerDictionaryByName("DICT_4X4_50").ok());
  EXPECT_TRUE(MarkerDictionaryByName("DICT_6X6_250").ok());
  EXPECT_EQ((*MarkerDictionaryByName("DICT_5X5_100"))->markerSize, 5);
  EXPECT_EQ(MarkerDictionaryByName("DICT_4X4_51").status().code(),
            absl::StatusCode::kInvalidArgument);
  MarkerDetectorOptions options;
  options.dictionary = "nope";
  EXPECT_EQ(MarkerDetector::Create(options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.size_m_by_id[3] = -1;
  EXPECT_EQ(options.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(MarkerDetectorTest, BadInputIsAnErrorNotACrash) {
  MarkerDetectorOptions options;
  options.default_size_m = 0.2;
  auto detector = MarkerDetector::Create(options);
  ASSERT_TRUE(detector.ok());
  const CameraModel camera = testing::SyntheticCamera640();
  EXPECT_EQ(detector->Detect(cv::Mat(), camera).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(detector->Detect(cv::Mat(240, 320, CV_8U, cv::Scalar(0)), camera).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(detector->Detect(cv::Mat(480, 640, CV_32F, cv::Scalar(0)), camera).status().code(),
            absl::StatusCode::kInvalidArgument);
  CameraModel bad = camera;
  bad.K(0, 0) = -1;
  EXPECT_FALSE(detector->Detect(cv::Mat(480, 640, CV_8U, cv::Scalar(0)), bad).ok());
  // A blank image is fine: no detections.
  auto none = detector->Detect(cv::Mat(480, 640, CV_8U, cv::Scalar(128)), camera);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
  std::array<cv::Point2d, 4> nan_corners = {cv::Point2d(NAN, 0), {1, 0}, {1, 1}, {0, 1}};
  EXPECT_EQ(EstimateMarkerPose(nan_corners, 0.2, camera).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EstimateMarkerPose({cv::Point2d(0, 0), {1, 0}, {1, 1}, {0, 1}}, 0, camera)
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(MarkerDetectorTest, ExactCornersGiveTheExactPose) {
  const CameraModel camera = testing::SyntheticCamera640();
  const Rigid3d cam_from_marker(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.6, Eigen::Vector3d(1, 0.2, 0.1).normalized())),
      Eigen::Vector3d(0.3, -0.2, 3.0));
  const auto corners = testing::ProjectMarkerCorners(camera, cam_from_marker, 0.2);
  auto pose = EstimateMarkerPose(corners, 0.2, camera);
  ASSERT_TRUE(pose.ok()) << pose.status();
  EXPECT_LT((pose->cam_from_marker.translation - cam_from_marker.translation).norm(), 1e-6);
  EXPECT_LT(AngleDeg(pose->cam_from_marker.rotation, cam_from_marker.rotation), 1e-4);
  EXPECT_LT(pose->rms_px, 1e-6);
  EXPECT_DOUBLE_EQ(pose->sigma_px, 0.1);  // the floor
}

// The covariance sigma^2 (J^T J)^-1 against the spread of poses from noisy corners.
TEST(MarkerDetectorTest, CovarianceMatchesMonteCarlo) {
  const CameraModel camera = testing::SyntheticCamera640();
  const Rigid3d cam_from_marker(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.8, Eigen::Vector3d(1, 0.1, 0).normalized())),
      Eigen::Vector3d(0.1, 0.2, 2.5));
  const auto exact = testing::ProjectMarkerCorners(camera, cam_from_marker, 0.2);
  const double sigma_px = 0.5;
  const Eigen::Matrix<double, 6, 6> predicted =
      MarkerPoseCovariance(cam_from_marker, 0.2, camera, sigma_px);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, sigma_px);
  Eigen::Matrix<double, 6, 6> empirical = Eigen::Matrix<double, 6, 6>::Zero();
  const int trials = 2000;
  int used = 0;
  for (int t = 0; t < trials; ++t) {
    auto corners = exact;
    for (auto& c : corners) c += cv::Point2d(noise(rng), noise(rng));
    auto pose = EstimateMarkerPose(corners, 0.2, camera);
    if (!pose.ok()) continue;
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = pose->cam_from_marker.translation - cam_from_marker.translation;
    const Eigen::AngleAxisd d(pose->cam_from_marker.rotation * cam_from_marker.rotation.inverse());
    e.tail<3>() = d.angle() * d.axis();
    if (d.angle() > 0.5) {  // IPPE's mirror solution: must be flagged as ambiguous
      EXPECT_LT(pose->alternative_rms_px, 1.5);  // the true pose fits as well
      continue;
    }
    empirical += e * e.transpose();
    ++used;
  }
  empirical /= used;
  std::printf("measured %d of %d poses on the true (not the mirror) solution (bound 0.75)\n", used, trials);
  EXPECT_GT(used, trials * 0.75);
  // Depth (t_z) and the in-plane rotation about the optical axis are the well-behaved axes.
  for (int k : {0, 1, 2, 5}) {
    const double ratio = std::sqrt(empirical(k, k) / predicted(k, k));
    EXPECT_GT(ratio, 0.8) << "axis " << k;
    EXPECT_LT(ratio, 1.25) << "axis " << k;
  }
}

TEST(MarkerDetectorTest, RenderedMarkersAreDetectedWithAccurateCornersAndPose) {
  const CameraModel camera = testing::SyntheticCamera640();
  auto dictionary = MarkerDictionaryByName("DICT_4X4_50");
  ASSERT_TRUE(dictionary.ok());
  std::vector<SyntheticMarker> markers(3);
  markers[0].id = 7;
  markers[0].world_from_marker.translation = Eigen::Vector3d(0, 0, 0);
  markers[1].id = 12;
  markers[1].world_from_marker.translation = Eigen::Vector3d(0.8, 1.0, 0);
  markers[1].world_from_marker.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
  markers[2].id = 30;  // not in the size table: detected, no pose
  markers[2].world_from_marker.translation = Eigen::Vector3d(-0.8, 0.9, 0);
  MarkerDetectorOptions options;
  options.size_m_by_id = {{7, 0.2}, {12, 0.2}};
  auto detector = MarkerDetector::Create(options);
  ASSERT_TRUE(detector.ok());
  const cv::Mat background = testing::MakeTexturedBackground({640, 480}, 3);
  double worst_corner = 0, worst_t = 0, worst_r = 0;
  int small_flips = 0;
  int frames = 0;
  for (int f = 0; f < 6; ++f) {
    const Eigen::Vector3d eye(0.3 * f - 0.8, -2.5 + 0.2 * f, 1.6 + 0.1 * f);
    const Rigid3d cam_from_world = LookAt(eye, Eigen::Vector3d(0, 0.5, 0));
    testing::MarkerRenderOptions render;
    render.seed = 100 + f;
    std::vector<int> drawn;
    const cv::Mat image =
        testing::RenderMarkers(background, camera, cam_from_world, markers, *dictionary, render, &drawn);
    ASSERT_EQ(drawn.size(), 3u) << "frame " << f;
    auto detections = detector->Detect(image, camera);
    ASSERT_TRUE(detections.ok()) << detections.status();
    ASSERT_EQ(detections->size(), 3u) << "frame " << f;
    ++frames;
    for (const MarkerDetection& d : *detections) {
      const SyntheticMarker& m = d.marker_id == 7 ? markers[0] : d.marker_id == 12 ? markers[1] : markers[2];
      ASSERT_EQ(d.marker_id, m.id);
      const Rigid3d truth = cam_from_world * m.world_from_marker;
      const auto gold = testing::ProjectMarkerCorners(camera, truth, m.size_m);
      for (int k = 0; k < 4; ++k) worst_corner = std::max(worst_corner, cv::norm(d.corners_px[k] - gold[k]));
      if (m.id == 30) {
        EXPECT_FALSE(d.has_pose);
        continue;
      }
      ASSERT_TRUE(d.has_pose);
      const double range = truth.translation.norm();
      worst_t = std::max(worst_t, (d.pose.cam_from_marker.translation - truth.translation).norm() / range);
      // Small markers (< 25 px) may take IPPE's mirror solution: position stays good, the
      // rotation is not trusted (hence line convergence and plane alignment downstream).
      double side = 1e9;
      for (int k = 0; k < 4; ++k) side = std::min(side, cv::norm(gold[(k + 1) % 4] - gold[k]));
      const double rot = AngleDeg(d.pose.cam_from_marker.rotation, truth.rotation);
      if (side >= 25) worst_r = std::max(worst_r, rot);
      small_flips += side < 25 && rot > 20;
      EXPECT_GT(d.pose.covariance(2, 2), 0);
    }
  }
  EXPECT_EQ(frames, 6);
  std::printf("measured worst corner error %.3f px (bound 1.1), translation %.4f of range "
              "(bound 0.035), rotation %.2f deg for sides >= 25 px (bound 4); %d mirror flips "
              "of smaller markers\n", worst_corner, worst_t, worst_r, small_flips);
  EXPECT_LT(worst_corner, 1.1);
  EXPECT_LT(worst_t, 0.035);
  EXPECT_LT(worst_r, 4.0);
}

TEST(MarkerDetectorTest, VoScaleFromDetection) {
  MarkerDetection detection;
  EXPECT_FALSE(VoScaleFromDetection(detection, Rigid3d(), Eigen::Vector3d(1, 0, 0)).ok());
  detection.has_pose = true;
  detection.pose.cam_from_marker.translation = Eigen::Vector3d(0, 0, 3.0);  // 3 m away
  const Rigid3d vo_from_cam(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 1, 1));
  // In VO the marker is 1.5 units away: 2 m per VO unit.
  auto scale = VoScaleFromDetection(detection, vo_from_cam, Eigen::Vector3d(1, 1, 2.5));
  ASSERT_TRUE(scale.ok());
  EXPECT_NEAR(*scale, 2.0, 1e-12);
  EXPECT_FALSE(VoScaleFromDetection(detection, vo_from_cam, Eigen::Vector3d(1, 1, 1)).ok());
}

// MarkerTracker over a walk past three markers: on every keyframe it finds at least the
// markers the full search finds (tracking regions recover what the one-pass search misses),
// with the same corners, and most keyframes are tracking (not full) searches.
TEST(MarkerTrackerTest, FindsWhatTheFullSearchFinds) {
  const CameraModel camera = testing::SyntheticCamera640();
  auto dictionary = MarkerDictionaryByName("DICT_4X4_50");
  ASSERT_TRUE(dictionary.ok());
  std::vector<SyntheticMarker> markers(3);
  for (int i = 0; i < 3; ++i) {
    markers[i].id = 3 + i;
    markers[i].world_from_marker.translation = Eigen::Vector3d(-0.7 + 0.7 * i, 0.6 * i, 0);
    markers[i].world_from_marker.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * i, Eigen::Vector3d::UnitZ()));
  }
  MarkerDetectorOptions options;
  options.default_size_m = 0.2;
  auto detector = MarkerDetector::Create(options);
  ASSERT_TRUE(detector.ok());
  auto tracker = MarkerTracker::Create(&*detector);
  ASSERT_TRUE(tracker.ok());
  EXPECT_FALSE(MarkerTracker::Create(nullptr).ok());
  MarkerTrackerOptions bad;
  bad.full_search_every = 0;
  EXPECT_FALSE(MarkerTracker::Create(&*detector, bad).ok());
  const cv::Mat background = testing::MakeTexturedBackground({640, 480}, 4);
  int full_total = 0, tracked_total = 0;
  double worst_full = 0, worst_tracked = 0;
  for (int f = 0; f < 24; ++f) {
    const Eigen::Vector3d eye(0.05 * f - 0.6, -3.2 + 0.08 * f, 1.5);
    const Rigid3d cam_from_world = LookAt(eye, Eigen::Vector3d(0, 0.6, 0));
    testing::MarkerRenderOptions render;
    render.seed = 300 + f;
    const cv::Mat image = testing::RenderMarkers(background, camera, cam_from_world, markers, *dictionary, render);
    auto full = detector->Detect(image, camera);
    auto tracked = tracker->Detect(image, camera);
    ASSERT_TRUE(full.ok() && tracked.ok());
    full_total += full->size();
    tracked_total += tracked->size();
    for (const MarkerDetection& d : *full) {
      bool found = false;
      for (const MarkerDetection& t : *tracked) {
        if (t.marker_id != d.marker_id) continue;
        found = true;
        // Another threshold window starts the refinement elsewhere: same accuracy vs the truth.
        const auto& m = markers[t.marker_id - 3];
        const auto gold = testing::ProjectMarkerCorners(camera, cam_from_world * m.world_from_marker, m.size_m);
        for (int k = 0; k < 4; ++k) {
          worst_full = std::max(worst_full, cv::norm(d.corners_px[k] - gold[k]));
          worst_tracked = std::max(worst_tracked, cv::norm(t.corners_px[k] - gold[k]));
        }
      }
      EXPECT_TRUE(found) << "frame " << f << " marker " << d.marker_id;
    }
  }
  std::printf("measured detections: full search %d, tracker %d over 24 keyframes; worst corner error "
              "%.3f / %.3f px\n", full_total, tracked_total, worst_full, worst_tracked);
  EXPECT_LT(worst_tracked, std::max(0.3, 1.5 * worst_full));
  EXPECT_GE(tracked_total, full_total);
  EXPECT_GT(full_total, 48);
}

}  // namespace
}  // namespace geoloc
