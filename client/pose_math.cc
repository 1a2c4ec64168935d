// Quaternion, rigid, similarity and small-offset WGS84 arithmetic for the thin client.
#include "client/pose_math.h"

#include <cmath>

namespace geoloc {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kWgs84A = 6378137.0;                     // semi-major axis, m
constexpr double kWgs84F = 1.0 / 298.257223563;           // flattening
constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);    // first eccentricity squared

}  // namespace

Vec3 Add(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 Sub(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 Scale(double s, const Vec3& a) { return {s * a.x, s * a.y, s * a.z}; }
double Dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
double Norm(const Vec3& a) { return std::sqrt(Dot(a, a)); }

Quat Multiply(const Quat& a, const Quat& b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
          a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}

Quat Conjugate(const Quat& q) { return {q.w, -q.x, -q.y, -q.z}; }

double Norm(const Quat& q) { return std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z); }

Quat Normalized(const Quat& q) {
  const double n = Norm(q);
  if (!(n > 0) || !std::isfinite(n)) return Quat{};
  return {q.w / n, q.x / n, q.y / n, q.z / n};
}

Vec3 Rotate(const Quat& q, const Vec3& v) {
  // v' = v + 2 w (u x v) + 2 u x (u x v), u = vector part.
  const Vec3 u{q.x, q.y, q.z};
  const Vec3 uv = Cross(u, v);
  const Vec3 uuv = Cross(u, uv);
  return Add(v, Add(Scale(2.0 * q.w, uv), Scale(2.0, uuv)));
}

Quat QuatFromAxisAngle(const Vec3& axis, double angle_rad) {
  const double n = Norm(axis);
  if (!(n > 0)) return Quat{};
  const double s = std::sin(0.5 * angle_rad) / n;
  return {std::cos(0.5 * angle_rad), axis.x * s, axis.y * s, axis.z * s};
}

double RotationAngle(const Quat& q) {
  const Quat u = Normalized(q);
  const double v = std::sqrt(u.x * u.x + u.y * u.y + u.z * u.z);
  return 2.0 * std::atan2(v, std::abs(u.w));
}

Rigid3 Compose(const Rigid3& a_from_b, const Rigid3& b_from_c) {
  return {Normalized(Multiply(a_from_b.rotation, b_from_c.rotation)),
          Add(Rotate(a_from_b.rotation, b_from_c.translation), a_from_b.translation)};
}

Rigid3 Inverse(const Rigid3& a_from_b) {
  const Quat inv = Conjugate(a_from_b.rotation);
  return {inv, Scale(-1.0, Rotate(inv, a_from_b.translation))};
}

Vec3 Transform(const Rigid3& a_from_b, const Vec3& p) {
  return Add(Rotate(a_from_b.rotation, p), a_from_b.translation);
}

Vec3 Transform(const Sim3& a_from_b, const Vec3& p) {
  return Add(Scale(a_from_b.scale, Rotate(a_from_b.rotation, p)), a_from_b.translation);
}

Rigid3 TransformPose(const Sim3& a_from_b, const Rigid3& b_from_cam) {
  return {Normalized(Multiply(a_from_b.rotation, b_from_cam.rotation)),
          Transform(a_from_b, b_from_cam.translation)};
}

Sim3 EnuFromVo(const Quat& enu_from_cam_k, const Vec3& cam_k_in_enu, double metres_per_vo_unit,
               const Rigid3& vo_from_cam_k) {
  // R = R_enu_cam * R_vo_cam^T; t chosen so that the VO camera centre lands on cam_k_in_enu.
  Sim3 s;
  s.scale = metres_per_vo_unit;
  s.rotation = Normalized(Multiply(enu_from_cam_k, Conjugate(vo_from_cam_k.rotation)));
  s.translation =
      Sub(cam_k_in_enu, Scale(s.scale, Rotate(s.rotation, vo_from_cam_k.translation)));
  return s;
}

double MeridianRadiusM(double latitude_deg) {
  const double s = std::sin(latitude_deg * kDegToRad);
  const double w2 = 1.0 - kWgs84E2 * s * s;
  return kWgs84A * (1.0 - kWgs84E2) / (w2 * std::sqrt(w2));
}

double PrimeVerticalRadiusM(double latitude_deg) {
  const double s = std::sin(latitude_deg * kDegToRad);
  return kWgs84A / std::sqrt(1.0 - kWgs84E2 * s * s);
}

Wgs84Position OffsetWgs84(const Wgs84Position& origin, const Vec3& offset_enu_m) {
  const double e = offset_enu_m.x;
  const double n = offset_enu_m.y;
  const double u = offset_enu_m.z;
  const double lat = origin.latitude_deg * kDegToRad;
  // Radii at the target height: a point u metres up sweeps a smaller angle per metre.
  const double m = MeridianRadiusM(origin.latitude_deg) + origin.height_m + u;
  const double r = PrimeVerticalRadiusM(origin.latitude_deg) + origin.height_m + u;
  const double tan_lat = std::tan(lat);
  // Second-order expansion of the tangent-plane point: moving east along the plane drifts
  // toward the equator (-e^2 tan / 2MN); moving north shrinks the parallel's radius.
  const double dlat = n / m - e * e * tan_lat / (2.0 * m * r);
  const double dlon = e / (r * std::cos(lat)) * (1.0 + n * tan_lat / m);
  Wgs84Position out;
  out.latitude_deg = origin.latitude_deg + dlat / kDegToRad;
  out.longitude_deg = origin.longitude_deg + dlon / kDegToRad;
  if (out.longitude_deg > 180.0) out.longitude_deg -= 360.0;
  if (out.longitude_deg < -180.0) out.longitude_deg += 360.0;
  // The tangent plane rises above the ellipsoid by d^2 / 2R.
  out.height_m = origin.height_m + u + (e * e + n * n) / (2.0 * std::sqrt(m * r));
  return out;
}

Vec3 Wgs84OffsetEnu(const Wgs84Position& origin, const Wgs84Position& point) {
  const double m = MeridianRadiusM(origin.latitude_deg) + origin.height_m;
  const double r = PrimeVerticalRadiusM(origin.latitude_deg) + origin.height_m;
  const double cos_lat = std::cos(origin.latitude_deg * kDegToRad);
  // Fixed-point inversion of OffsetWgs84: correct the offset by the first-order image of the
  // residual until it vanishes (converges in a few steps for offsets of kilometres).
  Vec3 enu;
  for (int i = 0; i < 6; ++i) {
    const Wgs84Position at = OffsetWgs84(origin, enu);
    double dlon = point.longitude_deg - at.longitude_deg;
    if (dlon > 180.0) dlon -= 360.0;
    if (dlon < -180.0) dlon += 360.0;
    enu.x += dlon * kDegToRad * r * cos_lat;
    enu.y += (point.latitude_deg - at.latitude_deg) * kDegToRad * m;
    enu.z += point.height_m - at.height_m;
  }
  return enu;
}

Quat QuatFromProto(const v1::Quaternion& q) { return Normalized({q.w(), q.x(), q.y(), q.z()}); }

Vec3 Vec3FromProto(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

Rigid3 Rigid3FromProto(const v1::Rigid3& r) {
  // An unset rotation on the wire is all zeros: read it as identity.
  return {QuatFromProto(r.rotation()), Vec3FromProto(r.translation())};
}

v1::Quaternion ToProto(const Quat& q) {
  v1::Quaternion out;
  out.set_w(q.w);
  out.set_x(q.x);
  out.set_y(q.y);
  out.set_z(q.z);
  return out;
}

v1::Vec3 ToProto(const Vec3& v) {
  v1::Vec3 out;
  out.set_x(v.x);
  out.set_y(v.y);
  out.set_z(v.z);
  return out;
}

v1::Rigid3 ToProto(const Rigid3& r) {
  v1::Rigid3 out;
  *out.mutable_rotation() = ToProto(r.rotation);
  *out.mutable_translation() = ToProto(r.translation);
  return out;
}

}  // namespace geoloc
