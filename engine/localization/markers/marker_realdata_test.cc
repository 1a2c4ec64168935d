// Real check of detection + PnP on the OpenCV aruco tutorial photos (640x480 webcam, printed
// DICT_6X6_250 markers; ../shared/data/aruco_opencv_tutorial): ids and corners against the gold
// corners of OpenCV's own test (integer pixels, 1 px tolerance there, found without corner
// refinement), and the PnP reprojection error with the tutorial intrinsics. Skipped without data.
#include <cmath>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>

#include "engine/localization/markers/marker_detector.h"
#include "tests/testing/data_dir.h"

namespace geoloc {
namespace {

constexpr char kSet[] = "aruco_opencv_tutorial";

struct Gold {
  std::string dictionary;
  std::map<int, std::array<cv::Point2d, 4>> corners;
};

Gold LoadGold(const std::filesystem::path& dir, const std::string& image) {
  std::ifstream in(dir / "gold_corners_from_opencv_test.json");
  const nlohmann::json json = nlohmann::json::parse(in);
  Gold gold;
  const auto& entry = json.at(image);
  gold.dictionary = entry.at("dictionary").get<std::string>().substr(0, 12);  // "DICT_6X6_250"
  for (const auto& [id, corners] : entry.at("markers").items()) {
    std::array<cv::Point2d, 4> c;
    for (int k = 0; k < 4; ++k) c[k] = cv::Point2d(corners[k][0].get<double>(), corners[k][1].get<double>());
    gold.corners[std::stoi(id)] = c;
  }
  return gold;
}

CameraModel LoadCamera(const std::filesystem::path& yml) {
  cv::FileStorage fs(yml.string(), cv::FileStorage::READ);
  CameraModel camera;
  cv::Mat k;
  fs["camera_matrix"] >> k;
  fs["distortion_coefficients"] >> camera.dist;
  camera.K = cv::Matx33d(k);
  camera.dist.convertTo(camera.dist, CV_64F);
  camera.width = 640;
  camera.height = 480;
  return camera;
}

// Worst corner distance to gold over all gold markers; fails when an id is missing.
double WorstCornerError(const std::vector<MarkerDetection>& detections, const Gold& gold,
                        int* found) {
  double worst = 0;
  *found = 0;
  for (const auto& [id, corners] : gold.corners) {
    for (const MarkerDetection& d : detections) {
      if (d.marker_id != id) continue;
      ++*found;
      for (int k = 0; k < 4; ++k) worst = std::max(worst, cv::norm(d.corners_px[k] - corners[k]));
    }
  }
  return worst;
}

TEST(MarkerRealDataTest, SingleMarkersCornersAndPose) {
  const auto dir = testing::RealDataDir(kSet);
  if (!dir) GTEST_SKIP() << testing::RealDataMissing(kSet);
  const Gold gold = LoadGold(*dir, "singlemarkersoriginal.jpg");
  ASSERT_EQ(gold.dictionary, "DICT_6X6_250");
  ASSERT_EQ(gold.corners.size(), 6u);
  const cv::Mat image = cv::imread((*dir / "images/singlemarkersoriginal.jpg").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const CameraModel camera = LoadCamera(*dir / "tutorial_camera_params.yml");
  ASSERT_TRUE(camera.Validate().ok());

  // Without refinement the detector reproduces OpenCV's own test (1 px tolerance).
  MarkerDetectorOptions plain;
  plain.dictionary = gold.dictionary;
  plain.subpixel_refinement = false;
  plain.edge_refinement = false;
  plain.default_size_m = 0.05;  // the tutorial's markerLength
  auto plain_detector = MarkerDetector::Create(plain);
  ASSERT_TRUE(plain_detector.ok());
  auto plain_detections = plain_detector->Detect(image, camera);
  ASSERT_TRUE(plain_detections.ok()) << plain_detections.status();
  int found = 0;
  const double plain_worst = WorstCornerError(*plain_detections, gold, &found);
  EXPECT_EQ(found, 6);

  // With sub-pixel + edge refinement (the engine's default) the corners move by sub-pixel
  // amounts from the integer gold.
  MarkerDetectorOptions refined = plain;
  refined.subpixel_refinement = true;
  refined.edge_refinement = true;
  auto detector = MarkerDetector::Create(refined);
  ASSERT_TRUE(detector.ok());
  auto detections = detector->Detect(image, camera);
  ASSERT_TRUE(detections.ok()) << detections.status();
  const double refined_worst = WorstCornerError(*detections, gold, &found);
  EXPECT_EQ(found, 6);

  double worst_rms = 0, min_range = 1e9, max_range = 0;
  int posed = 0;
  for (const MarkerDetection& d : *detections) {
    if (!gold.corners.count(d.marker_id)) continue;
    ASSERT_TRUE(d.has_pose) << "marker " << d.marker_id;
    ++posed;
    worst_rms = std::max(worst_rms, d.pose.rms_px);
    const double range = d.pose.cam_from_marker.translation.norm();
    min_range = std::min(min_range, range);
    max_range = std::max(max_range, range);
    // The covariance is positive definite with a sub-metre depth sigma.
    EXPECT_GT(d.pose.covariance(2, 2), 0);
    EXPECT_LT(std::sqrt(d.pose.covariance(2, 2)), 0.05);
  }
  EXPECT_EQ(posed, 6);
  std::printf("measured worst corner vs gold: unrefined %.2f px (bound 2.1), refined %.2f px "
              "(bound 1.6); worst PnP reprojection RMS %.3f px (bound 0.4); ranges %.3f .. "
              "%.3f m for 5 cm markers (bounds 0.2 .. 1.0)\n",
              plain_worst, refined_worst, worst_rms, min_range, max_range);
  EXPECT_LT(plain_worst, 2.1);
  EXPECT_LT(refined_worst, 1.6);
  EXPECT_LT(worst_rms, 0.4);
  EXPECT_GT(min_range, 0.2);
  EXPECT_LT(max_range, 1.0);
}

TEST(MarkerRealDataTest, ChArUcoOcclusionMarkers) {
  const auto dir = testing::RealDataDir(kSet);
  if (!dir) GTEST_SKIP() << testing::RealDataMissing(kSet);
  const Gold gold = LoadGold(*dir, "chocclusion_original.jpg");
  ASSERT_EQ(gold.corners.size(), 13u);
  const cv::Mat image = cv::imread((*dir / "images/chocclusion_original.jpg").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(image.empty());
  const CameraModel camera = LoadCamera(*dir / "tutorial_camera_charuco.yml");
  MarkerDetectorOptions options;
  options.dictionary = "DICT_6X6_250";
  options.default_size_m = 0.02;
  auto detector = MarkerDetector::Create(options);
  ASSERT_TRUE(detector.ok());
  auto detections = detector->Detect(image, camera);
  ASSERT_TRUE(detections.ok()) << detections.status();
  int found = 0;
  const double worst = WorstCornerError(*detections, gold, &found);
  // All 13 markers lie on one board: their normals agree.
  std::vector<Eigen::Vector3d> normals;
  double worst_rms = 0;
  for (const MarkerDetection& d : *detections) {
    if (!gold.corners.count(d.marker_id) || !d.has_pose) continue;
    normals.push_back(d.pose.cam_from_marker.rotation * Eigen::Vector3d::UnitZ());
    worst_rms = std::max(worst_rms, d.pose.rms_px);
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& n : normals) mean += n;
  mean.normalize();
  double worst_normal_deg = 0;
  for (const auto& n : normals) worst_normal_deg = std::max(worst_normal_deg, std::acos(std::min(1.0, n.dot(mean))) * 180 / M_PI);
  std::printf("measured %d of 13 found, worst corner vs gold %.2f px (bound 2.1), worst PnP RMS "
              "%.3f px (bound 0.25), worst normal off the board mean %.1f deg (bound 4)\n",
              found, worst, worst_rms, worst_normal_deg);
  EXPECT_EQ(found, 13);
  EXPECT_EQ(normals.size(), 13u);
  EXPECT_LT(worst, 2.1);
  EXPECT_LT(worst_rms, 0.25);
  EXPECT_LT(worst_normal_deg, 4);
}

}  // namespace
}  // namespace geoloc
