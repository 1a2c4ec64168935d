// Street-view import: CSV forms (quaternion as the simulator writes, heading / pitch / roll),
// stored pose, intrinsics, footprint and precomputed SIFT features, idempotent re-import, one
// transaction per file (a bad row leaves the map unchanged), clear errors.
#include "db/importers/streetview_importer.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"
#include "db/map_cli.h"
#include "db/sqlite_database.h"

#include <sstream>

namespace geoloc {
namespace {

namespace fs = std::filesystem;

const GeodeticPoint kOrigin{55.6982, 13.1951, 40.0};

cv::Mat Texture(int seed) {
  cv::RNG rng(seed);
  cv::Mat img(240, 320, CV_8UC3, cv::Scalar(120, 120, 120));
  for (int i = 0; i < 150; ++i) {
    cv::circle(img, cv::Point(rng.uniform(0, 320), rng.uniform(0, 240)), rng.uniform(3, 20),
               cv::Scalar(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256)),
               cv::FILLED);
  }
  return img;
}

class StreetViewImporterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("streetview_import_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "streetview");
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    MapMeta meta;
    meta.origin_latitude_deg = kOrigin.latitude_deg;
    meta.origin_longitude_deg = kOrigin.longitude_deg;
    meta.origin_height_m = kOrigin.height_m;
    meta.crs = "EPSG:32633";
    ASSERT_TRUE(db_->InitMap(meta).ok());
    for (int i = 0; i < 3; ++i) {
      cv::imwrite((dir_ / "streetview" / absl::StrFormat("sv_%d.jpg", i)).string(), Texture(i));
    }
    cv::imwrite((dir_ / "photo.png").string(), Texture(9));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string path = (dir_ / name).string();
    std::ofstream(path) << text;
    return path;
  }
  // Three views 10 m apart along east, all looking north (the simulator's CSV form).
  std::string SimCsv() {
    std::string csv = "name,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz,fx,fy,cx,cy,width,"
                      "height\n";
    // Looking north, level: camera z = north, x = east, y = down.
    const Eigen::Matrix3d r = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
    const Eigen::Quaterniond q(r);
    for (int i = 0; i < 3; ++i) {
      const GeodeticPoint g = frame_.ToGeodetic({10.0 * i, 0, 2});
      csv += absl::StrFormat("sv_%d.jpg,%.9f,%.9f,%.3f,%.9f,%.9f,%.9f,%.9f,200,200,159.5,119.5,"
                             "320,240\n",
                             i, g.latitude_deg, g.longitude_deg, g.height_m, q.w(), q.x(), q.y(),
                             q.z());
    }
    return Write("streetview.csv", csv);
  }
  fs::path dir_;
  LocalFrame frame_{kOrigin};
  std::unique_ptr<SqliteDatabase> db_;
};

TEST_F(StreetViewImporterTest, ImportsTheSimulatorCsvWithFeaturesAndFootprints) {
  auto report = ImportStreetViewCsv(db_.get(), frame_, SimCsv(), StreetViewImportOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->source, "streetview");
  EXPECT_EQ(report->imported, 3);
  EXPECT_EQ(report->replaced, 0);
  EXPECT_GT(report->features, 300);
  // In front (north) of the first camera: found; behind it (south): nothing.
  auto ahead = db_->QueryFootprints({-1, 20, 1, 21}, ReferenceKind::kStreetView, 10);
  ASSERT_TRUE(ahead.ok());
  ASSERT_GE(ahead->size(), 1u);
  auto behind = db_->QueryFootprints({-1, -21, 1, -20}, ReferenceKind::kStreetView, 10);
  ASSERT_TRUE(behind.ok());
  EXPECT_TRUE(behind->empty());
  const int64_t id = ahead->front().id;
  auto view = db_->GetStreetView(id);
  ASSERT_TRUE(view.ok());
  EXPECT_EQ(view->name, "streetview/sv_0.jpg");
  EXPECT_EQ(view->width_px, 320);
  EXPECT_DOUBLE_EQ(view->fx_px, 200);
  const Eigen::Vector3d c =
      frame_.ToEnu({view->latitude_deg, view->longitude_deg, view->height_m});
  EXPECT_NEAR(c.x(), 0, 1e-3);
  EXPECT_NEAR(c.z(), 2, 1e-3);
  // Footprint: 60 m deep, a 77 deg wide wedge (fx 200 on 320 px) -> half width 60 sin 38.7.
  EXPECT_NEAR(view->footprint.max_north_m, 60, 1e-6);
  EXPECT_NEAR(view->footprint.max_east_m, 60 * std::sin(2 * std::atan(0.8) / 2), 0.5);
  auto features = db_->GetFeatures(ReferenceKind::kStreetView, id, "SIFT");
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_GT(features->count, 100);
  EXPECT_EQ(features->descriptor_bytes, 128);
  auto kps = DecodeKeypoints(features->keypoints, features->count);
  ASSERT_TRUE(kps.ok());
  for (const cv::KeyPoint& k : *kps) {
    ASSERT_TRUE(k.pt.x >= 0 && k.pt.x < 320 && k.pt.y >= 0 && k.pt.y < 240);
  }
}

TEST_F(StreetViewImporterTest, ReimportReplacesTheSource) {
  const std::string csv = SimCsv();
  ASSERT_TRUE(ImportStreetViewCsv(db_.get(), frame_, csv, StreetViewImportOptions()).ok());
  auto again = ImportStreetViewCsv(db_.get(), frame_, csv, StreetViewImportOptions());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->replaced, 3);
  auto counts = db_->CountReferences();
  ASSERT_TRUE(counts.ok());
  EXPECT_EQ(counts->street_views, 3u);
  auto all = db_->QueryFootprints({-500, -500, 500, 500}, ReferenceKind::kStreetView, 100);
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 3u);  // the old footprints went with their views
}

TEST_F(StreetViewImporterTest, HeadingPitchRollFormWithDefaultIntrinsics) {
  const GeodeticPoint g = frame_.ToGeodetic({0, 0, 2});
  const std::string csv = Write(
      "photos.csv", absl::StrFormat("image,lat,lon,h,heading_deg,pitch_deg,roll_deg\n"
                                    "photo.png,%.9f,%.9f,2,90,0,0\n",
                                    g.latitude_deg, g.longitude_deg));
  auto report = ImportStreetViewCsv(db_.get(), frame_, csv, StreetViewImportOptions());
  ASSERT_TRUE(report.ok()) << report.status();
  auto all = db_->QueryFootprints({-500, -500, 500, 500}, ReferenceKind::kStreetView, 10);
  ASSERT_TRUE(all.ok() && all->size() == 1u);
  auto view = db_->GetStreetView(all->front().id);
  ASSERT_TRUE(view.ok());
  // Looking east: the footprint reaches 60 m east, nothing west of the camera.
  EXPECT_NEAR(view->footprint.max_east_m, 60, 1e-6);
  EXPECT_NEAR(view->footprint.min_east_m, 0, 1e-6);
  // 60 deg default field of view; PNG re-encoded as JPEG.
  EXPECT_NEAR(view->fx_px, 160 / std::tan(M_PI / 6), 1e-6);
  ASSERT_GT(view->image_jpeg.size(), 2u);
  EXPECT_EQ(static_cast<unsigned char>(view->image_jpeg[0]), 0xFF);
  EXPECT_EQ(static_cast<unsigned char>(view->image_jpeg[1]), 0xD8);
}

TEST_F(StreetViewImporterTest, BadInputIsRefusedAndLeavesTheMapUnchanged) {
  EXPECT_EQ(ImportStreetViewCsv(db_.get(), frame_, Write("a.csv", "image,lat,lon,h\nx.jpg,1,2,3\n"),
                                StreetViewImportOptions())
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);  // no orientation
  EXPECT_EQ(ImportStreetViewCsv(db_.get(), frame_,
                                Write("b.csv", "image,lat,lon,h,heading_deg\nnone.jpg,1,2,3,0\n"),
                                StreetViewImportOptions())
                .status()
                .code(),
            absl::StatusCode::kNotFound);
  // Second row's file is not an image: nothing of the file lands.
  std::ofstream(dir_ / "junk.jpg") << "not a jpeg";
  const GeodeticPoint g = frame_.ToGeodetic({0, 0, 2});
  const std::string bad = Write(
      "c.csv", absl::StrFormat("image,lat,lon,h,heading_deg\nphoto.png,%.9f,%.9f,2,0\n"
                               "junk.jpg,%.9f,%.9f,2,0\n",
                               g.latitude_deg, g.longitude_deg, g.latitude_deg, g.longitude_deg));
  EXPECT_EQ(ImportStreetViewCsv(db_.get(), frame_, bad, StreetViewImportOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto counts = db_->CountReferences();
  ASSERT_TRUE(counts.ok());
  EXPECT_EQ(counts->street_views, 0u);
  StreetViewImportOptions orb;
  orb.features.detector = FeatureDetector::kOrb;
  EXPECT_EQ(orb.Validate().code(), absl::StatusCode::kInvalidArgument);
}

// geoloc-map import-streetview on a map file: the report line, then a re-import replacing it.
TEST_F(StreetViewImporterTest, MapCliImportStreetView) {
  const std::string map = (dir_ / "map.sqlite").string();
  const std::string csv = SimCsv();
  std::ostringstream out, err;
  ASSERT_EQ(RunMapCli({"init", map, "--origin", "55.6982,13.1951,40"}, out, err), kExitOk)
      << err.str();
  ASSERT_EQ(RunMapCli({"import-streetview", map, csv, "--name", "sim", "--max-features", "500"},
                      out, err),
            kExitOk)
      << err.str();
  EXPECT_NE(out.str().find("3 street views (0 replaced)"), std::string::npos) << out.str();
  ASSERT_EQ(RunMapCli({"import-streetview", map, csv, "--name", "sim"}, out, err), kExitOk);
  EXPECT_NE(out.str().find("3 street views (3 replaced)"), std::string::npos) << out.str();
  auto db = SqliteDatabase::Open(map, {});
  ASSERT_TRUE(db.ok());
  auto counts = (*db)->CountReferences();
  ASSERT_TRUE(counts.ok());
  EXPECT_EQ(counts->street_views, 3u);
  // Usage errors: a bad option value, --name with two inputs.
  EXPECT_EQ(RunMapCli({"import-streetview", map, csv, "--hfov-deg", "500"}, out, err), kExitUsage);
  EXPECT_NE(RunMapCli({"import-streetview", map, csv, csv, "--name", "x"}, out, err), kExitOk);
}

}  // namespace
}  // namespace geoloc
