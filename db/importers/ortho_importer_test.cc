// Tests of the importers: GeoTIFF round trip (tiles, overlap, pixels, georeference, features,
// footprints found across tile borders), idempotent re-import, corrupt and non-georeferenced
// rasters leaving the map unchanged, world-file and XYZ imports landing on the same ground as
// the GeoTIFF (CRS independence), DEM import, and the real Landsat GeoTIFF when present.
#include "db/importers/ortho_importer.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <set>

#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"
#include "tests/testing/data_dir.h"
#include "tests/testing/synthetic_texture.h"
#include "common/geo/raster_georeference.h"
#include "engine/localization/terrain.h"
#include "db/sqlite_database.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;
const GeodeticPoint kOrigin{47.3769, 8.5417, 455.0};

// Writes `image` (BGR or CV_32F) as a GeoTIFF with `gt` in `epsg`.
void WriteGeoTiff(const std::string& path, const cv::Mat& image, const double gt[6], int epsg,
                  double nodata = std::nan("")) {
  GDALAllRegister();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  const bool heights = image.type() == CV_32F;
  GDALDataset* ds = driver->Create(path.c_str(), image.cols, image.rows, heights ? 1 : 3,
                                   heights ? GDT_Float32 : GDT_Byte, nullptr);
  ASSERT_NE(ds, nullptr);
  ds->SetGeoTransform(const_cast<double*>(gt));
  OGRSpatialReference srs;
  srs.importFromEPSG(epsg);
  ds->SetSpatialRef(&srs);
  if (heights) {
    if (!std::isnan(nodata)) ds->GetRasterBand(1)->SetNoDataValue(nodata);
    ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Write, 0, 0, image.cols, image.rows, image.data,
                                             image.cols, image.rows, GDT_Float32, 0, 0),
              CE_None);
  } else {
    std::vector<cv::Mat> bgr;
    cv::split(image, bgr);
    for (int b = 0; b < 3; ++b) {
      ASSERT_EQ(ds->GetRasterBand(b + 1)->RasterIO(GF_Write, 0, 0, image.cols, image.rows,
                                                   bgr[2 - b].data, image.cols, image.rows,
                                                   GDT_Byte, 0, 0),
                CE_None);
    }
  }
  GDALClose(ds);
}

class OrthoImporterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("ortho_import_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok());
    db_ = std::move(*db);
    const UtmPoint o = *ToUtm(kOrigin);
    e0_ = std::floor(o.easting_m) - 50;
    n0_ = std::floor(o.northing_m) + 40;
    image_ = testing::SyntheticAerialTexture(1100, 900, 17, 14);
    const double gt[6] = {e0_, 0.1, 0, n0_, 0, -0.1};
    tif_ = (dir_ / "site.tif").string();
    WriteGeoTiff(tif_, image_, gt, 32632);
  }
  void TearDown() override { fs::remove_all(dir_); }
  OrthoImportOptions Options() const {
    OrthoImportOptions options;
    options.features.max_features = 500;  // keep the test fast
    return options;
  }
  ReferenceCounts Counts() { return *db_->CountReferences(); }

  fs::path dir_;
  std::unique_ptr<SqliteDatabase> db_;
  LocalFrame frame_{kOrigin};
  double e0_ = 0, n0_ = 0;
  cv::Mat image_;
  std::string tif_;
};

TEST_F(OrthoImporterTest, GeoTiffRoundTrip) {
  auto report = ImportOrthoFile(db_.get(), frame_, tif_, Options());
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->source_name, "site.tif");
  EXPECT_EQ(report->crs, "EPSG:32632");
  EXPECT_EQ(report->tiles, 6);  // columns at 0, 448, 896; rows at 0, 448
  EXPECT_EQ(report->replaced, 0);
  EXPECT_NEAR(report->gsd_m, 0.1, 1e-3);
  EXPECT_GT(report->features, 6 * 300);
  EXPECT_EQ(Counts().ortho_tiles, 6u);

  auto all = db_->QueryFootprints(report->coverage, ReferenceKind::kOrthoTile, 100);
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all->size(), 6u);
  for (const ReferenceFootprint& f : *all) {
    auto tile = db_->GetOrthoTile(f.id);
    ASSERT_TRUE(tile.ok());
    int row = 0, col = 0;
    ASSERT_EQ(std::sscanf(tile->name.c_str(), "site.tif/r%d_c%d", &row, &col), 2) << tile->name;
    const cv::Rect window(448 * col, 448 * row, std::min(512, 1100 - 448 * col),
                          std::min(512, 900 - 448 * row));
    EXPECT_EQ(tile->width_px, window.width);
    EXPECT_EQ(tile->height_px, window.height);
    EXPECT_DOUBLE_EQ(tile->geotransform[0], e0_ + 0.1 * window.x);
    EXPECT_DOUBLE_EQ(tile->geotransform[3], n0_ - 0.1 * window.y);
    const cv::Mat decoded = cv::imdecode(
        std::vector<uchar>(tile->image_png.begin(), tile->image_png.end()), cv::IMREAD_COLOR);
    EXPECT_EQ(cv::norm(decoded, image_(window), cv::NORM_INF), 0.0) << tile->name;  // lossless
    auto features = db_->GetFeatures(ReferenceKind::kOrthoTile, f.id, "SIFT");
    ASSERT_TRUE(features.ok());
    EXPECT_GT(features->count, 100);
    EXPECT_EQ(features->descriptor_bytes, 128);
  }
  // A point on the border between columns 0 and 1 (inside the overlap) finds both tiles, and a
  // point in the four-tile overlap corner finds four.
  RasterGrid grid{"EPSG:32632", {e0_, 0.1, 0, n0_, 0, -0.1}, 1100, 900};
  auto map = RasterToEnu::Create(grid, frame_);
  ASSERT_TRUE(map.ok());
  auto at = [&](double col, double row) {
    const Eigen::Vector2d p = map->EnuAt(col, row);
    return *db_->QueryFootprints({p.x(), p.y(), p.x(), p.y()}, ReferenceKind::kOrthoTile, 10);
  };
  EXPECT_EQ(at(480, 100).size(), 2u);
  EXPECT_EQ(at(480, 480).size(), 4u);
  EXPECT_EQ(at(100, 100).size(), 1u);
  EXPECT_EQ(at(1200, 100).size(), 0u);
}

TEST_F(OrthoImporterTest, ReimportIsIdempotentAndErrorsLeaveTheMapUnchanged) {
  ASSERT_TRUE(ImportOrthoFile(db_.get(), frame_, tif_, Options()).ok());
  const ReferenceCounts before = Counts();
  auto again = ImportOrthoFile(db_.get(), frame_, tif_, Options());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->replaced, 6);
  EXPECT_EQ(Counts().ortho_tiles, before.ortho_tiles);
  auto ids = db_->QueryFootprints({-1e6, -1e6, 1e6, 1e6}, ReferenceKind::kOrthoTile, 100);
  EXPECT_EQ(ids->size(), 6u);

  // Corrupt: a truncated copy of the GeoTIFF, and random bytes named .tif.
  const std::string truncated = (dir_ / "truncated.tif").string();
  {
    std::ifstream in(tif_, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
    std::ofstream(dir_ / "noise.tif", std::ios::binary) << std::string(5000, '\x5a');
  }
  auto t = ImportOrthoFile(db_.get(), frame_, truncated, Options());
  EXPECT_FALSE(t.ok());
  auto n = ImportOrthoFile(db_.get(), frame_, (dir_ / "noise.tif").string(), Options());
  EXPECT_EQ(n.status().code(), absl::StatusCode::kInvalidArgument);
  // Not georeferenced: a plain PNG.
  const std::string png = (dir_ / "plain.png").string();
  cv::imwrite(png, image_);
  auto p = ImportOrthoFile(db_.get(), frame_, png, Options());
  EXPECT_EQ(p.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(p.status().message().find("not georeferenced"), std::string::npos) << p.status();
  EXPECT_EQ(Counts().ortho_tiles, before.ortho_tiles);
  EXPECT_EQ(db_->QueryFootprints({-1e6, -1e6, 1e6, 1e6}, ReferenceKind::kOrthoTile, 100)->size(),
            6u);
}

TEST_F(OrthoImporterTest, WorldFileAndXyzLandOnTheSameGround) {
  // PNG + world file (pixel-centre convention) needs --crs.
  const std::string png = (dir_ / "site_wf.png").string();
  cv::imwrite(png, image_);
  std::ofstream(dir_ / "site_wf.pgw") << "0.1\n0\n0\n-0.1\n"
                                      << std::setprecision(12) << e0_ + 0.05 << "\n"
                                      << n0_ - 0.05 << "\n";
  auto missing_crs = ImportOrthoFile(db_.get(), frame_, png, Options());
  EXPECT_EQ(missing_crs.status().code(), absl::StatusCode::kFailedPrecondition);
  OrthoImportOptions options = Options();
  options.crs_override = "EPSG:32632";
  auto wf = ImportOrthoFile(db_.get(), frame_, png, options);
  ASSERT_TRUE(wf.ok()) << wf.status();
  auto tif = ImportOrthoFile(db_.get(), frame_, tif_, Options());
  ASSERT_TRUE(tif.ok());
  EXPECT_NEAR(wf->coverage.min_east_m, tif->coverage.min_east_m, 1e-6);
  EXPECT_NEAR(wf->coverage.max_north_m, tif->coverage.max_north_m, 1e-6);

  // XYZ: 2 x 2 web-mercator tiles at zoom 19 around the origin.
  const int zoom = 19;
  const double n = std::ldexp(1.0, zoom);
  const int x0 = static_cast<int>((kOrigin.longitude_deg + 180) / 360 * n);
  const double lat = kOrigin.latitude_deg * M_PI / 180;
  const int y0 = static_cast<int>((1 - std::asinh(std::tan(lat)) / M_PI) / 2 * n);
  for (int dx = 0; dx < 2; ++dx) {
    for (int dy = 0; dy < 2; ++dy) {
      const fs::path d = dir_ / "xyz" / std::to_string(zoom) / std::to_string(x0 + dx);
      fs::create_directories(d);
      cv::imwrite((d / (std::to_string(y0 + dy) + ".png")).string(),
                  testing::SyntheticAerialTexture(256, 256, 100 + 2 * dx + dy));
    }
  }
  auto xyz = ImportXyzDirectory(db_.get(), frame_, (dir_ / "xyz").string(), -1, Options());
  ASSERT_TRUE(xyz.ok()) << xyz.status();
  EXPECT_EQ(xyz->source_name, "xyz:xyz/z19");
  EXPECT_EQ(xyz->crs, "EPSG:3857");
  EXPECT_EQ(xyz->tiles, 1);
  // Expected ground extent: 2 tiles of 2 pi R / 2^19 m scaled by cos(latitude).
  const double side = 2 * 2 * M_PI * 6378137 / n * std::cos(lat);
  EXPECT_NEAR(xyz->coverage.max_east_m - xyz->coverage.min_east_m, side, 0.5);
  EXPECT_NEAR(xyz->coverage.max_north_m - xyz->coverage.min_north_m, side, 0.5);
  EXPECT_NEAR(xyz->gsd_m, side / 512, 0.01);
  // The north-west corner of tile (x0, y0) in ENU through an independent conversion.
  const double lon_w = x0 / n * 360 - 180;
  const double lat_n = std::atan(std::sinh(M_PI * (1 - 2 * y0 / n))) * 180 / M_PI;
  const Eigen::Vector3d nw = frame_.ToEnu({lat_n, lon_w, kOrigin.height_m});
  EXPECT_NEAR(xyz->coverage.min_east_m, nw.x(), 0.05);
  EXPECT_NEAR(xyz->coverage.max_north_m, nw.y(), 0.05);
  EXPECT_EQ(ImportXyzDirectory(db_.get(), frame_, (dir_ / "none").string(), -1, Options())
                .status()
                .code(),
            absl::StatusCode::kNotFound);
}

TEST_F(OrthoImporterTest, DemImportStoresHeightsWithNoData) {
  cv::Mat heights(300, 400, CV_32F);
  for (int r = 0; r < heights.rows; ++r) {
    for (int c = 0; c < heights.cols; ++c) heights.at<float>(r, c) = 450.0f + 0.01f * c;
  }
  heights(cv::Rect(0, 0, 10, 10)).setTo(-9999);
  const double gt[6] = {e0_ - 100, 1.0, 0, n0_ + 100, 0, -1.0};
  const std::string path = (dir_ / "dem.tif").string();
  WriteGeoTiff(path, heights, gt, 32632, -9999);
  DemImportOptions options;
  options.tile_px = 128;
  options.geoid_offset_m = 2.0;
  auto report = ImportDemFile(db_.get(), frame_, path, options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->tiles, 4 * 3);  // columns 0,127,254,381; rows 0,127,254
  EXPECT_EQ(Counts().dem_tiles, 12u);
  auto tiles = db_->QueryDemTiles(report->coverage, 100);
  ASSERT_TRUE(tiles.ok());
  std::vector<std::shared_ptr<const DemRaster>> rasters;
  for (const DemTileRecord& t : *tiles) rasters.push_back(*DemRaster::Create(t, frame_));
  DemTerrain terrain(rasters, std::nullopt);
  RasterGrid grid{"EPSG:32632", {gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]}, 400, 300};
  auto map = RasterToEnu::Create(grid, frame_);
  for (double col : {50.5, 127.0, 200.25, 390.5}) {  // across tile borders
    const Eigen::Vector2d p = map->EnuAt(col, 150.5);
    auto up = terrain.UpAt(p.x(), p.y());
    ASSERT_TRUE(up.has_value()) << col;
    EXPECT_NEAR(
        *up, 450.0 + 0.01 * (col - 0.5) + 2.0 - kOrigin.height_m + map->CurvatureUpAt(col, 150.5),
        2e-3);
  }
  const Eigen::Vector2d nodata = map->EnuAt(3, 3);
  EXPECT_FALSE(terrain.UpAt(nodata.x(), nodata.y()).has_value());
  auto again = ImportDemFile(db_.get(), frame_, path, options);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->replaced, 12);
  EXPECT_EQ(Counts().dem_tiles, 12u);
  EXPECT_FALSE(ImportDemFile(db_.get(), frame_, tif_, options).ok());  // 3 bands
}

TEST(OrthoImporterRealDataTest, LandsatGeoTiff) {
  const auto data = testing::RealDataDir("rasterio_landsat_geotiff");
  if (!data) GTEST_SKIP() << testing::RealDataMissing("rasterio_landsat_geotiff");
  const std::string path = (*data / "RGB.byte.tif").string();
  ASSERT_TRUE(fs::exists(path)) << path;
  // Map origin in the middle of the scene (UTM 18N, Bahamas).
  const GeodeticPoint centre =
      *FromUtm({18, true, 101985 + 395 * 300.04, 2826915 - 359 * 300.04, 0});
  const LocalFrame frame(centre);
  auto db = SqliteDatabase::Open(":memory:", {});
  ASSERT_TRUE(db.ok());
  OrthoImportOptions options;
  options.features.max_features = 300;
  auto report = ImportOrthoFile(db->get(), frame, path, options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->crs, "EPSG:32618");
  EXPECT_EQ(report->tiles, 4);
  EXPECT_NEAR(report->gsd_m, 300.04, 2);
  // Coverage: the bounding box of the scene's corners (GeographicLib), which grid convergence
  // (about 1.7 degrees this far from the central meridian) widens beyond 237 km x 215 km.
  double min_e = 1e300, max_e = -1e300, min_n = 1e300, max_n = -1e300;
  for (double col : {0.0, 791.0}) {
    for (double row : {0.0, 718.0}) {
      const Eigen::Vector3d p = frame.ToEnu(*FromUtm(
          {18, true, 101985 + col * 300.0379266750948, 2826915 - row * 300.041782729805, 0}));
      min_e = std::min(min_e, p.x()), max_e = std::max(max_e, p.x());
      min_n = std::min(min_n, p.y()), max_n = std::max(max_n, p.y());
    }
  }
  EXPECT_NEAR(report->coverage.min_east_m, min_e, 50);
  EXPECT_NEAR(report->coverage.max_east_m, max_e, 50);
  EXPECT_NEAR(report->coverage.min_north_m, min_n, 50);
  EXPECT_NEAR(report->coverage.max_north_m, max_n, 50);
}

TEST(OrthoImporterRealDataTest, WildnavTilesAndGpsLookup) {
  const auto data = testing::RealDataDir("wildnav_satellite_tiles");
  if (!data) GTEST_SKIP() << testing::RealDataMissing("wildnav_satellite_tiles");
  const std::string dir = data->string();
  ASSERT_TRUE(fs::exists(dir + "/sat_map_00.png")) << dir;
  // Corner lat/lon from map.csv (north-up, linear in lat/lon within a tile).
  struct Tile {
    const char* file;
    double top, left, bottom, right;
  };
  const Tile tiles[] = {{"sat_map_00.png", 60.403962, 22.460441, 60.402409, 22.464059},
                        {"sat_map_03.png", 60.402412, 22.464056, 60.400859, 22.467674}};
  const LocalFrame frame({60.4024, 22.4640, 30.0});
  auto db = SqliteDatabase::Open(":memory:", {});
  ASSERT_TRUE(db.ok());
  OrthoImportOptions options;
  options.features.max_features = 300;
  for (const Tile& t : tiles) {
    const cv::Mat image = cv::imread(dir + "/" + t.file, cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << t.file;
    RasterGrid grid;
    grid.crs = "EPSG:4326";
    const double gt[6] = {t.left, (t.right - t.left) / image.cols, 0, t.top,
                          0,      (t.bottom - t.top) / image.rows};
    std::copy(gt, gt + 6, grid.geotransform);
    grid.width_px = image.cols;
    grid.height_px = image.rows;
    auto report = ImportOrthoRaster(db->get(), frame, *MakeMatRaster(image, cv::Mat(), grid),
                                    t.file, options);
    ASSERT_TRUE(report.ok()) << report.status();
    // About 199 m x 173 m at 0.135 m/px (README).
    EXPECT_NEAR(report->coverage.max_east_m - report->coverage.min_east_m, 199, 3) << t.file;
    EXPECT_NEAR(report->coverage.max_north_m - report->coverage.min_north_m, 173, 3) << t.file;
    EXPECT_NEAR(report->gsd_m, 0.135, 0.01);
  }
  // The two query photos' GPS positions (photo_metadata.csv) fall in their tiles only.
  auto lookup = [&](double lat, double lon) {
    const Eigen::Vector3d p = frame.ToEnu({lat, lon, 30});
    std::set<std::string> files;
    auto found =
        (*db)->QueryFootprints({p.x(), p.y(), p.x(), p.y()}, ReferenceKind::kOrthoTile, 50);
    for (const ReferenceFootprint& f : *found) {
      files.insert(f.name.substr(0, f.name.find('/')));
    }
    return files;
  };
  EXPECT_EQ(lookup(60.403241666666666, 22.462133333333334),
            std::set<std::string>{"sat_map_00.png"});
  EXPECT_EQ(lookup(60.40225833333333, 22.465155555555555), std::set<std::string>{"sat_map_03.png"});
}

}  // namespace
}  // namespace geoloc
