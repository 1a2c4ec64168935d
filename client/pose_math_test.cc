// pose_math against hand-computed transforms and, for OffsetWgs84, against an exact
// ellipsoidal ENU -> ECEF -> geodetic conversion written out here.
#include "client/pose_math.h"

#include <cmath>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

void ExpectVec(const Vec3& a, const Vec3& b, double tol = 1e-12) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

const Quat kRz90 = QuatFromAxisAngle({0, 0, 1}, kPi / 2);
const Quat kRx90 = QuatFromAxisAngle({1, 0, 0}, kPi / 2);

TEST(PoseMathTest, QuaternionProductOfBasisUnits) {
  const Quat k = Multiply({0, 1, 0, 0}, {0, 0, 1, 0});  // i * j = k
  EXPECT_DOUBLE_EQ(k.w, 0);
  EXPECT_DOUBLE_EQ(k.x, 0);
  EXPECT_DOUBLE_EQ(k.y, 0);
  EXPECT_DOUBLE_EQ(k.z, 1);
  const Quat minus_k = Multiply({0, 0, 1, 0}, {0, 1, 0, 0});  // j * i = -k
  EXPECT_DOUBLE_EQ(minus_k.z, -1);
}

TEST(PoseMathTest, RotateByNinetyDegrees) {
  ExpectVec(Rotate(kRz90, {1, 0, 0}), {0, 1, 0});
  ExpectVec(Rotate(kRz90, {0, 1, 0}), {-1, 0, 0});
  ExpectVec(Rotate(kRx90, {0, 1, 0}), {0, 0, 1});
  EXPECT_NEAR(RotationAngle(kRz90), kPi / 2, 1e-12);
}

TEST(PoseMathTest, ComposeMatchesHandComputation) {
  const Rigid3 a_from_b{kRz90, {1, 2, 3}};
  const Rigid3 b_from_c{kRx90, {1, 0, 0}};
  const Rigid3 a_from_c = Compose(a_from_b, b_from_c);
  // t = Rz90 * (1,0,0) + (1,2,3) = (1,3,3); R maps x -> y and y -> z.
  ExpectVec(a_from_c.translation, {1, 3, 3});
  ExpectVec(Rotate(a_from_c.rotation, {1, 0, 0}), {0, 1, 0});
  ExpectVec(Rotate(a_from_c.rotation, {0, 1, 0}), {0, 0, 1});
  // Point path: x_c = (0,1,0) -> x_b = (1,0,1) -> x_a = (0,1,1) + (1,2,3).
  ExpectVec(Transform(a_from_c, {0, 1, 0}), {1, 3, 4});
}

TEST(PoseMathTest, InverseMatchesHandComputation) {
  const Rigid3 a_from_b{kRz90, {1, 2, 3}};
  const Rigid3 b_from_a = Inverse(a_from_b);
  // R^T = Rz(-90): (x, y, z) -> (y, -x, z); t = -R^T (1,2,3) = (-2, 1, -3).
  ExpectVec(b_from_a.translation, {-2, 1, -3});
  const Rigid3 identity = Compose(a_from_b, b_from_a);
  ExpectVec(identity.translation, {0, 0, 0});
  EXPECT_NEAR(RotationAngle(identity.rotation), 0, 1e-7);
}

TEST(PoseMathTest, SimilarityScalesTranslationOnly) {
  const Sim3 a_from_b{2.0, kRz90, {10, 0, 0}};
  ExpectVec(Transform(a_from_b, {1, 0, 0}), {10, 2, 0});
  const Rigid3 pose = TransformPose(a_from_b, Rigid3{kRx90, {0, 1, 0}});
  ExpectVec(pose.translation, {8, 0, 0});
  ExpectVec(Rotate(pose.rotation, {0, 1, 0}), Rotate(kRz90, Rotate(kRx90, {0, 1, 0})));
}

TEST(PoseMathTest, EnuFromVoMapsKeyframeOntoItsGlobalPose) {
  const Rigid3 vo_from_cam{Normalized({0.9, 0.1, -0.2, 0.3}), {4, -1, 2}};
  const Quat enu_from_cam = Normalized({0.2, 0.7, 0.1, -0.4});
  const Sim3 enu_from_vo = EnuFromVo(enu_from_cam, {5, 6, 7}, 3.0, vo_from_cam);
  const Rigid3 mapped = TransformPose(enu_from_vo, vo_from_cam);
  ExpectVec(mapped.translation, {5, 6, 7}, 1e-12);
  EXPECT_NEAR(RotationAngle(Multiply(Conjugate(enu_from_cam), mapped.rotation)), 0, 1e-7);
}

TEST(PoseMathTest, NormalizedHandlesZero) {
  const Quat q = Normalized({0, 0, 0, 0});
  EXPECT_EQ(q.w, 1);
  EXPECT_NEAR(Norm(Normalized({2, 0, 0, 2})), 1, 1e-15);
}

TEST(PoseMathTest, ProtoRoundTrip) {
  const Rigid3 r{Normalized({1, 2, 3, 4}), {5, 6, 7}};
  const Rigid3 back = Rigid3FromProto(ToProto(r));
  ExpectVec(back.translation, r.translation);
  EXPECT_NEAR(back.rotation.w, r.rotation.w, 1e-15);
  EXPECT_NEAR(back.rotation.z, r.rotation.z, 1e-15);
  EXPECT_EQ(Rigid3FromProto(v1::Rigid3()).rotation.w, 1);  // unset -> identity
}

// ---- exact reference for the WGS84 small-offset conversion

constexpr double kA = 6378137.0;
constexpr double kF = 1.0 / 298.257223563;
constexpr double kE2 = kF * (2 - kF);

Vec3 ToEcef(const Wgs84Position& p) {
  const double lat = p.latitude_deg * kDeg, lon = p.longitude_deg * kDeg;
  const double n = kA / std::sqrt(1 - kE2 * std::sin(lat) * std::sin(lat));
  return {(n + p.height_m) * std::cos(lat) * std::cos(lon),
          (n + p.height_m) * std::cos(lat) * std::sin(lon),
          (n * (1 - kE2) + p.height_m) * std::sin(lat)};
}

Vec3 ExactEnuToEcef(const Wgs84Position& origin, const Vec3& enu) {
  const double lat = origin.latitude_deg * kDeg, lon = origin.longitude_deg * kDeg;
  const Vec3 east{-std::sin(lon), std::cos(lon), 0};
  const Vec3 north{-std::sin(lat) * std::cos(lon), -std::sin(lat) * std::sin(lon), std::cos(lat)};
  const Vec3 up{std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat)};
  return Add(ToEcef(origin),
             Add(Scale(enu.x, east), Add(Scale(enu.y, north), Scale(enu.z, up))));
}

TEST(PoseMathTest, RadiiOfCurvatureAtEquatorAndPole) {
  EXPECT_NEAR(PrimeVerticalRadiusM(0), 6378137.0, 1e-6);
  EXPECT_NEAR(MeridianRadiusM(0), 6335439.327, 1e-3);
  EXPECT_NEAR(PrimeVerticalRadiusM(90), 6399593.626, 1e-3);
  EXPECT_NEAR(MeridianRadiusM(90), 6399593.626, 1e-3);
}

// Worst ECEF distance between OffsetWgs84 and the exact conversion over directions/heights.
double WorstErrorM(double lat_deg, double distance_m) {
  const Wgs84Position origin{lat_deg, 11.5, 420.0};
  double worst = 0;
  for (int a = 0; a < 360; a += 15) {
    for (double up : {-150.0, 0.0, 300.0}) {
      const Vec3 enu{distance_m * std::cos(a * kDeg), distance_m * std::sin(a * kDeg), up};
      const Vec3 approx = ToEcef(OffsetWgs84(origin, enu));
      worst = std::max(worst, Norm(Sub(approx, ExactEnuToEcef(origin, enu))));
    }
  }
  return worst;
}

TEST(PoseMathTest, OffsetWgs84MeetsDocumentedErrorBound) {
  for (double lat : {0.0, 30.0, -45.0, 60.0}) {
    EXPECT_LT(WorstErrorM(lat, 100), 1e-4) << lat;
    EXPECT_LT(WorstErrorM(lat, 1000), 1e-3) << lat;
    EXPECT_LT(WorstErrorM(lat, 2000), 4e-3) << lat;
    EXPECT_LT(WorstErrorM(lat, 5000), 2.5e-2) << lat;
  }
}

TEST(PoseMathTest, OffsetWgs84KnownSmallMove) {
  // 1 km north at the equator is 1000 / M(0) rad of latitude.
  const Wgs84Position p = OffsetWgs84({0, 0, 0}, {0, 1000, 0});
  EXPECT_NEAR(p.latitude_deg, 1000.0 / 6335439.327 / kDeg, 1e-10);
  EXPECT_NEAR(p.longitude_deg, 0, 1e-15);
  EXPECT_NEAR(p.height_m, 1000.0 * 1000.0 / (2 * std::sqrt(6335439.327 * 6378137.0)), 1e-6);
}

TEST(PoseMathTest, Wgs84OffsetEnuInvertsOffset) {
  const Wgs84Position origin{48.1, -179.99, 55};  // across the antimeridian
  const Vec3 enu{-1500, 800, 40};
  ExpectVec(Wgs84OffsetEnu(origin, OffsetWgs84(origin, enu)), enu, 1e-6);
}

}  // namespace
}  // namespace geoloc
