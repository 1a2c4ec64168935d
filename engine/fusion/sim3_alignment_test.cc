// Umeyama recovers known similarity transforms; the RANSAC wrapper rejects gross outliers and
// handles collinear fixes with orientations, with gravity, and (refusing) with neither.
#include "engine/fusion/sim3_alignment.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>

namespace geoloc {
namespace {

// Asserts a measured figure against its bound and records it (RecordProperty: the ctest log
// and --gtest_output=xml), so the next reader sees how close to the bound the code runs. The
// bounds are about 1.5x the figures measured when they were set (in the comment beside each).
void ExpectAtMost(const std::string& name, double measured, double bound) {
  ::testing::Test::RecordProperty(name, std::to_string(measured));
  std::printf("measured %s = %.4g (bound %.4g)\n", name.c_str(), measured, bound);
  EXPECT_LE(measured, bound) << name;
}

const Sim3d kEnuFromVo(
    3.7, Eigen::Quaterniond(Eigen::AngleAxisd(2.1, Eigen::Vector3d(1, -2, 0.5).normalized())),
    Eigen::Vector3d(120, -45, 38));

double RotationErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.angularDistance(b) * 180 / M_PI;
}

std::vector<AlignmentCorrespondence> MakeTrack(int n, bool collinear, double noise_m,
                                               std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0, 1);
  std::vector<AlignmentCorrespondence> out;
  for (int i = 0; i < n; ++i) {
    AlignmentCorrespondence c;
    const double s = 6.0 * i;
    c.point_in_enu = Eigen::Vector3d(s, collinear ? 0 : 30 * std::sin(s / 40), 40);
    c.point_in_vo = kEnuFromVo.Inverse() * c.point_in_enu;
    c.point_in_enu += noise_m * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    c.sigma_m = std::max(noise_m, 0.1);
    out.push_back(c);
  }
  return out;
}

TEST(UmeyamaAlignment, RecoversKnownTransformExactly) {
  std::mt19937_64 rng(1);
  const auto track = MakeTrack(10, false, 0, rng);
  std::vector<Eigen::Vector3d> src, dst;
  for (const auto& c : track) src.push_back(c.point_in_vo), dst.push_back(c.point_in_enu);
  const absl::StatusOr<Sim3d> sim = UmeyamaAlignment(src, dst);
  ASSERT_TRUE(sim.ok()) << sim.status();
  EXPECT_NEAR(sim->scale, kEnuFromVo.scale, 1e-9);
  EXPECT_LT(RotationErrorDeg(sim->rotation, kEnuFromVo.rotation), 1e-7);
  EXPECT_NEAR((sim->translation - kEnuFromVo.translation).norm(), 0, 1e-7);
  EXPECT_FALSE(UmeyamaAlignment({src[0], src[1]}, {dst[0], dst[1]}).ok());
  EXPECT_FALSE(UmeyamaAlignment({src[0], src[0], src[0]}, {dst[0], dst[1], dst[2]}).ok());
}

TEST(RobustSim3Alignment, RejectsGrossOutliers) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0, 1);
  auto track = MakeTrack(40, false, 2.0, rng);
  std::vector<bool> outlier(track.size(), false);
  for (size_t i = 0; i < track.size(); i += 4) {  // 25 % outliers, 50-500 m off
    const double a = 2 * M_PI * u(rng), d = 50 + 450 * u(rng);
    track[i].point_in_enu += Eigen::Vector3d(d * std::cos(a), d * std::sin(a), 0);
    outlier[i] = true;
  }
  const absl::StatusOr<RobustAlignmentResult> r = RobustSim3Alignment(track, {}, {});
  ASSERT_TRUE(r.ok()) << r.status();
  for (size_t i = 0; i < track.size(); ++i) EXPECT_EQ(r->inliers[i], !outlier[i]) << i;
  // Measured 0.0019, 2.54 deg, 3.82 m (the rms is the 2 m-per-axis noise, ~3.5 m: kept at 4).
  ExpectAtMost("outliers_scale_error", std::abs(r->enu_from_vo.scale / kEnuFromVo.scale - 1),
               0.003);
  ExpectAtMost("outliers_rotation_error_deg",
               RotationErrorDeg(r->enu_from_vo.rotation, kEnuFromVo.rotation), 3.8);
  ExpectAtMost("outliers_rms_m", r->rms_m, 4);
  EXPECT_FALSE(r->collinear);
  // Plain Umeyama on the same data is dragged away by the outliers.
  std::vector<Eigen::Vector3d> src, dst;
  for (const auto& c : track) src.push_back(c.point_in_vo), dst.push_back(c.point_in_enu);
  const absl::StatusOr<Sim3d> plain = UmeyamaAlignment(src, dst);
  ASSERT_TRUE(plain.ok());
  EXPECT_GT(std::abs(plain->scale / kEnuFromVo.scale - 1) * 100 +
                RotationErrorDeg(plain->rotation, kEnuFromVo.rotation),
            5);
}

TEST(RobustSim3Alignment, CollinearFixesNeedOrientationOrGravity) {
  std::mt19937_64 rng(3);
  auto track = MakeTrack(12, true, 0.5, rng);
  const absl::StatusOr<RobustAlignmentResult> none = RobustSim3Alignment(track, {}, {});
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition);

  // Gravity: camera "down" directions known in VO resolve the roll about the track.
  std::vector<Eigen::Vector3d> down_in_vo(
      5, kEnuFromVo.rotation.inverse() * Eigen::Vector3d(0, 0, -1));
  const absl::StatusOr<RobustAlignmentResult> gravity = RobustSim3Alignment(track, down_in_vo, {});
  ASSERT_TRUE(gravity.ok()) << gravity.status();
  EXPECT_TRUE(gravity->collinear);
  ExpectAtMost("gravity_rotation_error_deg",  // measured 0.30 deg
               RotationErrorDeg(gravity->enu_from_vo.rotation, kEnuFromVo.rotation), 0.45);

  // Orientation from one fix (enu_from_cam * cam_from_vo) is enough as well.
  track[3].enu_from_vo_rotation = kEnuFromVo.rotation;
  const absl::StatusOr<RobustAlignmentResult> oriented = RobustSim3Alignment(track, {}, {});
  ASSERT_TRUE(oriented.ok()) << oriented.status();
  EXPECT_LT(RotationErrorDeg(oriented->enu_from_vo.rotation, kEnuFromVo.rotation), 1e-6);
  ExpectAtMost("oriented_scale_error",  // measured 0.0028
               std::abs(oriented->enu_from_vo.scale / kEnuFromVo.scale - 1), 0.0042);
}

TEST(RobustSim3Alignment, RefusesTooFewOrTooClusteredFixes) {
  std::mt19937_64 rng(4);
  auto track = MakeTrack(2, false, 0, rng);
  EXPECT_EQ(RobustSim3Alignment(track, {}, {}).status().code(),
            absl::StatusCode::kFailedPrecondition);
  track = MakeTrack(3, false, 0, rng);  // 12 m of track: RMS spread ~5 m < 10 m
  EXPECT_EQ(RobustSim3Alignment(track, {}, {}).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(MeanRotation, AveragesSignAmbiguousQuaternions) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY()));
  Eigen::Quaterniond minus_q = q;
  minus_q.coeffs() *= -1;
  const Eigen::Quaterniond a =
      q * Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX()));
  const Eigen::Quaterniond b =
      q * Eigen::Quaterniond(Eigen::AngleAxisd(-0.01, Eigen::Vector3d::UnitX()));
  EXPECT_LT(RotationErrorDeg(MeanRotation({a, b, minus_q}), q), 1e-6);
}

}  // namespace
}  // namespace geoloc
