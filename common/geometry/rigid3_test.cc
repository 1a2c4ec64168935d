// Rigid3d / Sim3d against rotation-matrix arithmetic done by hand.
#include "common/geometry/rigid3.h"

#include <gtest/gtest.h>

namespace geoloc {
namespace {

Eigen::Quaterniond Rot(double angle, Eigen::Vector3d axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

TEST(Rigid3d, InverseComposesToIdentity) {
  const Rigid3d b_from_a(Rot(0.7, {1, 2, 3}), {4, -5, 6});
  const Rigid3d id = b_from_a * b_from_a.Inverse();
  EXPECT_NEAR(id.rotation.angularDistance(Eigen::Quaterniond::Identity()), 0, 1e-12);
  EXPECT_NEAR(id.translation.norm(), 0, 1e-12);
}

TEST(Rigid3d, CompositionMatchesMatrices) {
  const Rigid3d c_from_b(Rot(0.3, {0, 0, 1}), {1, 0, 0});
  const Rigid3d b_from_a(Rot(-1.1, {1, 1, 0}), {0, 2, -1});
  const Eigen::Vector3d x_a(0.5, -0.25, 3);
  Eigen::Matrix4d mcb = Eigen::Matrix4d::Identity(), mba = Eigen::Matrix4d::Identity();
  mcb.topRows<3>() = c_from_b.ToMatrix();
  mba.topRows<3>() = b_from_a.ToMatrix();
  const Eigen::Vector4d expected = mcb * mba * x_a.homogeneous();
  EXPECT_NEAR(((c_from_b * b_from_a) * x_a - expected.head<3>()).norm(), 0, 1e-12);
}

TEST(Sim3d, InverseAndTransformPose) {
  const Sim3d b_from_a(2.5, Rot(1.2, {0, 1, 1}), {10, 20, 30});
  const Eigen::Vector3d x(1, 2, 3);
  EXPECT_NEAR((b_from_a.Inverse() * (b_from_a * x) - x).norm(), 0, 1e-12);
  EXPECT_NEAR((b_from_a * x - (2.5 * (b_from_a.rotation * x) + b_from_a.translation)).norm(), 0,
              1e-12);
  const Rigid3d a_from_cam(Rot(0.4, {1, 0, 0}), {1, 1, 1});
  const Rigid3d b_from_cam = b_from_a.TransformPose(a_from_cam);
  // A point 1 unit in front of the camera lands scale units away from the centre in b.
  const Eigen::Vector3d ahead_b = b_from_a * (a_from_cam * Eigen::Vector3d(0, 0, 1));
  EXPECT_NEAR((ahead_b - b_from_cam.translation).norm(), 2.5, 1e-12);
  EXPECT_NEAR((b_from_cam.rotation * Eigen::Vector3d(0, 0, 1) -
               (ahead_b - b_from_cam.translation) / 2.5).norm(), 0, 1e-12);
}

TEST(IsValidRotation, RejectsNonUnitAndNaN) {
  EXPECT_TRUE(IsValidRotation(Eigen::Quaterniond(1, 0, 0, 0)));
  EXPECT_FALSE(IsValidRotation(Eigen::Quaterniond(2, 0, 0, 0)));
  EXPECT_FALSE(IsValidRotation(Eigen::Quaterniond(NAN, 0, 0, 0)));
}

}  // namespace
}  // namespace geoloc
