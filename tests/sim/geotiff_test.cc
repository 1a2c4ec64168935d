// GeoTIFF georeference round trip: the written orthophoto tiles and DEM read back through
// GDAL carry EPSG:326xx and a geotransform whose pixel corners, transformed to WGS84 by PROJ,
// land within 1 cm of where the world's ENU frame puts them; the pixel content is the world's
// ground texture at that place; DEM values are the terrain's ellipsoidal heights.
#include "tests/sim/geotiff.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/geo/crs_transform.h"
#include "tests/sim/ground_shader.h"
#include "tests/sim/random.h"
#include "tests/sim/world_writer.h"

namespace geoloc::sim {
namespace {
namespace fs = std::filesystem;

class GeoTiffTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    WorldOptions o;
    o.size_m = 200;
    o.gsd_m = 0.5;
    o.relief_m = 3;
    o.streetview_spacing_m = 0;
    world_ = new World(GenerateWorld(o).value());
    dir_ = new std::string(::testing::TempDir() + "/geoloc_sim_geotiff");
    fs::remove_all(*dir_);
    WorldWriteOptions wo;
    wo.tile_px = 256;
    ASSERT_TRUE(WriteWorld(*world_, *dir_, wo).ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete world_;
    delete dir_;
  }
  static World* world_;
  static std::string* dir_;
};
World* GeoTiffTest::world_ = nullptr;
std::string* GeoTiffTest::dir_ = nullptr;

TEST_F(GeoTiffTest, OrthoCornersAndContentAgreeWithTheWorldFrame) {
  const World& w = *world_;
  int tiles = 0;
  for (const auto& entry : fs::directory_iterator(*dir_ + "/ortho")) {
    ++tiles;
    const GeoTiffInfo info = ReadGeoTiffInfo(entry.path().string()).value();
    EXPECT_EQ(info.epsg, 32632);
    EXPECT_EQ(info.bands, 3);
    EXPECT_DOUBLE_EQ(info.geotransform[1], 0.5);
    EXPECT_DOUBLE_EQ(info.geotransform[5], -0.5);
    auto to_wgs84 = CrsTransform::Create("EPSG:" + std::to_string(info.epsg), "EPSG:4979");
    ASSERT_TRUE(to_wgs84.ok());
    const GeoTransform& g = info.geotransform;
    const UtmPixelToEnu lattice(w, g[0], g[3], g[1], info.width, info.height);
    auto pixel_to_enu = [&](double col, double row) {
      const Eigen::Vector3d lonlat = to_wgs84->Forward({g[0] + col * g[1], g[3] + row * g[5], 0}).value();
      return w.frame.ToEnu({lonlat.y(), lonlat.x(), w.options.origin.height_m});
    };
    for (const auto& [c, r] : {std::pair{0, 0}, std::pair{info.width, 0}, std::pair{0, info.height},
                               std::pair{info.width, info.height}}) {
      const Eigen::Vector3d proj_enu = pixel_to_enu(c, r);
      EXPECT_LT((proj_enu.head<2>() - lattice.At(c, r)).norm(), 0.01) << entry.path();
    }
    // Content: pixel values equal the ground texture at the PROJ-derived ENU position.
    const cv::Mat image = ReadGeoTiff(entry.path().string()).value();
    Rng rng(5);
    int same = 0, total = 0;
    for (int k = 0; k < 200; ++k) {
      const int c = rng.Int(0, image.cols - 1), r = rng.Int(0, image.rows - 1);
      const Eigen::Vector3d e = pixel_to_enu(c + 0.5, r + 0.5);
      const cv::Vec3f expected = ShadeGround(w, e.x(), e.y(), GroundStyle{});
      const cv::Vec3b got = image.at<cv::Vec3b>(r, c);
      ++total;
      same += std::abs(got[0] - expected[0]) <= 2.5 && std::abs(got[1] - expected[1]) <= 2.5 &&
              std::abs(got[2] - expected[2]) <= 2.5;
    }
    EXPECT_GT(same, 0.93 * total) << entry.path();  // painted reference vehicles differ
  }
  EXPECT_GE(tiles, 4);
}

TEST_F(GeoTiffTest, DemHoldsEllipsoidalTerrainHeights) {
  const World& w = *world_;
  const std::string path = *dir_ + "/dem.tif";
  const GeoTiffInfo info = ReadGeoTiffInfo(path).value();
  EXPECT_EQ(info.epsg, 32632);
  const cv::Mat dem = ReadGeoTiff(path).value();
  ASSERT_EQ(dem.type(), CV_32FC1);
  auto to_wgs84 = CrsTransform::Create("EPSG:32632", "EPSG:4979").value();
  const GeoTransform& g = info.geotransform;
  double max_error = 0, min_h = 1e9, max_h = -1e9;
  for (int r = 0; r < dem.rows; r += 7) {
    for (int c = 0; c < dem.cols; c += 7) {
      const Eigen::Vector3d ll = to_wgs84.Forward({g[0] + (c + 0.5) * g[1], g[3] + (r + 0.5) * g[5], 0}).value();
      const Eigen::Vector3d e = w.frame.ToEnu({ll.y(), ll.x(), w.options.origin.height_m});
      const double expected = w.frame.ToGeodetic({e.x(), e.y(), w.terrain.Height(e.x(), e.y())}).height_m;
      max_error = std::max(max_error, std::abs(dem.at<float>(r, c) - expected));
      min_h = std::min(min_h, expected);
      max_h = std::max(max_h, expected);
    }
  }
  EXPECT_LT(max_error, 0.01);
  EXPECT_GT(max_h - min_h, 0.3);  // relief is present
}

TEST(GeoTiffWriteTest, RejectsUnsupportedImages) {
  EXPECT_FALSE(WriteGeoTiff(::testing::TempDir() + "/x.tif", cv::Mat(4, 4, CV_16UC1), {0, 1, 0, 0, 0, -1}, 32632).ok());
  EXPECT_FALSE(ReadGeoTiffInfo("/nonexistent/file.tif").ok());
}

}  // namespace
}  // namespace geoloc::sim
