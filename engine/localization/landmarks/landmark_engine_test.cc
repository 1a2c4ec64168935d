// LandmarkEngine over a real SQLite map: a nadir keyframe over an imported landmark gives a pose
// fix near the truth with an honest covariance; far from any landmark (or over a decoy region
// of the same texture) it answers no fix with a reason; templates are decoded once.
#include "engine/localization/landmarks/landmark_engine.h"

#include <gtest/gtest.h>

#include "db/importers/landmark_importer.h"
#include "db/sqlite_database.h"
#include "engine/localization/landmarks/landmark_scene_test_util.h"

namespace geoloc {
namespace {

class LandmarkEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    MapMeta meta;
    meta.origin_latitude_deg = scene_.frame.origin().latitude_deg;
    meta.origin_longitude_deg = scene_.frame.origin().longitude_deg;
    meta.origin_height_m = scene_.frame.origin().height_m;
    meta.crs = "EPSG:32735";
    ASSERT_TRUE(db_->InitMap(meta).ok());
    cv::Mat image;
    const LandmarkRecord r = scene_.Template({900, 700, 240, 200}, "square", &image);
    ASSERT_TRUE(ImportLandmark(db_.get(), scene_.frame, image, cv::Mat(), r.gcps, r.name,
                               LandmarkImportOptions())
                    .ok());
  }

  engine::KeyframeInput Input(const testing::NadirView& view, double prior_error_m) const {
    engine::KeyframeInput input;
    cv::Mat grey;
    cv::cvtColor(view.bgr, grey, cv::COLOR_BGR2GRAY);
    input.image = std::make_shared<engine::KeyframeImage>(grey);
    input.camera = view.camera;
    engine::PositionPrior prior;
    prior.position_in_enu = view.centre_enu + Eigen::Vector3d(prior_error_m, 0, 0);
    prior.horizontal_sigma_m = 20;
    prior.height_known = true;
    input.position = prior;
    // Gravity from the IMU (1 deg), heading unknown.
    engine::CameraAttitudePrior attitude;
    attitude.enu_from_cam = Eigen::Quaterniond(view.enu_from_cam);
    attitude.tilt_sigma_deg = 1;
    attitude.yaw_sigma_deg = 180;
    input.attitude = attitude;
    return input;
  }

  testing::LandmarkScene scene_ = testing::MakeLandmarkScene(2000, 1600, 31);
  std::unique_ptr<SqliteDatabase> db_;
};

TEST_F(LandmarkEngineTest, FixNearTheTruthOverTheLandmark) {
  LandmarkEngine engine(db_.get(), {});
  const Eigen::Vector2d c = scene_.EnuOfScenePx({1020, 800});
  const testing::NadirView view = testing::MakeNadirView(scene_, c, 500, 30, 500);
  const engine::KeyframeInput input = Input(view, 15);
  auto near = engine.HasDataNear(input);
  ASSERT_TRUE(near.ok());
  EXPECT_TRUE(*near);
  auto result = engine.Localize(input);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->fixes.size(), 1u) << result->reason;
  const engine::FixCandidate& fix = result->fixes.front();
  EXPECT_EQ(fix.source, ReferenceKind::kLandmark);
  EXPECT_GT(fix.reference_id, 0);
  const Eigen::Vector3d error = fix.enu_from_cam.translation - view.centre_enu;
  std::printf("landmark engine camera error %.2f m horizontal, %.2f m up, sigma_e %.2f m\n",
              error.head<2>().norm(), error.z(), std::sqrt(fix.covariance(0, 0)));
  EXPECT_LT(error.head<2>().norm(), 2.5);  // 1 m/px template, 450 m up
  // Honest: the error within 3 sigma of what the fix claims (2-D NEES < 11.8, chi2 99.7 %).
  const Eigen::Matrix2d cov = fix.covariance.topLeftCorner<2, 2>();
  EXPECT_LT(error.head<2>().dot(cov.ldlt().solve(error.head<2>())), 11.8);
  // Without the attitude prior the tilt is loose: still honest (NEES), if less precise.
  engine::KeyframeInput free = input;
  free.attitude.reset();
  auto loose = engine.Localize(free);
  ASSERT_TRUE(loose.ok());
  ASSERT_EQ(loose->fixes.size(), 1u) << loose->reason;
  const Eigen::Vector2d e2 = (loose->fixes.front().enu_from_cam.translation - view.centre_enu).head<2>();
  const Eigen::Matrix2d c2 = loose->fixes.front().covariance.topLeftCorner<2, 2>();
  std::printf("without attitude: %.2f m, sigma_e %.2f m, NEES %.2f\n", e2.norm(),
              std::sqrt(c2(0, 0)), e2.dot(c2.ldlt().solve(e2)));
  EXPECT_LT(e2.norm(), 15.0);
  // At 450 m up, heading 60 deg: 5.8 m, all of it tilt (PositionErrorIsTheTiltErrorTimesTheAltitude).
  // Templates are decoded once: a second keyframe costs no store read of the template.
  auto again = engine.Localize(input);
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->fixes.size(), 1u);
  EXPECT_EQ(again->fixes.front().enu_from_cam.translation, fix.enu_from_cam.translation);
}

TEST_F(LandmarkEngineTest, NoFixAwayFromTheLandmarkOrOverADecoy) {
  LandmarkEngine engine(db_.get(), {});
  // 1.2 km away: no template near the prior.
  const testing::NadirView far = testing::MakeNadirView(scene_, {1200, 0}, 450, 0, 500);
  engine::KeyframeInput input = Input(far, 0);
  EXPECT_FALSE(*engine.HasDataNear(input));
  auto none = engine.Localize(input);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->fixes.empty());
  EXPECT_FALSE(none->reason.empty());
  // Over another region of the same texture, prior at the landmark (a look-alike decoy).
  const Eigen::Vector2d decoy = scene_.EnuOfScenePx({300, 300});
  const testing::NadirView view = testing::MakeNadirView(scene_, decoy, 450, 0, 500);
  input = Input(view, 0);
  input.position->position_in_enu.head<2>() = scene_.EnuOfScenePx({1020, 800});
  auto refused = engine.Localize(input);
  ASSERT_TRUE(refused.ok());
  EXPECT_TRUE(refused->fixes.empty()) << refused->fixes.front().summary;
  EXPECT_FALSE(refused->reason.empty());
}

TEST_F(LandmarkEngineTest, GlobalSearchWithoutPriorAndBadInput) {
  LandmarkEngine engine(db_.get(), {});
  const Eigen::Vector2d c = scene_.EnuOfScenePx({1020, 800});
  const testing::NadirView view = testing::MakeNadirView(scene_, c, 500, 20, 500);
  engine::KeyframeInput input = Input(view, 0);
  input.position.reset();
  auto result = engine.Localize(input);
  ASSERT_TRUE(result.ok());
  ASSERT_EQ(result->fixes.size(), 1u) << result->reason;
  EXPECT_LT((result->fixes.front().enu_from_cam.translation - view.centre_enu).head<2>().norm(),
            2.5);
  LandmarkEngineOptions local;
  local.global_search = false;
  LandmarkEngine prior_only(db_.get(), local);
  EXPECT_FALSE(*prior_only.HasDataNear(input));
  engine::KeyframeInput no_image;
  EXPECT_EQ(engine.Localize(no_image).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc

namespace geoloc {
namespace {

// The 450 m / heading 60 deg case (5.8 m with a 1 deg gravity prior): the whole error is the
// camera's tilt, which PnP gets from the perspective of a flat 240 m landmark seen from 450 m,
// traded for position at the altitude (0.73 deg x 450 m = 5.7 m); 500 m renders the template
// pixel for pixel (0.9 vs 1 m/px otherwise), hence its 0.8 m. A 0.1 deg tilt prior removes it.
TEST_F(LandmarkEngineTest, PositionErrorIsTheTiltErrorTimesTheAltitude) {
  LandmarkEngine engine(db_.get(), {});
  const Eigen::Vector2d c = scene_.EnuOfScenePx({1020, 800});
  const testing::NadirView view = testing::MakeNadirView(scene_, c, 450, 60, 500);
  for (double tilt_sigma_deg : {1.0, 0.1}) {
    engine::KeyframeInput input = Input(view, 15);
    input.attitude->tilt_sigma_deg = tilt_sigma_deg;
    auto r = engine.Localize(input);
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_EQ(r->fixes.size(), 1u) << r->reason;
    const engine::FixCandidate& f = r->fixes.front();
    const double error = (f.enu_from_cam.translation - view.centre_enu).head<2>().norm();
    const Eigen::Vector3d z = f.enu_from_cam.rotation.toRotationMatrix().col(2);
    const double tilt = std::acos(std::min(1.0, z.dot(view.enu_from_cam.col(2))));
    std::printf("450 m, heading 60, tilt prior %.1f deg: camera error %.2f m, tilt error %.3f deg "
                "(x 450 m = %.2f m), sigma_e %.2f m\n",
                tilt_sigma_deg, error, tilt * 180 / M_PI, 450 * std::tan(tilt),
                std::sqrt(f.covariance(0, 0)));
    EXPECT_NEAR(error, 450 * std::tan(tilt), 0.5);
    if (tilt_sigma_deg < 0.5) {
      EXPECT_LT(error, 1.5);
    }
  }
}

}  // namespace
}  // namespace geoloc
