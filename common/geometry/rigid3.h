// Rigid and similarity transforms with frame-named conventions (COLMAP rigid3.h style):
// `b_from_a` maps points in frame a to frame b: x_b = rotation * x_a + translation
// (Sim3d adds a scale: x_b = scale * rotation * x_a + translation).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace geoloc {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  Rigid3d Inverse() const {
    const Eigen::Quaterniond inv = rotation.inverse();
    return Rigid3d(inv, -(inv * translation));
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  // Composition: (c_from_b * b_from_a) = c_from_a.
  Rigid3d operator*(const Rigid3d& b_from_a) const {
    return Rigid3d((rotation * b_from_a.rotation).normalized(),
                   rotation * b_from_a.translation + translation);
  }
  Eigen::Matrix<double, 3, 4> ToMatrix() const {
    Eigen::Matrix<double, 3, 4> m;
    m.leftCols<3>() = rotation.toRotationMatrix();
    m.col(3) = translation;
    return m;
  }
};

struct Sim3d {
  double scale = 1;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Sim3d() = default;
  Sim3d(double s, const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : scale(s), rotation(r), translation(t) {}

  Sim3d Inverse() const {
    const Eigen::Quaterniond inv = rotation.inverse();
    return Sim3d(1.0 / scale, inv, -(inv * translation) / scale);
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Sim3d operator*(const Sim3d& b_from_a) const {
    return Sim3d(scale * b_from_a.scale, (rotation * b_from_a.rotation).normalized(),
                 scale * (rotation * b_from_a.translation) + translation);
  }
  // Maps a camera pose `a_from_cam` (rigid, in frame a) to frame b; scale moves the centre only.
  Rigid3d TransformPose(const Rigid3d& a_from_cam) const {
    return Rigid3d((rotation * a_from_cam.rotation).normalized(), (*this) * a_from_cam.translation);
  }
};

// True when the quaternion norm is within `tolerance` of 1 and every value is finite.
inline bool IsValidRotation(const Eigen::Quaterniond& q, double tolerance = 1e-3) {
  return q.coeffs().allFinite() && std::abs(q.norm() - 1.0) <= tolerance;
}

}  // namespace geoloc
