// LocalFrame against GeographicLib's Geocentric/UTM and closed-form checks.
#include "common/geo/geodetic.h"

#include <gtest/gtest.h>

#include <random>

#include <Eigen/LU>

#include "GeographicLib/Geocentric.hpp"
#include "GeographicLib/Geodesic.hpp"

namespace geoloc {
namespace {

const GeodeticPoint kZurich{47.3769, 8.5417, 450.0};

TEST(LocalFrame, OriginMapsToZero) {
  const LocalFrame frame(kZurich);
  EXPECT_NEAR(frame.ToEnu(kZurich).norm(), 0, 1e-9);
}

TEST(LocalFrame, RoundTripWithinMicrometres) {
  const LocalFrame frame(kZurich);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> d(-5000, 5000), h(-100, 500);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d enu(d(rng), d(rng), h(rng));
    const GeodeticPoint g = frame.ToGeodetic(enu);
    EXPECT_NEAR((frame.ToEnu(g) - enu).norm(), 0, 1e-6);
  }
}

TEST(LocalFrame, DistancesMatchGeodesicAndEcef) {
  // Horizontal ENU distance between two points on the ellipsoid surface vs the ECEF chord.
  const LocalFrame frame(kZurich);
  const GeodeticPoint p{47.3869, 8.5517, 450.0};
  const Eigen::Vector3d enu = frame.ToEnu(p);
  const auto& ecef = GeographicLib::Geocentric::WGS84();
  double x0, y0, z0, x1, y1, z1;
  ecef.Forward(kZurich.latitude_deg, kZurich.longitude_deg, kZurich.height_m, x0, y0, z0);
  ecef.Forward(p.latitude_deg, p.longitude_deg, p.height_m, x1, y1, z1);
  const double chord = Eigen::Vector3d(x1 - x0, y1 - y0, z1 - z0).norm();
  EXPECT_NEAR(enu.norm(), chord, 1e-6);
  // The geodesic (surface) length differs from the chord by well under a millimetre here.
  double s12;
  GeographicLib::Geodesic::WGS84().Inverse(kZurich.latitude_deg, kZurich.longitude_deg,
                                           p.latitude_deg, p.longitude_deg, s12);
  EXPECT_NEAR(enu.head<2>().norm(), s12, 0.2);  // up-component curvature drop ~ d^2/2R
  EXPECT_GT(enu.x(), 0);
  EXPECT_GT(enu.y(), 0);
  EXPECT_LT(enu.z(), 0);  // the earth curves away from the tangent plane
}

TEST(LocalFrame, NorthIsNorth) {
  const LocalFrame frame(kZurich);
  const Eigen::Vector3d enu = frame.ToEnu({kZurich.latitude_deg + 0.001, kZurich.longitude_deg,
                                           kZurich.height_m});
  EXPECT_NEAR(enu.x(), 0, 1e-6);
  EXPECT_NEAR(enu.y(), 111.2, 0.3);  // ~111.2 m per 0.001 deg latitude at 47 N
}

TEST(LocalFrame, ThisEnuFromEnuAtIsRotationAndIdentityAtOrigin) {
  const LocalFrame frame(kZurich);
  EXPECT_NEAR((frame.ThisEnuFromEnuAt(kZurich) - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  const Eigen::Matrix3d r = frame.ThisEnuFromEnuAt({47.4, 8.7, 400});
  EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1, 1e-12);
  // Meridian convergence ~ dlon * sin(lat) = 0.158 deg * 0.735 ~ 0.116 deg.
  const double angle_deg = std::atan2(r(1, 0), r(0, 0)) * 180 / M_PI;
  EXPECT_NEAR(std::abs(angle_deg), 0.116, 0.01);
}

TEST(ValidateGeodetic, RejectsOutOfRangeAndNaN) {
  EXPECT_TRUE(ValidateGeodetic(kZurich).ok());
  EXPECT_FALSE(ValidateGeodetic({91, 0, 0}).ok());
  EXPECT_FALSE(ValidateGeodetic({0, 181, 0}).ok());
  EXPECT_FALSE(ValidateGeodetic({0, 0, NAN}).ok());
  EXPECT_FALSE(ValidateGeodetic({0, 0, 2e5}).ok());
}

}  // namespace
}  // namespace geoloc
