// StreetViewEngine over a real SQLite map filled by the street-view importer: six facades'
// street views 40 m apart along a street, all looking north; the keyframe is taken from 6 m
// above and 3 m east of one of them, pitched down 20 deg, of a two-depth scene. The engine
// must recognize that street view and return the camera rotation and a position on the ray
// from the street view (placed by the prior) close to the truth; without the right street
// view in reach it must refuse. With the keyframe's VO map points (the two-depth scene's points
// in a VO frame of another scale, rotation and origin) the engine runs seed 000 section 4.1's
// PnP: with the session's metric scale the whole camera position is fixed.
#include "engine/localization/streetview/streetview_engine.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_format.h"
#include "db/importers/streetview_importer.h"
#include "db/sqlite_database.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;
namespace svt = streetview::testing;

const GeodeticPoint kOrigin{55.70, 13.19, 40.0};
// Looking north, level: camera x = east, y = down, z = north.
const Eigen::Matrix3d kEnuFromSv = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();

class StreetViewEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("streetview_engine_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    MapMeta meta;
    meta.origin_latitude_deg = kOrigin.latitude_deg;
    meta.origin_longitude_deg = kOrigin.longitude_deg;
    meta.origin_height_m = kOrigin.height_m;
    meta.crs = "EPSG:32633";
    ASSERT_TRUE(db_->InitMap(meta).ok());
    std::string csv = "image,lat,lon,h,qw,qx,qy,qz,fx,fy,cx,cy\n";
    const Eigen::Quaterniond q(kEnuFromSv);
    const cv::Matx33d K = svt::TestK();
    for (int i = 0; i < 6; ++i) {
      cv::imwrite((dir_ / absl::StrFormat("sv_%d.png", i)).string(), svt::Facade(i));
      const GeodeticPoint g = frame_.ToGeodetic(SvPosition(i));
      csv += absl::StrFormat("sv_%d.png,%.10f,%.10f,%.4f,%.12f,%.12f,%.12f,%.12f,%g,%g,%g,%g\n", i,
                             g.latitude_deg, g.longitude_deg, g.height_m, q.w(), q.x(), q.y(),
                             q.z(), K(0, 0), K(1, 1), K(0, 2), K(1, 2));
    }
    std::ofstream(dir_ / "street.csv") << csv;
    auto report = ImportStreetViewCsv(db_.get(), frame_, (dir_ / "street.csv").string(),
                                      StreetViewImportOptions());
    ASSERT_TRUE(report.ok()) << report.status();
    ASSERT_EQ(report->imported, 6);
  }
  void TearDown() override { fs::remove_all(dir_); }
  static Eigen::Vector3d SvPosition(int i) { return {40.0 * i, 0, 2}; }

  // The keyframe seen from 3 m east, 6 m above street view `i`, pitched down 20 deg.
  engine::KeyframeInput Keyframe(int i, Eigen::Vector3d* true_position, Eigen::Matrix3d* true_rot) {
    const cv::Vec3d centre_in_sv(3, -6, 0);
    const cv::Matx33d R = svt::PitchDown(20);
    const cv::Mat image = svt::TwoPlaneQuery(svt::Facade(i), 20, 28, centre_in_sv, R, 5);
    engine::KeyframeInput input;
    input.image = std::make_shared<engine::KeyframeImage>(image);
    input.camera.K = svt::TestK();
    input.camera.width = 640;
    input.camera.height = 480;
    *true_position = SvPosition(i) + kEnuFromSv * Eigen::Vector3d(3, -6, 0);
    Eigen::Matrix3d r;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) r(a, b) = R(a, b);
    }
    *true_rot = kEnuFromSv * r.transpose();  // enu_from_query
    return input;
  }

  fs::path dir_;
  LocalFrame frame_{kOrigin};
  std::unique_ptr<SqliteDatabase> db_;
};

TEST_F(StreetViewEngineTest, RecognizesTheStreetViewAndFixesThePose) {
  auto engine = StreetViewEngine::Create(db_.get(), StreetViewEngineOptions());
  ASSERT_TRUE(engine.ok()) << engine.status();
  EXPECT_EQ((*engine)->cache_stats().loaded_views, 0u);  // nothing read at creation
  Eigen::Vector3d truth;
  Eigen::Matrix3d true_rot;
  engine::KeyframeInput input = Keyframe(3, &truth, &true_rot);
  engine::PositionPrior prior;
  prior.position_in_enu = truth + Eigen::Vector3d(6, -4, 1);
  prior.horizontal_sigma_m = 10;
  input.position = prior;
  // The attitude prior (pitched 20 deg down): no virtual view turns it nearer the horizon by
  // more than 5 deg, so only the keyframe itself is searched.
  engine::CameraAttitudePrior attitude;
  attitude.enu_from_cam = Eigen::Quaterniond(true_rot);
  input.attitude = attitude;
  auto has = (*engine)->HasDataNear(input);
  ASSERT_TRUE(has.ok() && *has);
  auto result = (*engine)->Localize(input);
  // The prior's cell was loaded through the footprint R*Tree: the six views, one index.
  EXPECT_EQ((*engine)->cache_stats().loaded_views, 6u);
  EXPECT_EQ((*engine)->cache_stats().cells, 1u);
  EXPECT_NE(result->fixes.empty() ? std::string::npos : result->fixes[0].summary.find("1 views"),
            std::string::npos);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->fixes.size(), 1u) << result->reason;
  const engine::FixCandidate& fix = result->fixes[0];
  EXPECT_EQ(fix.source, ReferenceKind::kStreetView);
  auto ids = db_->QueryFootprints({119, 1, 121, 2}, ReferenceKind::kStreetView, 10);
  ASSERT_TRUE(ids.ok());
  // The street view at 120 m east is the 4th imported (ids in import order).
  auto sv = db_->GetStreetView(fix.reference_id);
  ASSERT_TRUE(sv.ok());
  EXPECT_EQ(sv->name, "street/sv_3.png");
  const Eigen::Matrix3d rot_err = fix.enu_from_cam.rotation.toRotationMatrix() * true_rot.transpose();
  const double angle_deg = Eigen::AngleAxisd(rot_err).angle() * 180 / M_PI;
  EXPECT_LT(angle_deg, 2.0) << fix.summary;
  // On the ray (from the street view through the true centre): the component of the error
  // across the ray is small; along it the prior's offset projects.
  const Eigen::Vector3d ray = (truth - SvPosition(3)).normalized();
  const Eigen::Vector3d err = fix.enu_from_cam.translation - truth;
  const Eigen::Vector3d across = err - err.dot(ray) * ray;
  EXPECT_LT(across.norm(), 1.0) << fix.summary;
  EXPECT_NEAR(err.dot(ray), (prior.position_in_enu - truth).dot(ray), 1.5);
  // The covariance is wide along the ray, tight across.
  const Eigen::Matrix3d P = fix.covariance.topLeftCorner<3, 3>();
  EXPECT_GT(ray.dot(P * ray), 900.0);
  const Eigen::Vector3d side = ray.cross(Eigen::Vector3d::UnitZ()).normalized();
  EXPECT_LT(side.dot(P * side), 25.0);
  std::printf("%s (%.0f ms)\n", fix.summary.c_str(), result->elapsed_ms);
}

// The keyframe's map points: on a grid of keyframe pixels, the two-depth scene's point seen
// there (the near plane z = 20 m where it shows the reference's upper half, else the far plane
// z = 28 m), in a VO frame x_vo = s R x_sv + t, observed with 0.5 px noise.
std::vector<engine::MapPointObservation> MapPoints(double vo_scale, uint64_t seed) {
  const cv::Matx33d K = svt::TestK();
  const cv::Vec3d centre(3, -6, 0);
  const cv::Matx33d R = svt::PitchDown(20);
  const cv::Matx33d H_near_inv = svt::PlaneHomography(20, centre, R).inv();
  const cv::Matx33d H_far_inv = svt::PlaneHomography(28, centre, R).inv();
  const Eigen::Matrix3d vo_rot =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  const Eigen::Vector3d vo_t(4.0, -2.5, 11.0);
  cv::RNG rng(seed);
  std::vector<engine::MapPointObservation> points;
  for (int a = 0; a < 9; ++a) {
    for (int b = 0; b < 12; ++b) {
      const cv::Vec3d q((b + 0.5) * 640 / 12.0, (a + 0.5) * 480 / 9.0, 1.0);
      auto in_ref = [](const cv::Matx33d& H, const cv::Vec3d& x) {
        const cv::Vec3d r = H * x;
        return cv::Point2d(r[0] / r[2], r[1] / r[2]);
      };
      const cv::Point2d near = in_ref(H_near_inv, q), far = in_ref(H_far_inv, q);
      double depth = 0;
      if (near.x >= 0 && near.x < 640 && near.y >= 0 && near.y < 240) {
        depth = 20;
      } else if (far.x >= 0 && far.x < 640 && far.y >= 0 && far.y < 480) {
        depth = 28;
      } else {
        continue;
      }
      const cv::Vec3d ray = R.t() * (K.inv() * q);  // in the street view's frame
      const double lambda = (depth - centre[2]) / ray[2];
      const cv::Vec3d x = centre + lambda * ray;
      engine::MapPointObservation m;
      m.point_id = static_cast<uint64_t>(a * 12 + b + 1);
      m.point_in_vo = vo_scale * vo_rot * Eigen::Vector3d(x[0], x[1], x[2]) + vo_t;
      m.pixel = Eigen::Vector2d(q[0] + rng.gaussian(0.5), q[1] + rng.gaussian(0.5));
      points.push_back(m);
    }
  }
  return points;
}

TEST_F(StreetViewEngineTest, PnpAgainstTheKeyframesMapPoints) {
  auto engine = StreetViewEngine::Create(db_.get(), StreetViewEngineOptions());
  ASSERT_TRUE(engine.ok()) << engine.status();
  Eigen::Vector3d truth;
  Eigen::Matrix3d true_rot;
  engine::KeyframeInput input = Keyframe(3, &truth, &true_rot);
  const double vo_scale = 0.37;  // VO units per metre
  input.map_points = MapPoints(vo_scale, 11);
  ASSERT_GT(input.map_points.size(), 60u);
  engine::PositionPrior prior;
  prior.position_in_enu = truth + Eigen::Vector3d(6, -4, 1);
  prior.horizontal_sigma_m = 10;
  input.position = prior;
  engine::CameraAttitudePrior attitude;
  attitude.enu_from_cam = Eigen::Quaterniond(true_rot);
  input.attitude = attitude;
  auto rotation_error_deg = [&](const engine::FixCandidate& fix) {
    return Eigen::AngleAxisd(fix.enu_from_cam.rotation.toRotationMatrix() * true_rot.transpose())
               .angle() * 180 / M_PI;
  };
  const Eigen::Vector3d ray = (truth - SvPosition(3)).normalized();
  // With the session's metric scale: the camera position itself (truth 6.7 m from the view).
  input.vo_metres_per_unit = 1.0 / vo_scale;
  auto scaled = (*engine)->Localize(input);
  ASSERT_TRUE(scaled.ok()) << scaled.status();
  ASSERT_EQ(scaled->fixes.size(), 1u) << scaled->reason;
  const engine::FixCandidate& fix = scaled->fixes[0];
  EXPECT_EQ(db_->GetStreetView(fix.reference_id)->name, "street/sv_3.png");
  EXPECT_NE(fix.summary.find("PnP against"), std::string::npos) << fix.summary;
  const double error = (fix.enu_from_cam.translation - truth).norm();
  std::printf("PnP with scale: position error %.3f m, rotation error %.3f deg\n  %s\n", error,
              rotation_error_deg(fix), fix.summary.c_str());
  EXPECT_LT(error, 0.5);
  EXPECT_LT(rotation_error_deg(fix), 0.5);
  // The covariance is tight in every direction (street-view sigma 2 m dominates).
  const Eigen::Matrix3d P = fix.covariance.topLeftCorner<3, 3>();
  EXPECT_LT(ray.dot(P * ray), 9.0);
  // Without a scale: the direction from the street view by PnP, the distance by the prior.
  input.vo_metres_per_unit.reset();
  auto unscaled = (*engine)->Localize(input);
  ASSERT_TRUE(unscaled.ok());
  ASSERT_EQ(unscaled->fixes.size(), 1u) << unscaled->reason;
  const Eigen::Vector3d err = unscaled->fixes[0].enu_from_cam.translation - truth;
  const Eigen::Vector3d across = err - err.dot(ray) * ray;
  std::printf("PnP without scale: across the direction %.3f m\n", across.norm());
  EXPECT_LT(across.norm(), 0.5);
  EXPECT_NEAR(err.dot(ray), (prior.position_in_enu - truth).dot(ray), 0.5);
  EXPECT_GT(ray.dot(unscaled->fixes[0].covariance.topLeftCorner<3, 3>() * ray), 900.0);
  // Too few map points: the essential-matrix fix, which says why.
  input.map_points.resize(5);
  auto few = (*engine)->Localize(input);
  ASSERT_TRUE(few.ok());
  ASSERT_EQ(few->fixes.size(), 1u) << few->reason;
  EXPECT_NE(few->fixes[0].summary.find("no PnP: 5 map points < 12"), std::string::npos)
      << few->fixes[0].summary;
  // Map points of another scene (shuffled positions): PnP finds no consensus, E fix instead.
  input.map_points = MapPoints(vo_scale, 11);
  std::vector<Eigen::Vector3d> positions;
  for (const auto& m : input.map_points) positions.push_back(m.point_in_vo);
  for (size_t k = 0; k < input.map_points.size(); ++k) {
    input.map_points[k].point_in_vo = positions[(k * 37 + 11) % positions.size()];
  }
  auto wrong = (*engine)->Localize(input);
  ASSERT_TRUE(wrong.ok());
  ASSERT_EQ(wrong->fixes.size(), 1u) << wrong->reason;
  EXPECT_NE(wrong->fixes[0].summary.find("no PnP"), std::string::npos) << wrong->fixes[0].summary;
}

TEST_F(StreetViewEngineTest, GlobalModeAndRefusals) {
  auto engine = StreetViewEngine::Create(db_.get(), StreetViewEngineOptions());
  ASSERT_TRUE(engine.ok());
  Eigen::Vector3d truth;
  Eigen::Matrix3d true_rot;
  engine::KeyframeInput input = Keyframe(1, &truth, &true_rot);
  // No prior: the global mode finds it too.
  auto global = (*engine)->Localize(input);
  ASSERT_TRUE(global.ok());
  ASSERT_EQ(global->fixes.size(), 1u) << global->reason;
  EXPECT_EQ(db_->GetStreetView(global->fixes[0].reference_id)->name, "street/sv_1.png");
  // A prior 150 m away: the right street view is out of reach; nothing wrong is accepted.
  engine::PositionPrior far;
  far.position_in_enu = truth + Eigen::Vector3d(150, 0, 0);
  far.horizontal_sigma_m = 5;
  input.position = far;
  auto refused = (*engine)->Localize(input);
  ASSERT_TRUE(refused.ok());
  EXPECT_TRUE(refused->fixes.empty());
  EXPECT_FALSE(refused->reason.empty());
  // A map larger than max_global_views: no prior gives no fix and says why (not an error).
  StreetViewEngineOptions small;
  small.recognizer.max_global_views = 5;
  auto small_engine = StreetViewEngine::Create(db_.get(), small);
  ASSERT_TRUE(small_engine.ok());
  input.position.reset();
  auto too_many = (*small_engine)->Localize(input);
  ASSERT_TRUE(too_many.ok()) << too_many.status();
  EXPECT_TRUE(too_many->fixes.empty());
  EXPECT_NE(too_many->reason.find("max_global_views"), std::string::npos) << too_many->reason;
  // Global search off and no prior: HasDataNear says no.
  StreetViewEngineOptions local;
  local.global_search = false;
  auto local_engine = StreetViewEngine::Create(db_.get(), local);
  ASSERT_TRUE(local_engine.ok());
  input.position.reset();
  auto has = (*local_engine)->HasDataNear(input);
  ASSERT_TRUE(has.ok());
  EXPECT_FALSE(*has);
}

}  // namespace
}  // namespace geoloc
