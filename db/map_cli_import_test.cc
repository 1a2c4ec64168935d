// Tests of the geoloc-map import commands in-process: option parsing, import-ortho of a small
// GeoTIFF (counts, idempotent re-run), a corrupt input failing with exit 1 and the map
// unchanged, import-worldfile needing --crs (a usage error), and import-dem.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include "db/map_cli.h"
#include "db/sqlite_database.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A 600 x 500 px noise GeoTIFF (UTM 32N, 0.2 m) near (47.3769, 8.5417), or a float DEM.
void WriteTiff(const std::string& path, bool dem) {
  GDALAllRegister();
  GDALDataset* ds = GetGDALDriverManager()->GetDriverByName("GTiff")->Create(
      path.c_str(), 600, 500, dem ? 1 : 3, dem ? GDT_Float32 : GDT_Byte, nullptr);
  double gt[6] = {465530, 0.2, 0, 5247720, 0, -0.2};
  ds->SetGeoTransform(gt);
  OGRSpatialReference srs;
  srs.importFromEPSG(32632);
  ds->SetSpatialRef(&srs);
  std::vector<float> values(600 * 500);
  for (size_t i = 0; i < values.size(); ++i) values[i] = dem ? 450 + i % 7 : (i * 7919) % 251;
  for (int b = 1; b <= (dem ? 1 : 3); ++b) {
    EXPECT_EQ(ds->GetRasterBand(b)->RasterIO(GF_Write, 0, 0, 600, 500, values.data(), 600, 500,
                                             GDT_Float32, 0, 0),
              CE_None);
  }
  GDALClose(ds);
}

struct CliRun {
  int code;
  std::string out, err;
};

CliRun Cli(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  const int code = RunMapCli(args, out, err);
  return {code, out.str(), err.str()};
}

TEST(MapCliImportTest, ParsesImportCommands) {
  auto a = ParseMapCliArgs({"import-ortho", "m.sqlite", "a.tif", "b.tif", "--tile-px", "256",
                            "--overlap-px=32", "--detectors", "SIFT,ORB", "--jpeg"});
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->command, MapCliArgs::Command::kImportOrtho);
  EXPECT_EQ(a->inputs, (std::vector<std::string>{"a.tif", "b.tif"}));
  EXPECT_EQ(a->tile_px, 256);
  EXPECT_EQ(a->overlap_px, 32);
  EXPECT_EQ(a->detectors, "SIFT,ORB");
  EXPECT_TRUE(a->jpeg);
  auto x = ParseMapCliArgs({"import-xyz", "m.sqlite", "tiles", "--zoom", "20"});
  ASSERT_TRUE(x.ok());
  EXPECT_EQ(x->zoom, 20);
  auto d = ParseMapCliArgs({"import-dem", "m.sqlite", "dem.tif", "--geoid-offset-m", "47.5"});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->geoid_offset_m, 47.5);
  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{
           {"import-ortho", "m.sqlite"},
           {"import-ortho", "m.sqlite", "a.tif", "--tile-px", "big"},
           {"import-ortho", "m.sqlite", "a.tif", "b.tif", "--name", "x"},
           {"import-ortho", "m.sqlite", "a.tif", "--zoom", "3"},
           {"import-dem", "m.sqlite", "a.tif", "--jpeg"},
           {"import-xyz", "m.sqlite", "a", "b"}}) {
    EXPECT_FALSE(ParseMapCliArgs(bad).ok()) << bad.size();
  }
}

TEST(MapCliImportTest, ImportsGeoTiffIdempotentlyAndRefusesCorruptInput) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("map_cli_import_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string map = (dir / "map.sqlite").string();
  const std::string tif = (dir / "site.tif").string();
  const std::string dem = (dir / "dem.tif").string();
  WriteTiff(tif, false);
  WriteTiff(dem, true);
  ASSERT_EQ(Cli({"init", map, "--origin", "47.3769,8.5417,455"}).code, kExitOk);
  CliRun first = Cli({"import-ortho", map, tif, "--max-features", "200"});
  ASSERT_EQ(first.code, kExitOk) << first.err;
  EXPECT_THAT(first.out, HasSubstr("imported " + tif + " as site.tif: 2 tiles (0 replaced"));
  CliRun again = Cli({"import-ortho", map, tif, "--max-features", "200"});
  ASSERT_EQ(again.code, kExitOk) << again.err;
  EXPECT_THAT(again.out, HasSubstr("2 tiles (2 replaced"));
  std::ofstream(dir / "bad.tif") << "definitely not a tiff";
  CliRun bad = Cli({"import-ortho", map, (dir / "bad.tif").string()});
  EXPECT_EQ(bad.code, kExitFailure);
  EXPECT_THAT(bad.err, HasSubstr("map unchanged"));
  CliRun worldfile = Cli({"import-worldfile", map, tif});
  EXPECT_EQ(worldfile.code, kExitUsage);
  EXPECT_THAT(worldfile.err, HasSubstr("--crs"));
  CliRun d = Cli({"import-dem", map, dem, "--tile-px", "256"});
  ASSERT_EQ(d.code, kExitOk) << d.err;
  EXPECT_THAT(d.out, HasSubstr("6 DEM tiles"));
  {
    DatabaseOptions read_only;
    read_only.read_only = true;
    auto db = SqliteDatabase::Open(map, read_only);
    ASSERT_TRUE(db.ok());
    EXPECT_EQ((*db)->CountReferences()->ortho_tiles, 2u);
    EXPECT_EQ((*db)->CountReferences()->dem_tiles, 6u);
  }
  EXPECT_EQ(Cli({"import-ortho", (dir / "missing.sqlite").string(), tif}).code, kExitFailure);
  fs::remove_all(dir);
}

TEST(MapCliImportTest, ImportsLandmarksFromGeoTiffAndGcpFilesAndRefusesBadGcps) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("map_cli_landmarks_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string map = (dir / "map.sqlite").string();
  const std::string tif = (dir / "crop.tif").string();
  WriteTiff(tif, false);
  ASSERT_EQ(Cli({"init", map, "--origin", "47.3769,8.5417,455"}).code, kExitOk);
  // A georeferenced crop: GCPs from its geotransform.
  CliRun crop = Cli({"import-landmarks", map, tif, "--name", "tower"});
  ASSERT_EQ(crop.code, kExitOk) << crop.err;
  EXPECT_THAT(crop.out, HasSubstr("as landmark 1 \"tower\": 5 GCPs"));
  EXPECT_THAT(crop.out, HasSubstr("0.200 m/px"));
  // An image + GCP CSV (three of the crop's own pixels, lat/lon by gdaltransform from UTM 32N).
  std::ofstream(dir / "good.csv") << "pixel_x,pixel_y,lat,lon\n"
                                     "0,0,47.3820270,8.5433356\n"
                                     "599,0,47.3820334,8.5449227\n"
                                     "0,499,47.3811291,8.5433434\n";
  std::ofstream(dir / "collinear.csv") << "pixel_x,pixel_y,lat,lon\n"
                                          "0,0,47.3820270,8.5433356\n"
                                          "100,100,47.3818481,8.5436022\n"
                                          "200,200,47.3816692,8.5438687\n";
  CliRun mismatch = Cli({"import-landmarks", map, tif, tif, "--gcps",
                         (dir / "good.csv").string()});
  EXPECT_EQ(mismatch.code, kExitFailure);
  EXPECT_THAT(mismatch.err, HasSubstr("one per image"));
  CliRun collinear =
      Cli({"import-landmarks", map, tif, "--gcps", (dir / "collinear.csv").string()});
  EXPECT_EQ(collinear.code, kExitFailure);
  EXPECT_THAT(collinear.err, HasSubstr("map unchanged"));
  CliRun good = Cli({"import-landmarks", map, tif, "--gcps", (dir / "good.csv").string(),
                     "--name", "corner-gcps", "--max-residual-px", "5"});
  ASSERT_EQ(good.code, kExitOk) << good.err;
  EXPECT_THAT(good.out, HasSubstr("\"corner-gcps\": 3 GCPs"));
  {
    DatabaseOptions read_only;
    read_only.read_only = true;
    auto db = SqliteDatabase::Open(map, read_only);
    ASSERT_TRUE(db.ok());
    EXPECT_EQ((*db)->CountReferences()->landmarks, 2u);  // the refused ones left nothing
  }
  fs::remove_all(dir);
}

TEST(MapCliImportTest, ImportsSurveyedMarkersAndRefusesBadRows) {
  const fs::path dir =
      fs::path(::testing::TempDir()) / ("map_cli_markers_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string map = (dir / "map.sqlite").string();
  ASSERT_EQ(Cli({"init", map, "--origin", "47.3769,8.5417,455"}).code, kExitOk);
  std::ofstream(dir / "markers.csv") << "dictionary,marker_id,size_m,lat,lon,h,qw,qx,qy,qz\n"
                                        "DICT_4X4_50,7,0.2,47.37694,8.5417,455.0,,,,\n"
                                        "DICT_4X4_50,11,0.2,47.37695,8.54172,455.1,1,0,0,0\n";
  std::ofstream(dir / "bad.csv") << "dictionary,marker_id,size_m,lat,lon,h\n"
                                    "DICT_4X4_50,3,-0.2,47.37694,8.5417,455.0\n";
  std::ofstream(dir / "half.csv") << "dictionary,marker_id,size_m,lat,lon,h,qw,qx\n"
                                     "DICT_4X4_50,3,0.2,47.37694,8.5417,455.0,1,0\n";
  CliRun good = Cli({"import-markers", map, (dir / "markers.csv").string()});
  ASSERT_EQ(good.code, kExitOk) << good.err;
  EXPECT_THAT(good.out, HasSubstr("2 surveyed markers"));
  CliRun bad = Cli({"import-markers", map, (dir / "bad.csv").string()});
  EXPECT_EQ(bad.code, kExitFailure);
  EXPECT_THAT(bad.err, HasSubstr("bad.csv:2"));
  EXPECT_THAT(bad.err, HasSubstr("map unchanged"));
  CliRun half = Cli({"import-markers", map, (dir / "half.csv").string()});
  EXPECT_EQ(half.code, kExitFailure);
  EXPECT_THAT(half.err, HasSubstr("must all be given"));
  // The simulator's world/markers.csv column names import as they are.
  std::ofstream(dir / "sim.csv")
      << "dictionary,marker_id,size_m,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz\n"
         "DICT_4X4_50,4,1.000,47.37696,8.54171,454.97,1,0,0,0\n";
  CliRun sim = Cli({"import-markers", map, (dir / "sim.csv").string()});
  ASSERT_EQ(sim.code, kExitOk) << sim.err;
  EXPECT_THAT(sim.out, HasSubstr("1 surveyed marker"));
  {
    DatabaseOptions read_only;
    read_only.read_only = true;
    auto db = SqliteDatabase::Open(map, read_only);
    ASSERT_TRUE(db.ok());
    EXPECT_EQ((*db)->CountReferences()->markers, 3u);
    auto m = (*db)->GetMarker(2);
    ASSERT_TRUE(m.ok());
    EXPECT_EQ(m->marker_id, 11);
    EXPECT_NEAR(m->height_m, 455.1, 1e-9);
    // Footprint: 0.2 m around the marker's ENU position (about 2.2 m north, 1.5 m east).
    EXPECT_NEAR(0.5 * (m->footprint.min_north_m + m->footprint.max_north_m), 5.56, 0.05);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace geoloc
