// Ground-point pose estimation (engine/localization/ground_pose.h).
#include "engine/localization/ground_pose.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

// cam_from_enu as OpenCV rvec / tvec.
void ToRvecTvec(const Rigid3d& enu_from_cam, cv::Mat* rvec, cv::Mat* tvec) {
  const Rigid3d cam_from_enu = enu_from_cam.Inverse();
  cv::Mat r;
  cv::eigen2cv(Eigen::Matrix3d(cam_from_enu.rotation.toRotationMatrix()), r);
  cv::Rodrigues(r, *rvec);
  cv::eigen2cv(Eigen::Vector3d(cam_from_enu.translation), *tvec);
}

Rigid3d FromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  cv::cv2eigen(r, rotation);
  cv::cv2eigen(tvec, translation);
  return Rigid3d(Eigen::Quaterniond(rotation).normalized(), translation).Inverse();
}

std::vector<cv::Point3d> ToCv(const std::vector<Eigen::Vector3d>& points) {
  std::vector<cv::Point3d> out(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    out[i] = cv::Point3d(points[i].x(), points[i].y(), points[i].z());
  }
  return out;
}

std::vector<cv::Point2d> Project(const Rigid3d& enu_from_cam,
                                 const std::vector<cv::Point3d>& points,
                                 const CameraModel& camera) {
  cv::Mat rvec, tvec;
  ToRvecTvec(enu_from_cam, &rvec, &tvec);
  std::vector<cv::Point2d> projected;
  cv::projectPoints(points, rvec, tvec, cv::Mat(camera.K), camera.dist, projected);
  return projected;
}

Eigen::Matrix3d SkewExp(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// Pose perturbed by x = [dC (3), dtheta (3)]: centre + dC, rotation Exp(dtheta) * R.
Rigid3d Perturb(const Rigid3d& enu_from_cam, const Eigen::Matrix<double, 6, 1>& x) {
  const Eigen::Matrix3d r = SkewExp(x.tail<3>()) * enu_from_cam.rotation.toRotationMatrix();
  return Rigid3d(Eigen::Quaterniond(r).normalized(), enu_from_cam.translation + x.head<3>());
}

bool AllInFront(const Rigid3d& enu_from_cam, const std::vector<Eigen::Vector3d>& points) {
  const Rigid3d cam_from_enu = enu_from_cam.Inverse();
  for (const Eigen::Vector3d& p : points) {
    if ((cam_from_enu * p).z() <= 0) return false;
  }
  return true;
}

// Whitened attitude-prior residuals of `pose`: tilt (2) / tilt sigma, then heading (1) / yaw
// sigma unless the heading is unknown.
int PriorResiduals(const Rigid3d& pose, const GroundPoseOptions& o, double* r) {
  Eigen::Vector2d tilt;
  double yaw = 0;
  SplitTiltYaw(pose.rotation, *o.prior_enu_from_cam, &tilt, &yaw);
  r[0] = tilt.x() / o.prior_sigma_rad;
  r[1] = tilt.y() / o.prior_sigma_rad;
  const double yaw_sigma = o.prior_yaw_sigma_rad > 0 ? o.prior_yaw_sigma_rad : o.prior_sigma_rad;
  if (yaw_sigma >= M_PI) return 2;
  r[2] = yaw / yaw_sigma;
  return 3;
}

int PriorResidualCount(const GroundPoseOptions& o) {
  const double yaw_sigma = o.prior_yaw_sigma_rad > 0 ? o.prior_yaw_sigma_rad : o.prior_sigma_rad;
  return yaw_sigma >= M_PI ? 2 : 3;
}

// Gauss-Newton on x = [dC, dtheta] minimising whitened reprojection residuals plus the
// attitude prior; returns the refined pose, the information matrix J^T J and the sum of
// squared whitened residuals at it.
Rigid3d RefineWithAttitudePrior(const Rigid3d& start, const std::vector<cv::Point3d>& points,
                                const std::vector<cv::Point2d>& pixels, const CameraModel& camera,
                                double sigma_px, const GroundPoseOptions& options,
                                Eigen::Matrix<double, 6, 6>* information, double* chi2) {
  const int n = static_cast<int>(points.size());
  const int m = PriorResidualCount(options);
  auto residuals = [&](const Rigid3d& pose) {
    Eigen::VectorXd r(2 * n + m);
    const std::vector<cv::Point2d> projected = Project(pose, points, camera);
    for (int i = 0; i < n; ++i) {
      r(2 * i) = (projected[i].x - pixels[i].x) / sigma_px;
      r(2 * i + 1) = (projected[i].y - pixels[i].y) / sigma_px;
    }
    PriorResiduals(pose, options, r.data() + 2 * n);
    return r;
  };
  Rigid3d pose = start;
  const double steps[6] = {1e-4, 1e-4, 1e-4, 1e-7, 1e-7, 1e-7};
  Eigen::MatrixXd jacobian(2 * n + m, 6);
  for (int iteration = 0; iteration < 10; ++iteration) {
    const Eigen::VectorXd r = residuals(pose);
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> dx = Eigen::Matrix<double, 6, 1>::Zero();
      dx[k] = steps[k];
      jacobian.col(k) =
          (residuals(Perturb(pose, dx)) - residuals(Perturb(pose, -dx))) / (2 * steps[k]);
    }
    const Eigen::Matrix<double, 6, 6> h = jacobian.transpose() * jacobian;
    const Eigen::Matrix<double, 6, 1> delta = h.ldlt().solve(-jacobian.transpose() * r);
    *information = h;
    if (!delta.allFinite()) break;
    // Gauss-Newton may overshoot when the start is far (e.g. a tilted unconstrained PnP
    // against a tight prior): keep the step only when it lowers the cost.
    const Rigid3d next = Perturb(pose, delta);
    if (residuals(next).squaredNorm() > r.squaredNorm()) break;
    pose = next;
    if (delta.head<3>().norm() < 1e-5 && delta.tail<3>().norm() < 1e-8) break;
  }
  *chi2 = residuals(pose).squaredNorm();
  return pose;
}
}  // namespace

void SplitTiltYaw(const Eigen::Quaterniond& enu_from_cam, const Eigen::Quaterniond& prior,
                  Eigen::Vector2d* tilt_rad, double* yaw_rad) {
  // error = twist(up) * swing(horizontal axis): the twist is the error's projection on up.
  Eigen::Quaterniond error = (enu_from_cam * prior.inverse()).normalized();
  if (error.w() < 0) error.coeffs() = -error.coeffs();
  const double norm = std::hypot(error.w(), error.z());
  Eigen::Quaterniond twist = Eigen::Quaterniond::Identity();
  if (norm > 1e-12) twist = Eigen::Quaterniond(error.w() / norm, 0, 0, error.z() / norm);
  const Eigen::Quaterniond swing = twist.inverse() * error;
  const Eigen::AngleAxisd swing_axis(swing);
  const Eigen::Vector3d v = swing_axis.angle() * swing_axis.axis();
  *tilt_rad = v.head<2>();
  *yaw_rad = 2 * std::atan2(twist.z(), twist.w());
  if (*yaw_rad > M_PI) *yaw_rad -= 2 * M_PI;
  if (*yaw_rad <= -M_PI) *yaw_rad += 2 * M_PI;
}

absl::StatusOr<Rigid3d> PoseFromGroundHomography(const cv::Matx33d& image_from_ground,
                                                 const cv::Matx33d& K, double ground_up_m) {
  Eigen::Matrix3d h, k;
  cv::cv2eigen(cv::Mat(image_from_ground), h);
  cv::cv2eigen(cv::Mat(K), k);
  if (!h.allFinite() || std::abs(h.determinant()) < 1e-300) {
    return absl::FailedPreconditionError("homography is singular");
  }
  Eigen::Matrix3d m = k.inverse() * h;  // ~ [r1 r2 t + ground_up * r3]
  double scale = 2.0 / (m.col(0).norm() + m.col(1).norm());
  // The ground must be in front: depth of the plane point under the principal ray > 0.
  if ((scale * m.col(2)).z() < 0) scale = -scale;
  Eigen::Matrix3d r;
  r.col(0) = scale * m.col(0);
  r.col(1) = scale * m.col(1);
  r.col(2) = r.col(0).cross(r.col(1));
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  if (rotation.determinant() < 0) {
    return absl::FailedPreconditionError("homography implies a reflection");
  }
  const Eigen::Vector3d t = scale * m.col(2) - ground_up_m * rotation.col(2);
  const Rigid3d cam_from_enu(Eigen::Quaterniond(rotation).normalized(), t);
  const Rigid3d enu_from_cam = cam_from_enu.Inverse();
  if (enu_from_cam.translation.z() <= ground_up_m) {
    return absl::FailedPreconditionError("homography puts the camera below the ground");
  }
  return enu_from_cam;
}

Eigen::Matrix<double, 6, 6> PoseCovariance(const Rigid3d& enu_from_cam,
                                           const std::vector<Eigen::Vector3d>& points_enu,
                                           const CameraModel& camera, double sigma_px) {
  const std::vector<cv::Point3d> points = ToCv(points_enu);
  const int n = static_cast<int>(points.size());
  Eigen::MatrixXd jacobian(2 * n, 6);
  const double steps[6] = {1e-4, 1e-4, 1e-4, 1e-7, 1e-7, 1e-7};
  for (int k = 0; k < 6; ++k) {
    Eigen::Matrix<double, 6, 1> dx = Eigen::Matrix<double, 6, 1>::Zero();
    dx[k] = steps[k];
    const std::vector<cv::Point2d> plus = Project(Perturb(enu_from_cam, dx), points, camera);
    const std::vector<cv::Point2d> minus = Project(Perturb(enu_from_cam, -dx), points, camera);
    for (int i = 0; i < n; ++i) {
      jacobian(2 * i, k) = (plus[i].x - minus[i].x) / (2 * steps[k]);
      jacobian(2 * i + 1, k) = (plus[i].y - minus[i].y) / (2 * steps[k]);
    }
  }
  const Eigen::Matrix<double, 6, 6> information = jacobian.transpose() * jacobian;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(information);
  if (eigen.info() != Eigen::Success || eigen.eigenvalues().minCoeff() <= 1e-12) {
    return Eigen::Matrix<double, 6, 6>::Identity() * 1e6;
  }
  return sigma_px * sigma_px * information.inverse();
}

absl::StatusOr<GroundPose> EstimateGroundPose(const std::vector<cv::Point2d>& pixels,
                                              const std::vector<Eigen::Vector3d>& points_enu,
                                              const CameraModel& camera,
                                              const GroundPoseOptions& options) {
  if (pixels.size() != points_enu.size()) {
    return absl::InvalidArgumentError("pixels and points differ in count");
  }
  if (static_cast<int>(pixels.size()) < std::max(options.min_points, 4)) {
    return absl::InvalidArgumentError(
        absl::StrCat("PnP needs at least ", options.min_points, " points, got ", pixels.size()));
  }
  GroundPose result;
  try {
    // Centre the object points for conditioning (ENU coordinates can be kilometres large).
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : points_enu) centre += p;
    centre /= static_cast<double>(points_enu.size());
    std::vector<Eigen::Vector3d> local(points_enu.size());
    for (size_t i = 0; i < local.size(); ++i) local[i] = points_enu[i] - centre;
    const std::vector<cv::Point3d> all_object = ToCv(local);
    // Each pass fits the current inliers, then re-selects inliers among all points, so a point
    // rejected under an early, outlier-biased pose can come back.
    std::vector<int> index(pixels.size());
    for (size_t i = 0; i < index.size(); ++i) index[i] = static_cast<int>(i);
    cv::Mat rvec, tvec;
    Rigid3d pose;
    constexpr int kPasses = 4;
    for (int pass = 0; pass < kPasses; ++pass) {
      std::vector<cv::Point3d> object;
      std::vector<cv::Point2d> image;
      for (int i : index) {
        object.push_back(all_object[i]);
        image.push_back(pixels[i]);
      }
      if (pass == 0 && !cv::solvePnP(object, image, cv::Mat(camera.K), camera.dist, rvec, tvec,
                                     false, cv::SOLVEPNP_SQPNP)) {
        return absl::FailedPreconditionError("SQPnP found no pose");
      }
      cv::solvePnPRefineLM(object, image, cv::Mat(camera.K), camera.dist, rvec, tvec);
      pose = FromRvecTvec(rvec, tvec);
      if (options.prior_enu_from_cam) {
        // Trim against the prior-constrained pose: points off the ground plane (roofs, cars)
        // cannot hide in a tilted pose then. Pixel sigma from the unconstrained fit (robust).
        std::vector<cv::Point2d> fitted;
        cv::projectPoints(object, rvec, tvec, cv::Mat(camera.K), camera.dist, fitted);
        std::vector<double> r(fitted.size());
        for (size_t i = 0; i < fitted.size(); ++i) r[i] = cv::norm(fitted[i] - image[i]);
        std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
        const double sigma = std::max(options.min_sigma_px, r[r.size() / 2] / 1.1774);
        Eigen::Matrix<double, 6, 6> unused;
        double unused_chi2 = 0;
        pose = RefineWithAttitudePrior(pose, object, image, camera, sigma, options, &unused,
                                       &unused_chi2);
        ToRvecTvec(pose, &rvec, &tvec);
      }
      std::vector<cv::Point2d> projected;
      cv::projectPoints(all_object, rvec, tvec, cv::Mat(camera.K), camera.dist, projected);
      std::vector<double> residual(pixels.size());
      for (size_t i = 0; i < pixels.size(); ++i) residual[i] = cv::norm(projected[i] - pixels[i]);
      double sum2 = 0;
      std::vector<double> inlier_residual;
      for (int i : index) {
        sum2 += residual[i] * residual[i];
        inlier_residual.push_back(residual[i]);
      }
      const double dof = std::max(1.0, 2.0 * index.size() - 6.0);
      result.rms_px = std::sqrt(sum2 / index.size());
      result.sigma_px = std::max(std::sqrt(sum2 / dof), options.min_sigma_px);
      if (pass == kPasses - 1) break;
      // Robust sigma: the median norm of a 2D Gaussian residual is 1.1774 sigma.
      std::nth_element(inlier_residual.begin(),
                       inlier_residual.begin() + inlier_residual.size() / 2, inlier_residual.end());
      const double robust_sigma = inlier_residual[inlier_residual.size() / 2] / 1.1774;
      const double limit = std::max(options.outlier_threshold_px, 3 * robust_sigma);
      std::vector<int> kept;
      for (size_t i = 0; i < pixels.size(); ++i) {
        if (residual[i] <= limit) kept.push_back(static_cast<int>(i));
      }
      if (static_cast<int>(kept.size()) < options.min_points) {
        return absl::FailedPreconditionError(
            absl::StrCat("only ", kept.size(), " of ", pixels.size(), " points fit the PnP pose"));
      }
      index.swap(kept);
    }
    std::vector<cv::Point3d> inlier_object;
    std::vector<cv::Point2d> inlier_image;
    std::vector<Eigen::Vector3d> inlier_points;
    for (int i : index) {
      inlier_object.push_back(all_object[i]);
      inlier_image.push_back(pixels[i]);
      inlier_points.push_back(points_enu[i]);
    }
    Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
    double chi2 = 0;
    if (options.prior_enu_from_cam) {
      pose = RefineWithAttitudePrior(pose, inlier_object, inlier_image, camera, result.sigma_px,
                                     options, &information, &chi2);
      const int dof = std::max(1, 2 * static_cast<int>(inlier_object.size()) +
                                      PriorResidualCount(options) - 6);
      result.reduced_chi2 = chi2 / dof;
      Eigen::Vector2d tilt;
      double yaw = 0;
      SplitTiltYaw(pose.rotation, *options.prior_enu_from_cam, &tilt, &yaw);
      result.tilt_deviation_rad = tilt.norm();
      result.yaw_deviation_rad = std::abs(yaw);
      const std::vector<cv::Point2d> projected = Project(pose, inlier_object, camera);
      double sum2 = 0;
      for (size_t i = 0; i < projected.size(); ++i) {
        sum2 += std::pow(cv::norm(projected[i] - inlier_image[i]), 2);
      }
      result.rms_px = std::sqrt(sum2 / projected.size());
    }
    // Back to absolute ENU.
    result.enu_from_cam = Rigid3d(pose.rotation, pose.translation + centre);
    result.inliers = index;
    if (!AllInFront(result.enu_from_cam, inlier_points)) {
      return absl::FailedPreconditionError("PnP pose puts ground points behind the camera");
    }
    if (options.prior_enu_from_cam) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(information);
      // The full 6-DoF inverse keeps the tilt-position coupling; a prior that disagrees with
      // the points (reduced chi-square above 1) widens it rather than being believed.
      result.covariance = eigen.info() == Eigen::Success && eigen.eigenvalues().minCoeff() > 1e-12
                              ? Eigen::Matrix<double, 6, 6>(information.inverse() *
                                                            std::max(1.0, result.reduced_chi2))
                              : Eigen::Matrix<double, 6, 6>::Identity() * 1e6;
    } else {
      result.covariance =
          PoseCovariance(result.enu_from_cam, inlier_points, camera, result.sigma_px);
      result.reduced_chi2 = std::pow(result.rms_px / result.sigma_px, 2) * index.size() /
                            std::max(1.0, index.size() - 3.0);
    }
  } catch (const cv::Exception& e) {
    return absl::FailedPreconditionError(absl::StrCat("PnP failed: ", e.what()));
  }
  return result;
}

}  // namespace geoloc
