// Tests of RasterToEnu: pixels of UTM, web-mercator and geographic rasters land on the ENU
// positions computed point by point through GeographicLib / PROJ (sub-millimetre), tiles that
// share an edge agree on it, and bad georeferences are refused.
#include "common/geo/raster_georeference.h"

#include <cmath>

#include "common/geo/crs_transform.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

const GeodeticPoint kOrigin{47.3769, 8.5417, 455.0};

RasterGrid UtmGrid(double e0, double n0, double gsd, int w, int h) {
  RasterGrid grid;
  grid.crs = "EPSG:32632";
  const double gt[6] = {e0, gsd, 0, n0, 0, -gsd};
  std::copy(gt, gt + 6, grid.geotransform);
  grid.width_px = w;
  grid.height_px = h;
  return grid;
}

TEST(RasterToEnuTest, UtmPixelsMatchPointwiseConversion) {
  const LocalFrame frame(kOrigin);
  const UtmPoint o = *ToUtm(kOrigin);
  const RasterGrid grid =
      UtmGrid(std::floor(o.easting_m) - 300, std::floor(o.northing_m) + 200, 0.25, 2400, 1600);
  auto map = RasterToEnu::Create(grid, frame);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_NEAR(map->gsd_m(), 0.25, 0.001);
  EXPECT_LT(map->affine_error_m(), 0.01);
  for (double col : {0.0, 13.7, 1200.5, 2399.9}) {
    for (double row : {0.0, 801.25, 1600.0}) {
      UtmPoint u{o.zone, o.northern, grid.geotransform[0] + col * 0.25,
                 grid.geotransform[3] - row * 0.25, kOrigin.height_m};
      const Eigen::Vector3d expected = frame.ToEnu(*FromUtm(u));
      const Eigen::Vector2d got = map->EnuAt(col, row);
      EXPECT_NEAR(got.x(), expected.x(), 1e-3) << col << "," << row;
      EXPECT_NEAR(got.y(), expected.y(), 1e-3) << col << "," << row;
      EXPECT_NEAR(map->CurvatureUpAt(col, row), expected.z(), 1e-4);
    }
  }
  const Eigen::Vector4d b = map->Bounds();
  const Eigen::Vector2d corner = map->EnuAt(2400, 1600);
  EXPECT_LE(b[0], corner.x());
  EXPECT_GE(b[2], corner.x() - 1e-9);
  EXPECT_LE(b[1], corner.y() + 1e-9);
  EXPECT_NEAR(b[2] - b[0], 600, 5);  // grid convergence widens the box slightly
}

TEST(RasterToEnuTest, NeighbouringTilesAndOtherCrsAgreeOnTheGround) {
  const LocalFrame frame(kOrigin);
  const UtmPoint o = *ToUtm(kOrigin);
  const double e0 = std::floor(o.easting_m), n0 = std::floor(o.northing_m);
  auto left = RasterToEnu::Create(UtmGrid(e0 - 128, n0, 0.25, 512, 512), frame);
  auto right = RasterToEnu::Create(UtmGrid(e0, n0, 0.25, 512, 512), frame);
  ASSERT_TRUE(left.ok() && right.ok());
  for (double row : {0.0, 100.5, 512.0}) {
    const Eigen::Vector2d a = left->EnuAt(512, row), b = right->EnuAt(0, row);
    EXPECT_LT((a - b).norm(), 1e-4);
  }
  // The same ground point through a web-mercator raster.
  auto to_mercator = CrsTransform::Create("EPSG:32632", "EPSG:3857");
  ASSERT_TRUE(to_mercator.ok());
  const Eigen::Vector3d m = *to_mercator->Forward({e0 + 40, n0 - 30, 0});
  RasterGrid mercator;
  mercator.crs = "EPSG:3857";
  const double gt[6] = {m.x() - 10 * 0.3, 0.3, 0, m.y() + 20 * 0.3, 0, -0.3};
  std::copy(gt, gt + 6, mercator.geotransform);
  mercator.width_px = mercator.height_px = 256;
  auto web = RasterToEnu::Create(mercator, frame);
  ASSERT_TRUE(web.ok()) << web.status();
  EXPECT_LT((web->EnuAt(10, 20) - right->EnuAt(160, 120)).norm(), 1e-3);
  // And through a geographic (lon/lat degrees) raster.
  const GeodeticPoint p = *FromUtm({o.zone, o.northern, e0 + 40, n0 - 30, 0});
  RasterGrid geographic;
  geographic.crs = "EPSG:4326";
  const double gg[6] = {p.longitude_deg - 5e-6 * 3, 5e-6, 0, p.latitude_deg + 5e-6 * 7, 0, -5e-6};
  std::copy(gg, gg + 6, geographic.geotransform);
  geographic.width_px = geographic.height_px = 64;
  auto geo = RasterToEnu::Create(geographic, frame);
  ASSERT_TRUE(geo.ok()) << geo.status();
  EXPECT_LT((geo->EnuAt(3, 7) - right->EnuAt(160, 120)).norm(), 1e-3);
}

TEST(RasterToEnuTest, RefusesBadGeoreference) {
  const LocalFrame frame(kOrigin);
  RasterGrid grid = UtmGrid(500000, 5000000, 1, 10, 10);
  grid.crs = "EPSG:999999";
  EXPECT_FALSE(RasterToEnu::Create(grid, frame).ok());
  grid = UtmGrid(500000, 5000000, 0, 10, 10);
  EXPECT_FALSE(RasterToEnu::Create(grid, frame).ok());
  grid = UtmGrid(500000, 5000000, 1, 0, 10);
  EXPECT_FALSE(RasterToEnu::Create(grid, frame).ok());
  grid = UtmGrid(500000, 5000000, 1, 10, 10);
  grid.geotransform[0] = std::nan("");
  EXPECT_FALSE(RasterToEnu::Create(grid, frame).ok());
}

}  // namespace
}  // namespace geoloc
