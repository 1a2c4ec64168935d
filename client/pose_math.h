// Minimal quaternion / rigid / similarity math for the thin client, which may not link Eigen
// (it runs on the aircraft with gRPC + protobuf only), plus the small-offset WGS84 conversion
// used to move a geodetic fix by a few kilometres of local ENU displacement.
// Names follow the repo convention: `a_from_b` maps x_b to x_a = R * x_b + t.
#pragma once

#include "geoloc/v1/common.pb.h"

namespace geoloc {

struct Vec3 {
  double x = 0;
  double y = 0;
  double z = 0;
};

// Hamilton unit quaternion (w, x, y, z), as on the wire.
struct Quat {
  double w = 1;
  double x = 0;
  double y = 0;
  double z = 0;
};

// Rigid transform a_from_b: x_a = rotation * x_b + translation.
struct Rigid3 {
  Quat rotation;
  Vec3 translation;
};

// Similarity a_from_b: x_a = scale * rotation * x_b + translation.
struct Sim3 {
  double scale = 1;
  Quat rotation;
  Vec3 translation;
};

// WGS84 position: degrees, height above the ellipsoid in metres (never AMSL).
struct Wgs84Position {
  double latitude_deg = 0;
  double longitude_deg = 0;
  double height_m = 0;
};

Vec3 Add(const Vec3& a, const Vec3& b);
Vec3 Sub(const Vec3& a, const Vec3& b);
Vec3 Scale(double s, const Vec3& a);
double Dot(const Vec3& a, const Vec3& b);
Vec3 Cross(const Vec3& a, const Vec3& b);
double Norm(const Vec3& a);

// Hamilton product a * b (apply b first, then a).
Quat Multiply(const Quat& a, const Quat& b);
Quat Conjugate(const Quat& q);
double Norm(const Quat& q);
// q / |q|; identity when |q| is zero or not finite.
Quat Normalized(const Quat& q);
// R(q) * v for a unit quaternion q.
Vec3 Rotate(const Quat& q, const Vec3& v);
// Rotation of `angle_rad` about `axis` (need not be unit; identity for a zero axis).
Quat QuatFromAxisAngle(const Vec3& axis, double angle_rad);
// Angle of the rotation q in [0, pi] radians.
double RotationAngle(const Quat& q);

// a_from_c = a_from_b * b_from_c.
Rigid3 Compose(const Rigid3& a_from_b, const Rigid3& b_from_c);
// b_from_a of a_from_b.
Rigid3 Inverse(const Rigid3& a_from_b);
// x_a of x_b.
Vec3 Transform(const Rigid3& a_from_b, const Vec3& point_in_b);
Vec3 Transform(const Sim3& a_from_b, const Vec3& point_in_b);
// Camera pose b_from_cam mapped to a_from_cam by the similarity a_from_b (scale moves the
// camera centre only; the rotation stays a rotation).
Rigid3 TransformPose(const Sim3& a_from_b, const Rigid3& b_from_cam);

// The similarity enu_from_vo that maps keyframe k's VO pose `vo_from_cam_k` onto its global
// pose (orientation `enu_from_cam_k`, camera centre at `cam_k_in_enu`) with `metres_per_vo_unit`.
Sim3 EnuFromVo(const Quat& enu_from_cam_k, const Vec3& cam_k_in_enu, double metres_per_vo_unit,
               const Rigid3& vo_from_cam_k);

// WGS84 meridian (M) and prime-vertical (N) radii of curvature at `latitude_deg`, metres.
double MeridianRadiusM(double latitude_deg);
double PrimeVerticalRadiusM(double latitude_deg);

// Moves `origin` by `offset_enu_m` (east, north, up metres in the ENU tangent frame at
// origin): the local tangent-plane approximation, expanded to second order in the offset with
// the WGS84 radii of curvature M (meridian) and N (prime vertical) taken at the target height:
//   dlat = n / (M+h) - e^2 tan(lat) / (2 (M+h)(N+h)),  dlon = e / ((N+h) cos lat) (1 + n tan(lat) / (M+h)),
//   dh   = u + (e^2 + n^2) / (2 sqrt((M+h)(N+h)))   (the plane's rise above the ellipsoid).
// Error against the exact ellipsoidal ENU->geodetic conversion (neglected terms are third
// order, ~d^3 / R^2, plus the variation of M with latitude): below 1 mm for d <= 1 km, 4 mm at
// 2 km, 2 cm at 5 km for |lat| <= 60 deg (tested); re-anchor on fresh fixes beyond ~10 km.
// Not for |lat| > 85 deg (tan(lat) blows up).
Wgs84Position OffsetWgs84(const Wgs84Position& origin, const Vec3& offset_enu_m);
// Inverse of OffsetWgs84 (same approximation): ENU metres of `point` around `origin`.
Vec3 Wgs84OffsetEnu(const Wgs84Position& origin, const Wgs84Position& point);

// Proto conversions (quaternions are normalised on the way in).
Quat QuatFromProto(const v1::Quaternion& q);
Vec3 Vec3FromProto(const v1::Vec3& v);
Rigid3 Rigid3FromProto(const v1::Rigid3& r);
v1::Quaternion ToProto(const Quat& q);
v1::Vec3 ToProto(const Vec3& v);
v1::Rigid3 ToProto(const Rigid3& r);

}  // namespace geoloc
