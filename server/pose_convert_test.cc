// Wire AltitudeObservation -> fusion HeightObservation (issue 10 item 3): the barometric
// ellipsoidal height becomes the session frame's up at the keyframe's place (Earth curvature),
// the place comes from the GNSS or the newest fused pose, nothing is invented without one, and
// an AGL needs a DEM (the DEM path is covered through the real server by
// tests/integration/altitude_fusion_test.cc).
#include "server/pose_convert.h"

#include <gtest/gtest.h>

#include <cmath>

namespace geoloc {
namespace {

constexpr double kEarthRadiusM = 6371000;

MapContext Map() {
  MapContext map;
  map.frame = LocalFrame({47.0, 8.0, 400.0});
  return map;
}

v1::Keyframe WithBaro(double height_m) {
  v1::Keyframe k;
  k.set_seq(1);
  k.mutable_altitude()->set_has_barometric(true);
  k.mutable_altitude()->set_barometric_height_m(height_m);
  return k;
}

void SetGnss(const MapContext& map, const Eigen::Vector3d& enu, v1::Keyframe* k) {
  const GeodeticPoint g = map.frame.ToGeodetic(enu);
  k->mutable_gnss()->mutable_position()->set_latitude_deg(g.latitude_deg);
  k->mutable_gnss()->mutable_position()->set_longitude_deg(g.longitude_deg);
  k->mutable_gnss()->mutable_position()->set_height_m(g.height_m);
  k->mutable_gnss()->set_horizontal_sigma_m(2);
  k->mutable_gnss()->set_vertical_sigma_m(3);
}

TEST(HeightObservation, BarometricHeightAtTheGnssPlaceWithCurvature) {
  const MapContext map = Map();
  v1::Keyframe k = WithBaro(480);
  SetGnss(map, {2000, 0, 90}, &k);  // the GNSS height itself is not used for the baro prior
  AltitudeInputOptions o;
  const std::optional<HeightObservation> h = ToHeightObservation(map, k, o, std::nullopt);
  ASSERT_TRUE(h.has_value());
  // 80 m above the origin's height, 2 km away: the tangent plane is d^2 / 2R = 0.31 m above
  // the ellipsoid's surface there, so the up coordinate is that much lower.
  EXPECT_NEAR(h->up_m, 80 - 2000.0 * 2000.0 / (2 * kEarthRadiusM), 0.02);
  EXPECT_EQ(h->sigma_m, o.barometric_sigma_m);
  // Fills KeyframeInput.height the same way.
  const KeyframeInput input = ToKeyframeInput(map, k, o, std::nullopt);
  ASSERT_TRUE(input.height.has_value());
  EXPECT_EQ(input.height->up_m, h->up_m);
}

TEST(HeightObservation, PlaceFromTheNewestFusedPoseWithoutGnss) {
  const MapContext map = Map();
  const v1::Keyframe k = WithBaro(430);
  FusedPose latest;
  latest.state = PoseState::kPredicted;
  latest.enu_from_cam.translation = Eigen::Vector3d(0, 3000, 25);
  const auto h = ToHeightObservation(map, k, {}, latest);
  ASSERT_TRUE(h.has_value());
  EXPECT_NEAR(h->up_m, 30 - 3000.0 * 3000.0 / (2 * kEarthRadiusM), 0.03);
  // No place known (no GNSS, no fused pose yet): no prior rather than a guessed curvature.
  EXPECT_FALSE(ToHeightObservation(map, k, {}, std::nullopt).has_value());
  latest.state = PoseState::kNotInitialized;
  EXPECT_FALSE(ToHeightObservation(map, k, {}, latest).has_value());
}

TEST(HeightObservation, OptionsAbsentFieldsAndMissingDem) {
  const MapContext map = Map();  // no store, no ortho registrar: no DEM
  v1::Keyframe k = WithBaro(450);
  SetGnss(map, {10, 20, 50}, &k);
  AltitudeInputOptions off;
  off.use_barometric = false;
  EXPECT_FALSE(ToHeightObservation(map, k, off, std::nullopt).has_value());
  k.mutable_altitude()->set_has_barometric(false);  // the flag rules, not the value
  EXPECT_FALSE(ToHeightObservation(map, k, {}, std::nullopt).has_value());
  k.mutable_altitude()->set_has_agl(true);
  k.mutable_altitude()->set_agl_m(30);
  EXPECT_FALSE(ToHeightObservation(map, k, {}, std::nullopt).has_value());  // AGL needs a DEM
  v1::Keyframe none;
  SetGnss(map, {0, 0, 0}, &none);
  EXPECT_FALSE(ToHeightObservation(map, none, {}, std::nullopt).has_value());
  EXPECT_FALSE(ToKeyframeInput(map, none).height.has_value());
}

TEST(HeightObservation, OptionsValidate) {
  AltitudeInputOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.barometric_sigma_m = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = {};
  o.dem_sigma_m = std::nan("");
  EXPECT_FALSE(o.Validate().ok());
  FusionOptions f;
  f.altitude.agl_sigma_m = -1;
  EXPECT_NE(f.Validate().message().find("altitude.agl_sigma_m"), std::string::npos);
}

}  // namespace
}  // namespace geoloc
