// MarkerEngine over a real SQLite map: two surveyed floor markers rendered into a keyframe give
// camera fixes near the truth with consistent covariances; an unsurveyed marker gives none (it
// is reported as a sighting, with a pose when unknown_size_m is set); no
// markers near the prior or bad input are answered cleanly.
#include "engine/localization/markers/marker_engine.h"

#include <gtest/gtest.h>

#include "common/geo/geodetic.h"
#include "db/sqlite_database.h"
#include "engine/localization/markers/marker_scene_test_util.h"

namespace geoloc {
namespace {

constexpr double kLat = 47.3769, kLon = 8.5417, kH = 455;

class MarkerEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    MapMeta meta;
    meta.origin_latitude_deg = kLat;
    meta.origin_longitude_deg = kLon;
    meta.origin_height_m = kH;
    meta.crs = "EPSG:32632";
    ASSERT_TRUE(db_->InitMap(meta).ok());
    // Floor markers (marker z up = ENU up, x east) at ENU (0, 4, 0) and (1.5, 6, 0), 0.40 m.
    for (const auto& [id, east, north] : {std::tuple{7, 0.0, 4.0}, std::tuple{11, 1.5, 6.0}}) {
      testing::SyntheticMarker m;
      m.id = id;
      m.size_m = 0.4;
      m.world_from_marker = Rigid3d(Eigen::Quaterniond::Identity(), {east, north, 0});
      markers_.push_back(m);
      MarkerRecord r;
      r.dictionary = "DICT_4X4_50";
      r.marker_id = id;
      r.size_m = 0.4;
      const GeodeticPoint g = frame_.ToGeodetic({east, north, 0});
      r.latitude_deg = g.latitude_deg;
      r.longitude_deg = g.longitude_deg;
      r.height_m = g.height_m;
      r.footprint = {east - 0.2, north - 0.2, east + 0.2, north + 0.2};
      ASSERT_TRUE(db_->InsertMarker(r).ok());
    }
  }

  // Camera 3 m up (a mast, a low UAV) at the origin looking north, 40 deg down.
  Rigid3d EnuFromCam() const {
    const double pitch = 40 * M_PI / 180;
    Eigen::Matrix3d r;
    // Camera x = east, z (optical axis) = north tilted down, y = z cross x.
    const Eigen::Vector3d z(0, std::cos(pitch), -std::sin(pitch));
    const Eigen::Vector3d x(1, 0, 0);
    r.col(0) = x;
    r.col(1) = z.cross(x);
    r.col(2) = z;
    return Rigid3d(Eigen::Quaterniond(r), {0, 0, 3.0});
  }

  engine::KeyframeInput Input(const std::vector<testing::SyntheticMarker>& markers) const {
    const CameraModel camera = testing::SyntheticCamera640(500);
    const Rigid3d enu_from_cam = EnuFromCam();
    std::vector<int> drawn;
    const cv::Mat image = testing::RenderMarkers(
        testing::MakeTexturedBackground({640, 480}, 3), camera, enu_from_cam.Inverse(), markers,
        cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), {}, &drawn);
    EXPECT_EQ(drawn.size(), markers.size());
    engine::KeyframeInput input;
    input.image = std::make_shared<engine::KeyframeImage>(image);
    input.camera = camera;
    engine::PositionPrior prior;
    prior.position_in_enu = enu_from_cam.translation + Eigen::Vector3d(3, -2, 0);
    prior.horizontal_sigma_m = 5;
    input.position = prior;
    return input;
  }

  LocalFrame frame_{GeodeticPoint{kLat, kLon, kH}};
  std::unique_ptr<SqliteDatabase> db_;
  std::vector<testing::SyntheticMarker> markers_;
};

TEST_F(MarkerEngineTest, SurveyedMarkersGiveCameraFixes) {
  MarkerEngine engine(db_.get(), {});
  const engine::KeyframeInput input = Input(markers_);
  ASSERT_TRUE(*engine.HasDataNear(input));
  auto result = engine.Localize(input);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->fixes.size(), 2u) << result->reason;
  ASSERT_EQ(result->markers.size(), 2u);
  for (const engine::MarkerSighting& m : result->markers) {
    EXPECT_TRUE(m.surveyed);
    EXPECT_TRUE(m.has_pose);
    EXPECT_DOUBLE_EQ(m.size_m, 0.4);
  }
  const Rigid3d truth = EnuFromCam();
  for (const engine::FixCandidate& fix : result->fixes) {
    EXPECT_EQ(fix.source, ReferenceKind::kMarker);
    const Eigen::Vector3d e = fix.enu_from_cam.translation - truth.translation;
    const Eigen::Matrix3d cov = fix.covariance.topLeftCorner<3, 3>();
    const double nees = e.dot(cov.ldlt().solve(e));
    std::printf("%s: error %.3f m, NEES %.2f\n", fix.summary.c_str(), e.norm(), nees);
    EXPECT_LT(e.norm(), 0.15);  // 0.4 m markers 5-7 m away
    EXPECT_LT(nees, 14.2);      // chi2(3) 99.7 %
    const double angle = fix.enu_from_cam.rotation.angularDistance(truth.rotation) * 180 / M_PI;
    EXPECT_LT(angle, 3.0);
  }
  // Most precise first (position sigma from the corner residuals).
  EXPECT_LE(std::sqrt(result->fixes[0].covariance.topLeftCorner<3, 3>().trace()),
            std::sqrt(result->fixes[1].covariance.topLeftCorner<3, 3>().trace()));
}

TEST_F(MarkerEngineTest, UnsurveyedMarkersAndEmptyRegionsGiveNoFix) {
  MarkerEngine engine(db_.get(), {});
  testing::SyntheticMarker stranger = markers_[0];
  stranger.id = 23;  // not in the map
  auto none = engine.Localize(Input({stranger}));
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->fixes.empty());
  EXPECT_EQ(none->reason, "no surveyed marker seen (1 other marker(s))");
  // The stranger is still reported (the session geolocates it): without a pose by default...
  ASSERT_EQ(none->markers.size(), 1u);
  EXPECT_EQ(none->markers[0].marker_id, 23);
  EXPECT_EQ(none->markers[0].dictionary, "DICT_4X4_50");
  EXPECT_FALSE(none->markers[0].surveyed);
  EXPECT_FALSE(none->markers[0].has_pose);
  // ... and with its PnP pose when the server is told the size of markers not in the map.
  MarkerEngineOptions sized;
  sized.unknown_size_m = 0.4;
  auto posed = MarkerEngine(db_.get(), sized).Localize(Input({stranger}));
  ASSERT_TRUE(posed.ok());
  ASSERT_EQ(posed->markers.size(), 1u);
  ASSERT_TRUE(posed->markers[0].has_pose);
  const Eigen::Vector3d in_cam = EnuFromCam().Inverse() * stranger.world_from_marker.translation;
  EXPECT_LT((posed->markers[0].cam_from_marker.translation - in_cam).norm(), 0.1);
  EXPECT_GT(posed->markers[0].covariance(2, 2), 0);
  sized.unknown_size_m = -1;
  EXPECT_FALSE(sized.Validate().ok());
  engine::KeyframeInput far = Input(markers_);
  far.position->position_in_enu = {5000, 0, 0};
  EXPECT_FALSE(*engine.HasDataNear(far));
  auto empty = engine.Localize(far);
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->fixes.empty());
  EXPECT_EQ(empty->reason, "no surveyed markers near the prior");
  engine::KeyframeInput no_image;
  EXPECT_EQ(engine.Localize(no_image).status().code(), absl::StatusCode::kInvalidArgument);
  MarkerEngineOptions bad;
  bad.visibility_m = 0;
  EXPECT_FALSE(MarkerEngine(db_.get(), bad).Localize(Input(markers_)).ok());
}

}  // namespace
}  // namespace geoloc
