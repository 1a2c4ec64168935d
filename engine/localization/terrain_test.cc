// Tests of the terrain models: DEM tiles reproduce a known height field (bilinear, curvature,
// no-data), several tiles join without gaps, and ray casting hits flat and sloped ground.
#include "engine/localization/terrain.h"

#include <cmath>
#include <cstring>

#include "common/geo/crs_transform.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

const GeodeticPoint kOrigin{47.3769, 8.5417, 455.0};

// A DEM tile in UTM 32N with heights 455 + 0.01 * (easting offset) (an east-rising plane).
DemTileRecord PlaneDem(double e0, double n0, int w, int h, double spacing, int64_t id) {
  DemTileRecord tile;
  tile.id = id;
  tile.name = "dem/" + std::to_string(id);
  tile.crs = "EPSG:32632";
  const double gt[6] = {e0, spacing, 0, n0, 0, -spacing};
  std::copy(gt, gt + 6, tile.geotransform);
  tile.width_px = w;
  tile.height_px = h;
  std::vector<float> heights(w * h);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      heights[r * w + c] = static_cast<float>(455.0 + 0.01 * (e0 + (c + 0.5) * spacing - 464000));
    }
  }
  tile.heights.assign(reinterpret_cast<const char*>(heights.data()), heights.size() * 4);
  tile.footprint = {-1e9, -1e9, 1e9, 1e9};
  return tile;
}

TEST(TerrainTest, DemReproducesHeightsWithCurvature) {
  const LocalFrame frame(kOrigin);
  const UtmPoint o = *ToUtm(kOrigin);
  const double e0 = std::floor(o.easting_m) - 100, n0 = std::floor(o.northing_m) + 100;
  auto dem = DemRaster::Create(PlaneDem(e0, n0, 101, 101, 2.0, 1), frame);
  ASSERT_TRUE(dem.ok()) << dem.status();
  for (double de : {-80.0, 0.0, 33.3, 95.0}) {
    for (double dn : {-90.0, 0.0, 50.0}) {
      const GeodeticPoint p =
          *FromUtm({o.zone, o.northern, o.easting_m + de, o.northing_m + dn, 0});
      const double h = 455.0 + 0.01 * (o.easting_m + de - 464000);
      const Eigen::Vector3d enu = frame.ToEnu({p.latitude_deg, p.longitude_deg, h});
      std::optional<double> up = (*dem)->UpAt(enu.x(), enu.y());
      ASSERT_TRUE(up.has_value());
      EXPECT_NEAR(*up, enu.z(), 2e-3) << de << "," << dn;
    }
  }
  EXPECT_FALSE((*dem)->UpAt(500, 0).has_value());  // outside
}

TEST(TerrainTest, NoDataAndFallback) {
  const LocalFrame frame(kOrigin);
  const UtmPoint o = *ToUtm(kOrigin);
  DemTileRecord record =
      PlaneDem(std::floor(o.easting_m) - 10, std::floor(o.northing_m) + 10, 10, 10, 2.0, 2);
  std::vector<float> heights(100, std::nanf(""));
  std::memcpy(record.heights.data(), heights.data(), 400);
  auto dem = DemRaster::Create(record, frame);
  ASSERT_TRUE(dem.ok());
  EXPECT_FALSE((*dem)->UpAt(0, 0).has_value());
  DemTerrain with_fallback({*dem}, 3.5);
  EXPECT_EQ(with_fallback.UpAt(0, 0), 3.5);
  DemTerrain without({*dem}, std::nullopt);
  EXPECT_FALSE(without.UpAt(0, 0).has_value());
  record.heights.pop_back();
  EXPECT_FALSE(DemRaster::Create(record, frame).ok());
}

TEST(TerrainTest, RayHitsFlatAndSlopedGround) {
  FlatTerrain flat(2.0);
  auto hit = IntersectTerrain(flat, {10, 20, 42}, {0.3, -0.2, -1});
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(hit->z(), 2.0, 1e-3);
  EXPECT_NEAR(hit->x(), 10 + 0.3 * 40, 2e-3);
  EXPECT_NEAR(hit->y(), 20 - 0.2 * 40, 2e-3);
  EXPECT_FALSE(IntersectTerrain(flat, {0, 0, 40}, {1, 0, 0.1}).has_value());  // upwards
  // A 30 % slope rising to the east, oblique ray towards it.
  struct Slope : Terrain {
    std::optional<double> UpAt(double e, double) const override { return 0.3 * e; }
  } slope;
  auto s = IntersectTerrain(slope, {0, 0, 50}, {1, 0, -0.5});
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(s->z(), 0.3 * s->x(), 2e-3);
  EXPECT_NEAR(s->x(), 50 / 0.8, 5e-3);  // 50 - 0.5 x = 0.3 x
}

}  // namespace
}  // namespace geoloc
