// Ceres cost functors of the session pose graph (Ceres snavely_reprojection_error.h style).
// A keyframe state is q = enu_from_cam rotation (Eigen quaternion, EigenQuaternionManifold),
// t = camera centre in ENU (m), l = log(metres per VO unit). Residuals are whitened.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "ceres/autodiff_cost_function.h"

namespace geoloc::internal {

template <typename T>
Eigen::Matrix<T, 3, 1> SmallAngle(const Eigen::Quaternion<T>& q) {
  // 2 * vec(q) with the sign chosen for the short way round: ~ the rotation vector.
  const T sign = q.w() < T(0) ? T(-1) : T(1);
  return T(2) * sign * q.vec();
}

// VO relative motion between consecutive keyframes i -> j of one segment: cam_i_from_cam_j =
// (q_ij, t_ij) with t_ij in VO units. Residual (7): rotation, translation in cam_i (m), and the
// log-scale random walk l_j - l_i.
struct VoEdgeCost {
  VoEdgeCost(const Eigen::Quaterniond& q_ij, const Eigen::Vector3d& t_ij, double inv_sigma_rot,
             double inv_sigma_trans, double inv_sigma_log_scale)
      : q_ij(q_ij),
        t_ij(t_ij),
        inv_sigma_rot(inv_sigma_rot),
        inv_sigma_trans(inv_sigma_trans),
        inv_sigma_log_scale(inv_sigma_log_scale) {}

  template <typename T>
  bool operator()(const T* qi_ptr, const T* ti_ptr, const T* li, const T* qj_ptr, const T* tj_ptr,
                  const T* lj, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> qi(qi_ptr), qj(qj_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> ti(ti_ptr), tj(tj_ptr);
    const Eigen::Quaternion<T> err = q_ij.cast<T>().conjugate() * (qi.conjugate() * qj);
    const Eigen::Matrix<T, 3, 1> rot = SmallAngle(err) * T(inv_sigma_rot);
    const Eigen::Matrix<T, 3, 1> trans =
        (qi.conjugate() * (tj - ti) - exp(li[0]) * t_ij.cast<T>()) * T(inv_sigma_trans);
    for (int k = 0; k < 3; ++k) {
      residual[k] = rot[k];
      residual[3 + k] = trans[k];
    }
    residual[6] = (lj[0] - li[0]) * T(inv_sigma_log_scale);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Quaterniond& q_ij, const Eigen::Vector3d& t_ij,
                                     double inv_sigma_rot, double inv_sigma_trans,
                                     double inv_sigma_log_scale) {
    return new ceres::AutoDiffCostFunction<VoEdgeCost, 7, 4, 3, 1, 4, 3, 1>(
        new VoEdgeCost(q_ij, t_ij, inv_sigma_rot, inv_sigma_trans, inv_sigma_log_scale));
  }

  Eigen::Quaterniond q_ij;
  Eigen::Vector3d t_ij;
  double inv_sigma_rot, inv_sigma_trans, inv_sigma_log_scale;
};

// Across a VO reset: consecutive keyframes of two segments stay close in position (speed
// bound times dt) and orientation. Residual (6).
struct BridgeCost {
  BridgeCost(double inv_sigma_rot, double inv_sigma_trans)
      : inv_sigma_rot(inv_sigma_rot), inv_sigma_trans(inv_sigma_trans) {}

  template <typename T>
  bool operator()(const T* qi_ptr, const T* ti_ptr, const T* qj_ptr, const T* tj_ptr,
                  T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> qi(qi_ptr), qj(qj_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> ti(ti_ptr), tj(tj_ptr);
    const Eigen::Matrix<T, 3, 1> rot = SmallAngle(Eigen::Quaternion<T>(qi.conjugate() * qj));
    for (int k = 0; k < 3; ++k) {
      residual[k] = rot[k] * T(inv_sigma_rot);
      residual[3 + k] = (tj[k] - ti[k]) * T(inv_sigma_trans);
    }
    return true;
  }

  static ceres::CostFunction* Create(double inv_sigma_rot, double inv_sigma_trans) {
    return new ceres::AutoDiffCostFunction<BridgeCost, 6, 4, 3, 4, 3>(
        new BridgeCost(inv_sigma_rot, inv_sigma_trans));
  }

  double inv_sigma_rot, inv_sigma_trans;
};

// Absolute position (fix or GNSS): residual (3) = sqrt_information * (t - p).
struct PositionPriorCost {
  PositionPriorCost(const Eigen::Vector3d& position, const Eigen::Matrix3d& sqrt_information)
      : position(position), sqrt_information(sqrt_information) {}

  template <typename T>
  bool operator()(const T* t_ptr, T* residual) const {
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_ptr);
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = sqrt_information.cast<T>() * (t - position.cast<T>());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& position,
                                     const Eigen::Matrix3d& sqrt_information) {
    return new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
        new PositionPriorCost(position, sqrt_information));
  }

  Eigen::Vector3d position;
  Eigen::Matrix3d sqrt_information;
};

// Height (barometer / rangefinder + DEM): residual (1) = (t_up - up) / sigma.
struct HeightPriorCost {
  HeightPriorCost(double up_m, double inv_sigma) : up_m(up_m), inv_sigma(inv_sigma) {}

  template <typename T>
  bool operator()(const T* t_ptr, T* residual) const {
    residual[0] = (t_ptr[2] - T(up_m)) * T(inv_sigma);
    return true;
  }

  static ceres::CostFunction* Create(double up_m, double inv_sigma) {
    return new ceres::AutoDiffCostFunction<HeightPriorCost, 1, 3>(
        new HeightPriorCost(up_m, inv_sigma));
  }

  double up_m, inv_sigma;
};

// Absolute orientation (fix orientation or IMU attitude): the error rotation q * q_obs^-1 in
// ENU axes; x, y (tilt) whitened by inv_sigma_tilt, z (yaw) by inv_sigma_yaw (0: unobserved).
struct RotationPriorCost {
  RotationPriorCost(const Eigen::Quaterniond& enu_from_cam, double inv_sigma_tilt,
                    double inv_sigma_yaw)
      : observed(enu_from_cam), inv_sigma_tilt(inv_sigma_tilt), inv_sigma_yaw(inv_sigma_yaw) {}

  template <typename T>
  bool operator()(const T* q_ptr, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Matrix<T, 3, 1> e =
        SmallAngle(Eigen::Quaternion<T>(q * observed.cast<T>().conjugate()));
    residual[0] = e[0] * T(inv_sigma_tilt);
    residual[1] = e[1] * T(inv_sigma_tilt);
    residual[2] = e[2] * T(inv_sigma_yaw);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Quaterniond& enu_from_cam, double inv_sigma_tilt,
                                     double inv_sigma_yaw) {
    return new ceres::AutoDiffCostFunction<RotationPriorCost, 3, 4>(
        new RotationPriorCost(enu_from_cam, inv_sigma_tilt, inv_sigma_yaw));
  }

  Eigen::Quaterniond observed;
  double inv_sigma_tilt, inv_sigma_yaw;
};

// Gaussian prior on one whole keyframe state (the marginal of everything before a sliding
// window, summarised by its filtered information at the linearisation point q0, t0, l0). The
// tangent is the one of ceres::EigenQuaternionManifold (q = [cos|d|, sin|d| d/|d|] * q0, so d is
// half the ENU rotation vector), position, log-scale: the axes of ChainMarginals. Residual (7).
struct StatePriorCost {
  using Matrix7 = Eigen::Matrix<double, 7, 7>;
  using Vector7 = Eigen::Matrix<double, 7, 1>;
  // Residual S d + r0: with S^T S = F and S^T r0 = g it is the quadratic 1/2 d^T F d + g^T d.
  StatePriorCost(const Eigen::Quaterniond& q0, const Eigen::Vector3d& t0, double l0,
                 const Matrix7& sqrt_information, const Vector7& r0)
      : q0(q0), t0(t0), l0(l0), sqrt_information(sqrt_information), r0(r0) {}

  template <typename T>
  bool operator()(const T* q_ptr, const T* t_ptr, const T* l, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_ptr);
    Eigen::Matrix<T, 7, 1> d;
    d.template head<3>() = T(0.5) * SmallAngle(Eigen::Quaternion<T>(q * q0.cast<T>().conjugate()));
    d.template segment<3>(3) = t - t0.cast<T>();
    d[6] = l[0] - T(l0);
    Eigen::Map<Eigen::Matrix<T, 7, 1>> r(residual);
    r = sqrt_information.cast<T>() * d + r0.cast<T>();
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Quaterniond& q0, const Eigen::Vector3d& t0,
                                     double l0, const Matrix7& sqrt_information,
                                     const Vector7& r0 = Vector7::Zero()) {
    return new ceres::AutoDiffCostFunction<StatePriorCost, 7, 4, 3, 1>(
        new StatePriorCost(q0, t0, l0, sqrt_information, r0));
  }

  Eigen::Quaterniond q0;
  Eigen::Vector3d t0;
  double l0;
  Matrix7 sqrt_information;
  Vector7 r0;
};

}  // namespace geoloc::internal
