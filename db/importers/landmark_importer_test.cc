// Landmark import: CSV and GeoJSON GCP files and a GeoTIFF crop land in the store with their
// GCPs, ENU footprint and AKAZE features (the GeoTIFF's GCPs agree with its geotransform), and
// each refusal (fewer than 3 GCPs, collinear, badly conditioned, a GCP off the affine, bad CSV /
// GeoJSON content) is INVALID_ARGUMENT naming the file, with nothing written.
#include "db/importers/landmark_importer.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_format.h"
#include "common/geo/crs_transform.h"
#include "db/sqlite_database.h"
#include "tests/testing/synthetic_texture.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;
const GeodeticPoint kOrigin{47.3769, 8.5417, 455.0};

class LandmarkImporterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("landmark_import_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    image_ = testing::SyntheticAerialTexture(300, 200, 5, 10);
    png_ = (dir_ / "bridge.png").string();
    cv::imwrite(png_, image_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Template pixel -> ENU: 0.5 m/px, rotated 10 deg, at (120, -80).
  Eigen::Vector2d Enu(double u, double v) const {
    const double c = std::cos(0.1745), s = std::sin(0.1745);
    return {120 + 0.5 * (c * u + s * v), -80 + 0.5 * (s * u - c * v)};
  }
  GroundControlPoint Gcp(double u, double v, double off_m = 0) const {
    const Eigen::Vector2d en = Enu(u, v) + Eigen::Vector2d(off_m, 0);
    const GeodeticPoint g = frame_.ToGeodetic({en.x(), en.y(), 0});
    return {u, v, g.latitude_deg, g.longitude_deg, g.height_m};
  }
  std::string WriteCsv(const std::string& name, const std::vector<GroundControlPoint>& gcps) {
    const std::string path = (dir_ / name).string();
    std::ofstream out(path);
    out << "# bridge GCPs\npixel_x,pixel_y,lat,lon,h\n";
    for (const auto& g : gcps) {
      out << absl::StrFormat("%.3f,%.3f,%.10f,%.10f,%.3f\n", g.u_px, g.v_px, g.latitude_deg,
                             g.longitude_deg, g.height_m);
    }
    return path;
  }
  void ExpectRefused(const absl::StatusOr<LandmarkImportReport>& r, const std::string& file,
                     const std::string& words) {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_NE(r.status().message().find(file), std::string::npos) << r.status();
    EXPECT_NE(r.status().message().find(words), std::string::npos) << r.status();
    EXPECT_EQ(db_->CountReferences()->landmarks, 0u);
  }

  fs::path dir_;
  std::unique_ptr<SqliteDatabase> db_;
  LocalFrame frame_{kOrigin};
  cv::Mat image_;
  std::string png_;
  LandmarkImportOptions options_;
};

TEST_F(LandmarkImporterTest, CsvImportStoresGcpsFootprintAndAkaze) {
  const std::string csv = WriteCsv("bridge.csv", {Gcp(0, 0), Gcp(299, 0), Gcp(299, 199),
                                                  Gcp(0, 199), Gcp(150, 90)});
  auto report = ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->gcps, 5);
  EXPECT_NEAR(report->gsd_m, 0.5, 1e-3);
  EXPECT_LT(report->max_residual_m, 0.01);
  EXPECT_GT(report->features, 50);
  auto lm = db_->GetLandmark(report->landmark_id);
  ASSERT_TRUE(lm.ok());
  EXPECT_EQ(lm->name, "bridge.png");
  ASSERT_EQ(lm->gcps.size(), 5u);
  EXPECT_NEAR(lm->gcps[4].u_px, 150, 1e-9);
  // The footprint holds the template's outline (half a pixel beyond the corner centres).
  for (const Eigen::Vector2d c : {Enu(-0.5, -0.5), Enu(299.5, -0.5), Enu(299.5, 199.5),
                                  Enu(-0.5, 199.5)}) {
    EXPECT_GE(c.x(), lm->footprint.min_east_m - 1e-3);
    EXPECT_LE(c.x(), lm->footprint.max_east_m + 1e-3);
    EXPECT_GE(c.y(), lm->footprint.min_north_m - 1e-3);
    EXPECT_LE(c.y(), lm->footprint.max_north_m + 1e-3);
  }
  auto features = db_->GetFeatures(ReferenceKind::kLandmark, report->landmark_id, "AKAZE");
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_EQ(features->count, report->features);
  EXPECT_EQ(features->descriptor_bytes, 61);
  auto found = db_->QueryFootprints({100, -120, 140, -60}, ReferenceKind::kLandmark, 10);
  ASSERT_TRUE(found.ok());
  EXPECT_EQ(found->size(), 1u);
}

TEST_F(LandmarkImporterTest, GeoJsonGcps) {
  const std::string path = (dir_ / "bridge.geojson").string();
  std::ofstream out(path);
  out << R"({"type":"FeatureCollection","features":[)";
  const std::vector<GroundControlPoint> gcps = {Gcp(0, 0), Gcp(299, 0), Gcp(150, 199)};
  for (size_t i = 0; i < gcps.size(); ++i) {
    out << absl::StrFormat(R"(%s{"type":"Feature","geometry":{"type":"Point","coordinates":)"
                           R"([%.10f,%.10f,%.3f]},"properties":{"pixel_x":%.2f,"pixel_y":%.2f}})",
                           i ? "," : "", gcps[i].longitude_deg, gcps[i].latitude_deg,
                           gcps[i].height_m, gcps[i].u_px, gcps[i].v_px);
  }
  out << "]}";
  out.close();
  auto read = ReadGcpFile(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), 3u);
  EXPECT_NEAR((*read)[1].latitude_deg, gcps[1].latitude_deg, 1e-9);
  options_.name = "bridge";
  auto report = ImportLandmarkFiles(db_.get(), frame_, png_, path, options_);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(db_->GetLandmark(report->landmark_id)->name, "bridge");
}

TEST_F(LandmarkImporterTest, GeoTiffCropGcpsFromGeotransform) {
  const UtmPoint o = *ToUtm(kOrigin);
  const double gt[6] = {std::floor(o.easting_m) + 30, 0.25, 0, std::floor(o.northing_m) - 20,
                        0, -0.25};
  const std::string tif = (dir_ / "crop.tif").string();
  GDALAllRegister();
  GDALDataset* ds = GetGDALDriverManager()->GetDriverByName("GTiff")->Create(
      tif.c_str(), image_.cols, image_.rows, 3, GDT_Byte, nullptr);
  ASSERT_NE(ds, nullptr);
  ds->SetGeoTransform(const_cast<double*>(gt));
  OGRSpatialReference srs;
  srs.importFromEPSG(32632);
  ds->SetSpatialRef(&srs);
  std::vector<cv::Mat> bgr;
  cv::split(image_, bgr);
  for (int b = 0; b < 3; ++b) {
    ASSERT_EQ(ds->GetRasterBand(b + 1)->RasterIO(GF_Write, 0, 0, image_.cols, image_.rows,
                                                 bgr[2 - b].data, image_.cols, image_.rows,
                                                 GDT_Byte, 0, 0),
              CE_None);
  }
  GDALClose(ds);
  auto report = ImportLandmarkGeoTiff(db_.get(), frame_, tif, options_);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->gcps, 5);
  EXPECT_NEAR(report->gsd_m, 0.25, 0.01);  // UTM scale factor and grid convergence aside
  auto lm = db_->GetLandmark(report->landmark_id);
  ASSERT_TRUE(lm.ok());
  // Each GCP's UTM position is the geotransform at its pixel centre.
  for (const GroundControlPoint& g : lm->gcps) {
    const UtmPoint u = *ToUtm({g.latitude_deg, g.longitude_deg, g.height_m});
    EXPECT_NEAR(u.easting_m, gt[0] + (g.u_px + 0.5) * gt[1], 0.01);
    EXPECT_NEAR(u.northing_m, gt[3] + (g.v_px + 0.5) * gt[5], 0.01);
    EXPECT_NEAR(g.height_m, kOrigin.height_m, 0.01);
  }
}

TEST_F(LandmarkImporterTest, RefusesFewerThanThreeGcps) {
  const std::string csv = WriteCsv("two.csv", {Gcp(0, 0), Gcp(299, 199)});
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_), "two.csv",
                "at least 3");
}

TEST_F(LandmarkImporterTest, RefusesCollinearGcps) {
  const std::string csv = WriteCsv("line.csv", {Gcp(0, 0), Gcp(100, 66), Gcp(200, 133.4),
                                                Gcp(299, 199)});
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_), "line.csv",
                "collinear");
}

TEST_F(LandmarkImporterTest, RefusesBadlyConditionedFit) {
  // A thin sliver of GCPs passes a loose spread check but not a strict condition number.
  const std::string csv = WriteCsv("thin.csv", {Gcp(0, 0), Gcp(299, 0), Gcp(0, 12),
                                                Gcp(299, 12)});
  options_.min_spread_ratio = 0.01;
  options_.max_condition_number = 10;
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_), "thin.csv",
                "condition number");
}

TEST_F(LandmarkImporterTest, RefusesGcpOffTheAffine) {
  const std::string csv = WriteCsv("off.csv", {Gcp(0, 0), Gcp(299, 0), Gcp(299, 199),
                                               Gcp(0, 199, 25.0)});
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_), "off.csv",
                "residual");
}

TEST_F(LandmarkImporterTest, RefusesBadFiles) {
  const std::string csv = (dir_ / "cols.csv").string();
  std::ofstream(csv) << "x,y,lat,lon\n1,2,47,8\n";
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, csv, options_), "cols.csv",
                "pixel_x");
  const std::string json = (dir_ / "nopx.geojson").string();
  std::ofstream(json) << R"({"type":"FeatureCollection","features":[{"type":"Feature",)"
                         R"("geometry":{"type":"Point","coordinates":[8.5,47.3]},"properties":{}}]})";
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, json, options_), "nopx.geojson",
                "pixel_x");
  const std::string range = WriteCsv("range.csv", {Gcp(0, 0), Gcp(299, 0), Gcp(0, 199)});
  std::ofstream(range, std::ios::app) << "5,5,95,8,0\n";
  ExpectRefused(ImportLandmarkFiles(db_.get(), frame_, png_, range, options_), "range.csv",
                "out of range");
}

}  // namespace
}  // namespace geoloc
