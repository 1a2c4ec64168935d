// Real-data evaluation (issue 9), the CTest twin of tests/bench/realdata_eval.sh: orthorectified
// reference frames become maps, query frames are registered by the engine and the plain SIFT
// baseline in the same run and scored against their known poses. The bounds are about 1.5x the
// figures measured when this test was written (the engine registered none of these pairs then;
// see the README table); they catch regressions of the tools and of the baseline and keep
// every engine answer honest. Skipped (not passed) when the data is absent.
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"
#include "tests/testing/data_dir.h"
#include "tools/batch_localize.h"
#include "tools/geoid.h"
#include "tools/orthorectify.h"
#include "tools/posed_frame.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

struct Pair {
  std::string name;
  std::vector<std::string> references, queries;
  bool odm = false;
  double gsd_m = 5, wrong_min_m = 1500, wrong_max_m = 3000;
};

class RealDataEval : public ::testing::Test {
 protected:
  void SetUp() override {
    auto dir = testing::RealDataDir("orthority_aerial_testdata");
    if (!dir) GTEST_SKIP() << testing::RealDataMissing("orthority_aerial_testdata");
    data_ = *dir;
    out_ = fs::temp_directory_path() / ("geoloc_realdata_" + std::to_string(::getpid()));
    fs::remove_all(out_);
    fs::create_directories(out_);
  }
  void TearDown() override {
    if (!out_.empty()) fs::remove_all(out_);
  }

  // Builds the pair's map and runs the localize harness; the summary JSON.
  nlohmann::json Run(const Pair& pair) {
    const std::string cams = pair.odm ? (data_ / "odm/opensfm/reconstruction.json").string()
                                      : (data_ / "ngi/config.yaml").string();
    const std::string poses_file = pair.odm ? cams : (data_ / "io/ngi_xyz_opk.csv").string();
    const std::string dem_file =
        pair.odm ? (data_ / "odm/odm_dem/dsm.tif").string() : (data_ / "ngi/dem.tif").string();
    auto cameras = ReadInteriorParams(cams);
    auto poses = ReadExteriorParams(poses_file, "");
    auto dem = ReadDem(dem_file);
    EXPECT_TRUE(cameras.ok() && poses.ok() && dem.ok());
    if (!cameras.ok() || !poses.ok() || !dem.ok()) return {};
    auto geoid = Geoid::Load();
    EXPECT_TRUE(geoid.ok()) << geoid.status();
    auto pose_of = [&](const std::string& name) -> const PosedFrame& {
      for (const PosedFrame& p : *poses) {
        if (p.name == name) return p;
      }
      ADD_FAILURE() << "no pose " << name;
      return poses->front();
    };
    const std::string map = (out_ / (pair.name + ".sqlite")).string();
    std::unique_ptr<SqliteDatabase> db;
    std::unique_ptr<LocalFrame> frame;
    double offset = 0;
    for (const std::string& ref : pair.references) {
      const PosedFrame& pose = pose_of(ref);
      const CameraModel& camera = cameras->begin()->second;
      const cv::Mat image = cv::imread(
          (data_ / (pair.odm ? "odm/images" : "ngi") / (ref + ".tif")).string(), cv::IMREAD_COLOR);
      OrthorectifyOptions options;
      options.gsd_m = pair.gsd_m;
      auto ortho = Orthorectify(image, camera, pose, *dem, options);
      EXPECT_TRUE(ortho.ok()) << ortho.status();
      if (!ortho.ok()) return {};
      EXPECT_GT(cv::countNonZero(ortho->valid), 0.5 * ortho->valid.total());
      const std::string tif = (out_ / (ref + ".tif")).string();
      EXPECT_TRUE(WriteGeoTiff(*ortho, tif).ok());
      if (!db) {
        GeodeticPoint origin = *WorldToGeodetic(pose.world_crs, pose.world_from_cam.translation, 0);
        offset = pair.odm ? 0 : (*geoid)->UndulationM(origin.latitude_deg, origin.longitude_deg);
        origin.height_m = dem->heights.at<float>(dem->heights.rows / 2, dem->heights.cols / 2);
        DatabaseOptions create;
        create.create_if_missing = true;
        db = *SqliteDatabase::Open(map, create);
        MapMeta meta;
        meta.origin_latitude_deg = origin.latitude_deg;
        meta.origin_longitude_deg = origin.longitude_deg;
        meta.origin_height_m = origin.height_m + offset;
        meta.crs = UtmCrsFor(origin.latitude_deg, origin.longitude_deg);
        EXPECT_TRUE(db->InitMap(meta).ok());
        frame = std::make_unique<LocalFrame>(
            GeodeticPoint{meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
        DemImportOptions dem_options;
        dem_options.geoid_offset_m = offset;
        EXPECT_TRUE(ImportDemFile(db.get(), *frame, dem_file, dem_options).ok());
      }
      auto report = ImportOrthoFile(db.get(), *frame, tif, OrthoImportOptions());
      EXPECT_TRUE(report.ok()) << report.status();
    }
    db.reset();
    std::vector<LocalizeQuery> queries;
    std::mt19937 rng(17);  // the attitude prior's error, as `geoloc-photos localize` draws it
    for (const std::string& name : pair.queries) {
      const PosedFrame& pose = pose_of(name);
      LocalizeQuery q;
      q.name = name;
      q.image_path = (data_ / (pair.odm ? "odm/images" : "ngi") / (name + ".tif")).string();
      q.camera = cameras->begin()->second;
      const Rigid3d truth = *EnuFromCam(pose, *frame, offset);
      q.truth_kind = "pose";
      q.truth_position_enu = truth.translation;
      q.truth_enu_from_cam = truth.rotation;
      q.prior_position_enu = truth.translation;
      q.attitude_prior = GimbalLikePrior(truth.rotation, q.tilt_sigma_deg, q.yaw_sigma_deg, &rng);
      queries.push_back(q);
    }
    LocalizeOptions options;
    options.wrong_place_trials = 5;
    options.wrong_shift_min_m = pair.wrong_min_m;
    options.wrong_shift_max_m = pair.wrong_max_m;
    options.seed = 9;
    auto outcomes = RunLocalize(map, queries, options);
    EXPECT_TRUE(outcomes.ok()) << outcomes.status();
    if (!outcomes.ok()) return {};
    for (const TrialOutcome& o : *outcomes) {
      EXPECT_TRUE(o.truth_centre_known) << o.name;
      EXPECT_FALSE(o.engine.status.empty());
      EXPECT_FALSE(o.engine.reason.empty()) << "every engine answer carries its reason";
      if (o.trial == 0 && o.engine.registered) {
        // Whatever the engine does, an answer it gives must be near the truth. ODM: measured
        // 0.27-0.31 m. NGI: from 5.2 km a 0.5 deg tilt error moves the camera 45 m with the
        // footprint still right, and a 2 deg gimbal prior over a flat 4 km scene ties the tilt
        // loosely: measured 7-23 m, bound 1 % of the altitude.
        EXPECT_LT(o.engine.camera_h_error_m, pair.odm ? 1.0 : 52.0) << o.name;
      }
    }
    auto text = WriteLocalizeResults((out_ / pair.name).string(), map, *outcomes, options);
    EXPECT_TRUE(text.ok()) << text.status();
    return text.ok() ? nlohmann::json::parse(*text) : nlohmann::json();
  }

  fs::path data_, out_;
};

TEST_F(RealDataEval, NgiSameStripAndCrossStrip) {
  const nlohmann::json same = Run({"ngi_same", {"3324c_2015_1004_05_0184_RGB"},
                                   {"3324c_2015_1004_05_0182_RGB"}});
  ASSERT_FALSE(same.is_null());
  // Measured: baseline registered 0182 at 10.3 m image-centre error (2 px of the 5 m ortho),
  // the engine at 0.6 m.
  EXPECT_EQ(same["baseline"]["registered"], 1);
  EXPECT_LT(same["baseline"]["median_centre_error_m"].get<double>(), 15.4);
  EXPECT_EQ(same["engine"]["registered"], 1);
  EXPECT_LT(same["engine"]["median_centre_error_m"].get<double>(),
            same["baseline"]["median_centre_error_m"].get<double>());
  EXPECT_EQ(same["engine"]["false_acceptances"].get<int>(), 0);

  const nlohmann::json cross =
      Run({"ngi_cross", {"3324c_2015_1004_05_0182_RGB", "3324c_2015_1004_05_0184_RGB"},
           {"3324c_2015_1004_06_0251_RGB", "3324c_2015_1004_06_0253_RGB"}});
  ASSERT_FALSE(cross.is_null());
  // Measured: baseline 2/2, 16.2 m and 8.5 m; the engine 2/2, median 2.3 m. The 1.5-3 km
  // wrong-place shifts still overlap these 4 km footprints: the engine relocalizes from them.
  EXPECT_EQ(cross["baseline"]["registered"], 2);
  for (const auto& [name, p] : cross["baseline"]["per_photo"].items()) {
    EXPECT_LT(p["centre_error_m"].get<double>(), 24.3) << name;
  }
  EXPECT_EQ(cross["engine"]["registered"], 2);
  for (const auto& [name, p] : cross["engine"]["per_photo"].items()) {
    EXPECT_LT(p["centre_error_m"].get<double>(), 10.0) << name;
  }
  EXPECT_EQ(cross["engine"]["false_acceptances"].get<int>(), 0);
}

TEST_F(RealDataEval, OdmObliqueOnDsm) {
  Pair pair{"odm", {"100_0005_0018", "100_0005_0136"}, {"100_0005_0140", "100_0005_0142"}, true,
            0.2, 50, 500};
  const nlohmann::json odm = Run(pair);
  ASSERT_FALSE(odm.is_null());
  // Measured: baseline 2/2 at 4.6 m image-centre error (it ignores the strong k1 = -0.26 lens
  // distortion, as the plain script does).
  EXPECT_EQ(odm["baseline"]["registered"], 2);
  for (const auto& [name, p] : odm["baseline"]["per_photo"].items()) {
    EXPECT_LT(p["centre_error_m"].get<double>(), 6.9) << name;
  }
  // The engine (lens model, pose on the DSM): 2/2 within 2 m, camera 0.27-0.31 m measured.
  EXPECT_EQ(odm["engine"]["registered"], 2);
  EXPECT_EQ(odm["engine"]["within_2m"], 2);
  EXPECT_EQ(odm["engine"]["false_acceptances"].get<int>(), 0);
}

}  // namespace
}  // namespace geoloc
