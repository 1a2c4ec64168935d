// PROJ transforms checked against GeographicLib's UTM (two independent implementations).
#include "common/geo/crs_transform.h"

#include <gtest/gtest.h>

#include <random>

namespace geoloc {
namespace {

TEST(CrsTransform, Wgs84ToUtm32NMatchesGeographicLib) {
  auto to_utm = CrsTransform::Create("EPSG:4326", "EPSG:32632");
  ASSERT_TRUE(to_utm.ok()) << to_utm.status();
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> lat(47.0, 47.8), lon(7.5, 9.5);
  for (int i = 0; i < 200; ++i) {
    const GeodeticPoint g{lat(rng), lon(rng), 400};
    auto proj_xy = to_utm->Forward({g.longitude_deg, g.latitude_deg, 0});
    ASSERT_TRUE(proj_xy.ok()) << proj_xy.status();
    auto utm = ToUtm(g);
    ASSERT_TRUE(utm.ok());
    EXPECT_EQ(utm->zone, 32);
    EXPECT_TRUE(utm->northern);
    EXPECT_NEAR(proj_xy->x(), utm->easting_m, 1e-3);
    EXPECT_NEAR(proj_xy->y(), utm->northing_m, 1e-3);
    auto back = to_utm->Inverse(*proj_xy);
    ASSERT_TRUE(back.ok());
    EXPECT_NEAR(back->x(), g.longitude_deg, 1e-9);
    EXPECT_NEAR(back->y(), g.latitude_deg, 1e-9);
  }
}

TEST(CrsTransform, UtmRoundTrip) {
  const GeodeticPoint g{47.3769, 8.5417, 500};
  auto utm = ToUtm(g);
  ASSERT_TRUE(utm.ok());
  EXPECT_EQ(UtmEpsg(utm->zone, utm->northern), 32632);
  auto back = FromUtm(*utm);
  ASSERT_TRUE(back.ok());
  EXPECT_NEAR(back->latitude_deg, g.latitude_deg, 1e-10);
  EXPECT_NEAR(back->longitude_deg, g.longitude_deg, 1e-10);
  EXPECT_DOUBLE_EQ(back->height_m, 500);
  // Known value: Zurich HB area, UTM 32N easting ~ 465.4 km, northing ~ 5246.9 km.
  EXPECT_NEAR(utm->easting_m, 465'400, 500);
  EXPECT_NEAR(utm->northing_m, 5'246'900, 500);
}

TEST(CrsTransform, RejectsUnknownCrsAndBadPoints) {
  auto bad = CrsTransform::Create("EPSG:4326", "EPSG:999999");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(ToUtm({95, 0, 0}).ok());
  auto ok = CrsTransform::Create("EPSG:4326", "EPSG:32632");
  ASSERT_TRUE(ok.ok());
  EXPECT_FALSE(ok->Forward({NAN, 47, 0}).ok());
}

TEST(CrsTransform, SwissLv95AgreesWithPublishedPoint) {
  // Zimmerwald reference: LV95 E=2'602'030.74, N=1'191'775.03 at 46.877096 N, 7.465278 E (swisstopo).
  auto t = CrsTransform::Create("EPSG:4326", "EPSG:2056");
  ASSERT_TRUE(t.ok()) << t.status();
  auto xy = t->Forward({7.465278, 46.877096, 0});
  ASSERT_TRUE(xy.ok());
  EXPECT_NEAR(xy->x(), 2'602'030.74, 2.0);
  EXPECT_NEAR(xy->y(), 1'191'775.03, 2.0);
}

}  // namespace
}  // namespace geoloc
