// Tests of OrthoRegistrar on a synthetic map: a textured UTM orthophoto imported like a real one,
// keyframes rendered from it through a known camera (ray -> ground -> ortho pixel, so the answer
// is exact) with realistic radiometric noise and JPEG compression. The camera must be found
// within 0.5 m; wrong places, missing coverage and bad input must fail honestly.
#include "engine/localization/ortho_registrar.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"
#include "tests/testing/synthetic_texture.h"
#include "engine/localization/object_geolocator.h"
#include "tests/testing/synthetic_ortho_scene.h"
#include "db/importers/gdal_raster.h"
#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

const GeodeticPoint kOrigin = testing::kSceneOrigin;
using testing::LookDownPose;

Rigid3d CameraPose(double east, double north, double up, double yaw_deg, double tilt_deg) {
  return LookDownPose(east, north, up, yaw_deg, tilt_deg);
}

class OrthoRegistrarTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new testing::SyntheticOrthoScene(1536, 0.1, 2024);
    other_ = new cv::Mat(testing::SyntheticAerialTexture(1536, 1536, 77, 14));
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok());
    db_ = db->release();
    auto report = scene_->Import(db_);
    ASSERT_TRUE(report.ok()) << report.status();
    ASSERT_EQ(report->tiles, 16);
  }
  static void TearDownTestSuite() {
    delete db_;
    delete other_;
    delete scene_;
  }

  static CameraModel Camera() { return testing::SceneCamera(); }

  static cv::Mat Render(const Rigid3d& enu_from_cam, const cv::Mat& texture, uint32_t seed) {
    return scene_->Render(enu_from_cam, Camera(), seed, texture);
  }

  static OrthoPrior Prior(const Rigid3d& truth, double de, double dn, double sigma) {
    OrthoPrior prior;
    prior.position_in_enu = truth.translation + Eigen::Vector3d(de, dn, 1.5);
    prior.horizontal_sigma_m = sigma;
    prior.height_known = true;
    return prior;
  }

  std::unique_ptr<OrthoRegistrar> Registrar(OrthoRegistrarOptions options = {}) {
    auto registrar = OrthoRegistrar::Create(db_, LocalFrame(kOrigin), options);
    EXPECT_TRUE(registrar.ok()) << registrar.status();
    return std::move(*registrar);
  }

  static void ExpectNear(const OrthoRegistration& r, const Rigid3d& truth, double metres) {
    ASSERT_TRUE(r.success) << r.reason;
    EXPECT_LT((r.enu_from_cam.translation - truth.translation).norm(), metres)
        << r.enu_from_cam.translation.transpose() << " vs " << truth.translation.transpose();
    EXPECT_LT(r.enu_from_cam.rotation.angularDistance(truth.rotation) * 180 / M_PI, 0.5);
  }

  static inline testing::SyntheticOrthoScene* scene_ = nullptr;
  static inline cv::Mat* other_ = nullptr;
  static inline SqliteDatabase* db_ = nullptr;
};

TEST_F(OrthoRegistrarTest, NadirFrameLocalizesWithinHalfAMetre) {
  const Rigid3d truth = CameraPose(12.3, -8.7, 40.0, 30, 3);
  const cv::Mat frame = Render(truth, scene_->ortho(), 1);
  auto registrar = Registrar();
  auto r = registrar->Register(frame, Camera(), Prior(truth, 15, -12, 10), {});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.5);
  std::printf(
      "nadir: error %.3f m, %d/%d inliers, edge %.2f, rms %.2f px, sigma_e %.3f m, "
      "%.0f ms (features %.0f, matching %.0f, model %.0f, pose %.0f)\n",
      (r->enu_from_cam.translation - truth.translation).norm(), r->inliers, r->matches,
      r->edge_correlation, r->reprojection_rms_px, std::sqrt(r->covariance(0, 0)),
      r->timings.total_ms, r->timings.features_ms, r->timings.matching_ms, r->timings.model_ms,
      r->timings.pose_ms);
  EXPECT_GT(r->inliers, 40);
  EXPECT_GT(r->edge_correlation, 0.2);
  // Covariance: positive definite, centimetre-to-decimetre position sigma.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(r->covariance);
  EXPECT_GT(eigen.eigenvalues().minCoeff(), 0);
  EXPECT_GT(std::sqrt(r->covariance(0, 0)), 1e-4);
  EXPECT_LT(std::sqrt(r->covariance(0, 0)), 0.5);
  // The image centre maps to the ground point under the principal ray.
  const Eigen::Vector3d ray = truth.rotation * Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d ground = truth.translation - truth.translation.z() / ray.z() * ray;
  const cv::Vec3d g = r->ground_from_image * cv::Vec3d(639.5, 359.5, 1);
  EXPECT_LT(std::hypot(g[0] / g[2] - ground.x(), g[1] / g[2] - ground.y()), 0.3);
  EXPECT_NEAR(r->keyframe_gsd_m, 0.04, 0.005);
  EXPECT_EQ(r->inlier_pixels.size(), r->inlier_points_enu.size());
  // Object geolocation through the registration: a box around the image of a car's centre
  // 0.75 m above ground point (20, 5, 0) lands within 0.3 m of that ground point (the ODL
  // baseline with a 15 m GNSS error would not).
  auto terrain = registrar->TerrainAround({0, 0}, 100, r->ground_up_m);
  ASSERT_TRUE(terrain.ok());
  EXPECT_NEAR(*(*terrain)->UpAt(20, 5), r->ground_up_m, 1e-9);  // no DEM: flat fallback
  const Eigen::Vector3d object(20, 5, 0);
  const Eigen::Vector3d in_cam =
      truth.Inverse() * (object + Eigen::Vector3d(0, 0, ObjectGeolocatorOptions().centre_height_m));
  std::vector<cv::Point3d> object_cam = {{in_cam.x(), in_cam.y(), in_cam.z()}};
  std::vector<cv::Point2d> pixel;
  cv::projectPoints(object_cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(Camera().K),
                    Camera().dist, pixel);
  DetectionBox box;
  box.track_id = 42;
  box.x_min_px = pixel[0].x - 12, box.x_max_px = pixel[0].x + 12;
  box.y_min_px = pixel[0].y - 8, box.y_max_px = pixel[0].y + 8;
  ObjectGeolocator geolocator;
  ASSERT_EQ(geolocator.AddDetections(*r, Camera(), {box}, terrain->get()), 1);
  auto estimate = geolocator.Estimate(42);
  ASSERT_TRUE(estimate.has_value());
  EXPECT_LT((estimate->position_enu - object).head<2>().norm(), 0.3);
  // Deterministic: the same call gives the same pose.
  auto again = registrar->Register(frame, Camera(), Prior(truth, 15, -12, 10), {});
  ASSERT_TRUE(again.ok() && again->success);
  EXPECT_EQ(again->enu_from_cam.translation, r->enu_from_cam.translation);
}

TEST_F(OrthoRegistrarTest, ObliqueFrameWithAttitudeAndVehicleFilter) {
  const Rigid3d truth = CameraPose(-20.0, 15.0, 35.0, 200, 25);
  const cv::Mat frame = Render(truth, scene_->ortho(), 2);
  OrthoPrior prior = Prior(truth, -6, 4, 5);
  prior.enu_from_cam = truth.rotation;
  OrthoRegistrarOptions options;
  options.filter_vehicles = true;
  auto registrar = Registrar(options);
  DetectionBox car;
  car.x_min_px = 600, car.y_min_px = 300, car.x_max_px = 700, car.y_max_px = 360;
  auto r = registrar->Register(frame, Camera(), prior, {car});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.5);
  for (const cv::Point2d& p : r->inlier_pixels) {
    EXPECT_FALSE(p.x > 596 && p.x < 704 && p.y > 296 && p.y < 364) << p;
  }
}

TEST_F(OrthoRegistrarTest, AttitudePriorRectifiesAndGuidesMatching) {
  const Rigid3d truth = CameraPose(-5.0, 10.0, 45.0, 135, 15);
  OrthoPrior prior = Prior(truth, 2.5, -2, 2);
  // The prior attitude is 0.4 degrees off.
  prior.enu_from_cam =
      truth.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(0.4 * M_PI / 180,
                                                            Eigen::Vector3d(1, 1, 0).normalized()));
  prior.attitude_sigma_deg = 0.5;
  auto r = Registrar()->Register(Render(truth, scene_->ortho(), 8), Camera(), prior, {});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.3);
  EXPECT_NE(r->reason.find("registered"), std::string::npos);
  std::printf("guided: error %.3f m, %d inliers, %.0f ms (matching %.1f ms)\n",
              (r->enu_from_cam.translation - truth.translation).norm(), r->inliers,
              r->timings.total_ms, r->timings.matching_ms);
}

TEST_F(OrthoRegistrarTest, UnknownAltitudeFallsBackToScaleSearch) {
  const Rigid3d truth = CameraPose(30.0, 25.0, 55.0, 100, 0);
  OrthoPrior prior = Prior(truth, 8, 8, 8);
  prior.height_known = false;
  auto r = Registrar()->Register(Render(truth, scene_->ortho(), 3), Camera(), prior, {});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.5);
}


// A roof filling the frame on a terrain-only map: a camera at 45 m over a flat roof 20 m up
// sees what a camera 25 m over the ground sees (the scene has no DEM: ground at 0). PnP puts
// the camera at 25 m; with the prior height known to 1.5 m the registrar lifts the inliers by
// the 20 m difference, keeps the horizontal position and rotation, and carries the prior's
// vertical sigma. Off (raised_surface_sigmas = 0) the camera stays 20 m low; a consistent
// prior lifts nothing.
TEST_F(OrthoRegistrarTest, RoofDominatedRegistrationTakesItsHeightFromThePrior) {
  const Rigid3d seen = CameraPose(6.0, -4.0, 25.0, 60, 12);  // what the image shows
  const Rigid3d truth = CameraPose(6.0, -4.0, 45.0, 60, 12);  // over a roof 20 m up
  const cv::Mat frame = Render(seen, scene_->ortho(), 12);
  OrthoPrior prior;
  prior.position_in_enu = truth.translation + Eigen::Vector3d(1.5, -1.0, 0.8);
  prior.horizontal_sigma_m = 3;
  prior.vertical_sigma_m = 1.5;
  prior.height_known = true;
  prior.enu_from_cam = truth.rotation;
  prior.attitude_sigma_deg = 0.5;

  auto lifted = Registrar()->Register(frame, Camera(), prior, {});
  ASSERT_TRUE(lifted.ok()) << lifted.status();
  ASSERT_TRUE(lifted->success) << lifted->reason;
  EXPECT_NEAR(lifted->surface_lift_m, 20.8, 0.5) << lifted->reason;
  EXPECT_NE(lifted->reason.find("above the DEM"), std::string::npos) << lifted->reason;
  EXPECT_LT((lifted->enu_from_cam.translation - truth.translation).head<2>().norm(), 0.3);
  EXPECT_NEAR(lifted->enu_from_cam.translation.z(), truth.translation.z(), 1.5);
  EXPECT_LT(lifted->enu_from_cam.rotation.angularDistance(truth.rotation) * 180 / M_PI, 0.5);
  EXPECT_GE(lifted->covariance(2, 2), 1.5 * 1.5);  // the height is the prior's
  for (const Eigen::Vector3d& p : lifted->inlier_points_enu) EXPECT_NEAR(p.z(), 20.8, 0.5);

  OrthoRegistrarOptions off;
  off.raised_surface_sigmas = 0;
  auto low = Registrar(off)->Register(frame, Camera(), prior, {});
  ASSERT_TRUE(low.ok() && low->success);
  EXPECT_EQ(low->surface_lift_m, 0);
  EXPECT_NEAR(low->enu_from_cam.translation.z(), seen.translation.z(), 0.5);

  OrthoPrior consistent = prior;
  consistent.position_in_enu.z() = seen.translation.z() + 0.8;
  auto ground = Registrar()->Register(frame, Camera(), consistent, {});
  ASSERT_TRUE(ground.ok() && ground->success);
  EXPECT_EQ(ground->surface_lift_m, 0);
  EXPECT_NEAR(ground->enu_from_cam.translation.z(), seen.translation.z(), 0.5);
}
TEST_F(OrthoRegistrarTest, OnTheFlyTileFeaturesForAnotherDetector) {
  const Rigid3d truth = CameraPose(0.0, 0.0, 40.0, 0, 0);
  OrthoRegistrarOptions options;
  options.features.detector = FeatureDetector::kAkaze;  // nothing stored: tiles extracted
  auto r = Registrar(options)->Register(Render(truth, scene_->ortho(), 4), Camera(),
                                        Prior(truth, 3, 3, 5), {});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.5);
}

TEST_F(OrthoRegistrarTest, WrongPlaceAndNoCoverageFailHonestly) {
  // A keyframe of a place that is not on this map, with a prior inside the map.
  const Rigid3d truth = CameraPose(5.0, 5.0, 40.0, 0, 0);
  auto registrar = Registrar();
  auto wrong = registrar->Register(Render(truth, *other_, 5), Camera(), Prior(truth, 0, 0, 20), {});
  ASSERT_TRUE(wrong.ok()) << wrong.status();
  EXPECT_FALSE(wrong->success);
  EXPECT_NE(wrong->status, OrthoStatus::kOk);
  EXPECT_FALSE(wrong->reason.empty());
  std::printf("wrong place: %s: %s\n", OrthoStatusName(wrong->status), wrong->reason.c_str());
  // The same with an attitude prior (rectified keyframe, guided matching).
  OrthoPrior with_attitude = Prior(truth, 0, 0, 3);
  with_attitude.enu_from_cam = truth.rotation;
  with_attitude.attitude_sigma_deg = 0.5;
  auto guided = registrar->Register(Render(truth, *other_, 7), Camera(), with_attitude, {});
  ASSERT_TRUE(guided.ok()) << guided.status();
  EXPECT_FALSE(guided->success) << guided->reason;
  // Far away from any tile.
  auto none = registrar->Register(Render(truth, scene_->ortho(), 6), Camera(),
                                  Prior(truth, 5000, 0, 10), {});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->status, OrthoStatus::kNoCoverage);
}

TEST_F(OrthoRegistrarTest, WrongYawWithUnknownHeadingStillRegisters) {
  // A consumer gimbal reports the heading 180 degrees off; the tilt is right. Declared unknown
  // (yaw_sigma_deg >= 180), the heading is taken from the data.
  const Rigid3d truth = CameraPose(-5.0, 10.0, 45.0, 135, 15);
  OrthoPrior prior = Prior(truth, 2.5, -2, 3);
  prior.enu_from_cam =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ())) * truth.rotation;
  prior.attitude_sigma_deg = 0.5;
  prior.yaw_sigma_deg = 180;
  auto r = Registrar()->Register(Render(truth, scene_->ortho(), 9), Camera(), prior, {});
  ASSERT_TRUE(r.ok()) << r.status();
  ExpectNear(*r, truth, 0.5);
  std::printf("180-deg-wrong yaw, heading unknown: error %.3f m, rotation %.2f deg, %s\n",
              (r->enu_from_cam.translation - truth.translation).norm(),
              r->enu_from_cam.rotation.angularDistance(truth.rotation) * 180 / M_PI,
              r->reason.c_str());
  // Trusting the wrong heading (sigma 0.5 deg) must not give a wrong pose.
  prior.yaw_sigma_deg = 0;
  auto trusted = Registrar()->Register(Render(truth, scene_->ortho(), 9), Camera(), prior, {});
  ASSERT_TRUE(trusted.ok()) << trusted.status();
  EXPECT_FALSE(trusted->success) << trusted->reason;
}

TEST_F(OrthoRegistrarTest, AcceptsCorrectLowInlierRegistrationOnEvidence) {
  // Few keyframe features (a bland scene): the correct registration has 8-14 inliers, which
  // the old fixed 15-inlier floor refused; its NFA shows it is no accident.
  const Rigid3d truth = CameraPose(12.3, -8.7, 40.0, 30, 3);
  OrthoRegistrarOptions options;
  options.features.max_features = 25;
  auto r = Registrar(options)->Register(Render(truth, scene_->ortho(), 1), Camera(),
                                        Prior(truth, 3, -2, 3), {});
  ASSERT_TRUE(r.ok()) << r.status();
  std::printf("low-inlier pair: %s\n", r->reason.c_str());
  ASSERT_TRUE(r->success) << r->reason;
  EXPECT_GE(r->inliers, 8);
  EXPECT_LE(r->inliers, 14);
  EXPECT_LT(r->log_nfa, options.max_log_nfa);
  EXPECT_LT((r->enu_from_cam.translation - truth.translation).norm(), 1.0);
}

TEST_F(OrthoRegistrarTest, CoarseOrthoIsUpsampledInsteadOfShrinkingTheKeyframe) {
  // The same ground as a 0.5 m/px ortho (12x coarser than the 0.04 m keyframe): shrinking the
  // keyframe to the ortho's GSD leaves ~150 px of it; the upsampled ortho crop keeps detail.
  auto coarse_db = SqliteDatabase::Open(":memory:", {});
  ASSERT_TRUE(coarse_db.ok());
  const int factor = 5;
  cv::Mat coarse;
  cv::resize(scene_->ortho(), coarse, cv::Size(), 1.0 / factor, 1.0 / factor, cv::INTER_AREA);
  RasterGrid grid = scene_->grid();
  grid.geotransform[1] *= factor;
  grid.geotransform[5] *= factor;
  grid.width_px = coarse.cols;
  grid.height_px = coarse.rows;
  auto report = ImportOrthoRaster(coarse_db->get(), scene_->frame(),
                                  *MakeMatRaster(coarse, cv::Mat(), grid), "coarse.tif", {});
  ASSERT_TRUE(report.ok()) << report.status();
  int registered[2] = {0, 0};
  double error_sum[2] = {0, 0};
  const int frames = 6;
  for (int upsample = 0; upsample < 2; ++upsample) {
    OrthoRegistrarOptions options;
    options.max_ortho_upsample = upsample ? 4 : 1;
    auto registrar = OrthoRegistrar::Create(coarse_db->get(), LocalFrame(kOrigin), options);
    ASSERT_TRUE(registrar.ok());
    for (int i = 0; i < frames; ++i) {
      const Rigid3d truth = CameraPose(-30 + 11.0 * i, 25 - 9.0 * i, 40 + 2 * i, 60.0 * i, i % 3);
      OrthoPrior prior = Prior(truth, 4, -3, 5);
      prior.enu_from_cam = truth.rotation;
      prior.attitude_sigma_deg = 0.5;
      auto r = (*registrar)->Register(Render(truth, scene_->ortho(), 20 + i), Camera(), prior, {});
      ASSERT_TRUE(r.ok()) << r.status();
      if (!r->success) continue;
      const double error = (r->enu_from_cam.translation - truth.translation).head<2>().norm();
      EXPECT_LT(error, 1.5) << r->reason;
      ++registered[upsample];
      error_sum[upsample] += error;
      if (upsample) EXPECT_TRUE(r->ortho_upsampled) << r->reason;
    }
  }
  std::printf("0.5 m ortho, 0.04 m keyframes: registered %d/%d native (mean error %.2f m), "
              "%d/%d upsampled (mean error %.2f m)\n",
              registered[0], frames, registered[0] ? error_sum[0] / registered[0] : NAN,
              registered[1], frames, registered[1] ? error_sum[1] / registered[1] : NAN);
  EXPECT_GE(registered[1], frames - 1);
  EXPECT_GE(registered[1], registered[0]);
}

TEST_F(OrthoRegistrarTest, RejectsBadInputAndOptions) {
  auto registrar = Registrar();
  OrthoPrior prior;
  EXPECT_EQ(registrar->Register(cv::Mat(100, 100, CV_8UC1), Camera(), prior, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  prior.horizontal_sigma_m = -1;
  EXPECT_FALSE(registrar->Register(cv::Mat(720, 1280, CV_8UC1), Camera(), prior, {}).ok());
  EXPECT_FALSE(registrar->RegisterEncoded("not a jpeg", Camera(), OrthoPrior(), {}).ok());
  OrthoRegistrarOptions bad;
  bad.min_inliers = 2;
  EXPECT_FALSE(OrthoRegistrar::Create(db_, LocalFrame(kOrigin), bad).ok());
  bad = OrthoRegistrarOptions();
  bad.max_log_nfa = 1;  // would accept more chance registrations than one
  EXPECT_FALSE(bad.Validate().ok());
  bad = OrthoRegistrarOptions();
  bad.max_ortho_upsample = 0.5;
  EXPECT_FALSE(bad.Validate().ok());
  OrthoPrior bad_yaw;
  bad_yaw.yaw_sigma_deg = -1;
  EXPECT_EQ(registrar->Register(cv::Mat(720, 1280, CV_8UC1), Camera(), bad_yaw, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  bad = OrthoRegistrarOptions();
  bad.filter_roads = true;
  EXPECT_FALSE(bad.Validate().ok());
  bad = OrthoRegistrarOptions();
  bad.raised_surface_sigmas = -1;
  EXPECT_FALSE(bad.Validate().ok());
  OrthoPrior bad_vertical;
  bad_vertical.vertical_sigma_m = NAN;
  EXPECT_EQ(
      registrar->Register(cv::Mat(720, 1280, CV_8UC1), Camera(), bad_vertical, {}).status().code(),
      absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(OrthoRegistrar::Create(nullptr, LocalFrame(kOrigin), {}).ok());
}

}  // namespace
}  // namespace geoloc
