#include "tools/orthorectify.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"
#include "tests/testing/synthetic_ortho_scene.h"

namespace geoloc {
namespace {

// Sub-pixel shift between two images over the pixels valid in both (phase correlation).
cv::Point2d Shift(const cv::Mat& a, const cv::Mat& b, const cv::Mat& valid) {
  cv::Mat ga, gb;
  cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(ga, CV_64F);
  gb.convertTo(gb, CV_64F);
  ga.setTo(0, valid == 0);
  gb.setTo(0, valid == 0);
  cv::Mat window;
  cv::createHanningWindow(window, ga.size(), CV_64F);
  return cv::phaseCorrelate(ga, gb, window);
}

class OrthorectifyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Camera 80 m over the synthetic scene, yawed 30 deg, tilted 10 deg, mild distortion.
    enu_from_cam_ = testing::LookDownPose(6, -4, 80, 30, 10);
    camera_ = testing::SceneCamera();
    image_ = scene_.Render(enu_from_cam_, camera_, 7, cv::Mat(), 95);
    // The same pose in a transverse Mercator centred on the scene (scale 1 there, so grid
    // metres are true metres, as orthority's Cartesian world assumes), flat DEM at the scene's
    // ground (ENU up = 0). The ortho is asked for in the scene's own UTM CRS.
    const LocalFrame& frame = scene_.frame();
    const GeodeticPoint g = frame.ToGeodetic(enu_from_cam_.translation);
    const CrsTransform to_tm = *CrsTransform::Create("EPSG:4979", kLocalTm);
    const Eigen::Vector3d c = *to_tm.Forward({g.longitude_deg, g.latitude_deg, g.height_m});
    pose_.name = "synthetic";
    pose_.world_crs = kLocalTm;
    const Eigen::Matrix3d enu_from_world = *EnuFromWorldAxes(kLocalTm, c);
    pose_.world_from_cam = Rigid3d(
        Eigen::Quaterniond(enu_from_world.transpose() * enu_from_cam_.rotation.toRotationMatrix()),
        c);
    const double ground_h = frame.ToGeodetic(Eigen::Vector3d(6, -4, 0)).height_m;
    dem_.grid = RasterGrid{kLocalTm, {-200, 10, 0, 200, 0, -10}, 40, 40};
    dem_.heights = cv::Mat(40, 40, CV_32F, cv::Scalar(ground_h));
  }

  const std::string kLocalTm =
      "+proj=tmerc +lat_0=47.3769 +lon_0=8.5417 +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m";
  testing::SyntheticOrthoScene scene_;
  Rigid3d enu_from_cam_;
  CameraModel camera_;
  cv::Mat image_;
  PosedFrame pose_;
  DemGrid dem_;
};

TEST_F(OrthorectifyTest, SyntheticSceneComesBackAtItsGeoreference) {
  OrthorectifyOptions options;
  options.gsd_m = 0.1;
  options.output_crs = "EPSG:32632";
  auto ortho = Orthorectify(image_, camera_, pose_, dem_, options);
  ASSERT_TRUE(ortho.ok()) << ortho.status();
  const double* g = ortho->grid.geotransform;
  const double* s = scene_.grid().geotransform;
  const int dc = static_cast<int>(std::lround((g[0] - s[0]) / 0.1));
  const int dr = static_cast<int>(std::lround((s[3] - g[3]) / 0.1));
  ASSERT_NEAR(g[0] - s[0], dc * 0.1, 1e-6);  // same lattice
  const cv::Rect in_scene = cv::Rect(dc, dr, ortho->grid.width_px, ortho->grid.height_px) &
                            cv::Rect(0, 0, scene_.ortho().cols, scene_.ortho().rows);
  ASSERT_GT(in_scene.area(), 200 * 200);
  const cv::Rect in_ortho = in_scene - cv::Point(dc, dr);
  const cv::Mat valid = ortho->valid(in_ortho);
  EXPECT_GT(cv::countNonZero(valid), 0.4 * in_ortho.area());
  // Shifts of fully valid 128 px patches (a global correlation over the curved footprint
  // outline is biased by the outline itself).
  std::vector<double> shifts;
  for (int y = 0; y + 128 <= in_ortho.height; y += 128) {
    for (int x = 0; x + 128 <= in_ortho.width; x += 128) {
      const cv::Rect r(x, y, 128, 128);
      if (cv::countNonZero(valid(r)) < r.area()) continue;
      const cv::Point2d p = Shift(ortho->bgr(in_ortho)(r), scene_.ortho()(in_scene)(r), valid(r));
      shifts.push_back(std::hypot(p.x, p.y));
    }
  }
  ASSERT_GE(shifts.size(), 10u);
  std::sort(shifts.begin(), shifts.end());
  // Known georeference to a tenth of a pixel (1 cm) typically, a quarter at worst.
  EXPECT_LT(shifts[shifts.size() / 2], 0.1);
  EXPECT_LT(shifts.back(), 0.25);
}

TEST_F(OrthorectifyTest, FrameReprojectedThroughItsOwnPoseLandsOnItsPixels) {
  OrthorectifyOptions options;
  options.gsd_m = 0.05;  // finer than the photo so the round trip loses little
  auto ortho = Orthorectify(image_, camera_, pose_, dem_, options);
  ASSERT_TRUE(ortho.ok()) << ortho.status();
  auto back = ReprojectToCamera(*ortho, camera_, pose_, dem_);
  ASSERT_TRUE(back.ok()) << back.status();
  cv::Mat valid;
  cv::erode(back->valid, valid, cv::Mat(), cv::Point(-1, -1), 3);
  EXPECT_GT(cv::countNonZero(valid), 0.9 * valid.total());
  const cv::Point2d shift = Shift(back->bgr, image_, valid);
  EXPECT_LT(std::hypot(shift.x, shift.y), 0.1) << shift;
  cv::Mat diff;
  cv::absdiff(back->bgr, image_, diff);
  EXPECT_LT(cv::mean(diff, valid)[0], 6.0);  // the same pixels, up to resampling
}

TEST_F(OrthorectifyTest, CameraThatSeesNoDemIsAClearError) {
  PosedFrame away = pose_;
  away.world_from_cam.translation.x() += 5000;  // far outside the 400 m DEM
  auto ortho = Orthorectify(image_, camera_, away, dem_, OrthorectifyOptions());
  ASSERT_FALSE(ortho.ok());
  EXPECT_NE(ortho.status().message().find("sees no DEM ground"), std::string::npos);
  auto wrong_size = Orthorectify(cv::Mat(10, 10, CV_8UC3), camera_, pose_, dem_, {});
  EXPECT_FALSE(wrong_size.ok());
}

}  // namespace
}  // namespace geoloc
