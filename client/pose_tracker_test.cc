// PoseTracker / PredictPose: the VO extrapolation against a brute-force rotation-matrix
// reference, status rules, trajectory corrections, ack counting and latency.
#include "client/pose_tracker.h"

#include <array>
#include <cmath>

#include "gtest/gtest.h"

namespace geoloc {
namespace {

using Mat3 = std::array<std::array<double, 3>, 3>;
constexpr double kPi = 3.14159265358979323846;

Mat3 Matrix(const Quat& q) {
  const double w = q.w, x = q.x, y = q.y, z = q.z;
  return {{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
           {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
           {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}
Mat3 Mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) c[i][j] += a[i][k] * b[k][j];
  return c;
}
Mat3 Transpose(const Mat3& a) {
  Mat3 t{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) t[i][j] = a[j][i];
  return t;
}
Vec3 Mul(const Mat3& a, const Vec3& v) {
  return {a[0][0] * v.x + a[0][1] * v.y + a[0][2] * v.z,
          a[1][0] * v.x + a[1][1] * v.y + a[1][2] * v.z,
          a[2][0] * v.x + a[2][1] * v.y + a[2][2] * v.z};
}

v1::KeyframePose GlobalPose(uint64_t seq, const Quat& enu_from_cam, double scale,
                            v1::PoseStatus status = v1::POSE_STATUS_LOCALIZED) {
  v1::KeyframePose p;
  p.set_seq(seq);
  p.set_status(status);
  p.mutable_position()->set_latitude_deg(47.3);
  p.mutable_position()->set_longitude_deg(8.5);
  p.mutable_position()->set_height_m(500);
  *p.mutable_enu_from_cam() = ToProto(enu_from_cam);
  p.set_metric_scale(scale);
  return p;
}

v1::Keyframe Sent(uint64_t seq, const Rigid3& vo_from_cam, uint32_t segment = 0) {
  v1::Keyframe kf;
  kf.set_seq(seq);
  *kf.mutable_vo_from_cam() = ToProto(vo_from_cam);
  kf.set_vo_segment(segment);
  return kf;
}

v1::FlightUpdate PoseUpdate(const v1::KeyframePose& pose) {
  v1::FlightUpdate u;
  *u.mutable_pose() = pose;
  return u;
}

TEST(PredictPoseTest, MatchesRotationMatrixReference) {
  const Rigid3 vo_k{Normalized({0.8, 0.3, -0.1, 0.5}), {1.5, -2.0, 0.7}};
  const Rigid3 vo_now{Normalized({0.6, -0.2, 0.4, 0.1}), {3.0, 1.0, -0.4}};
  const Quat enu_k = Normalized({0.1, 0.9, -0.3, 0.2});
  const double scale = 12.5;
  absl::StatusOr<PredictedPose> got = PredictPose(GlobalPose(7, enu_k, scale), vo_k, vo_now);
  ASSERT_TRUE(got.ok()) << got.status();

  // Reference: R_now = R_ek R_vk^T R_vn; offset = s R_ek R_vk^T (t_vn - t_vk).
  const Mat3 r_vk = Matrix(vo_k.rotation), r_vn = Matrix(vo_now.rotation), r_ek = Matrix(enu_k);
  const Mat3 r_now = Mul(r_ek, Mul(Transpose(r_vk), r_vn));
  const Vec3 offset =
      Scale(scale, Mul(r_ek, Mul(Transpose(r_vk), Sub(vo_now.translation, vo_k.translation))));
  const Mat3 r_got = Matrix(got->enu_from_cam);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(r_got[i][j], r_now[i][j], 1e-12);
  EXPECT_NEAR(got->offset_enu_m.x, offset.x, 1e-10);
  EXPECT_NEAR(got->offset_enu_m.y, offset.y, 1e-10);
  EXPECT_NEAR(got->offset_enu_m.z, offset.z, 1e-10);
  const Wgs84Position expected = OffsetWgs84({47.3, 8.5, 500}, offset);
  EXPECT_DOUBLE_EQ(got->position.latitude_deg, expected.latitude_deg);
  EXPECT_DOUBLE_EQ(got->position.longitude_deg, expected.longitude_deg);
  EXPECT_DOUBLE_EQ(got->position.height_m, expected.height_m);
  EXPECT_EQ(got->base_seq, 7u);
}

TEST(PredictPoseTest, TenVoUnitsAlongCameraXIsFiveMetresNorth) {
  // Camera x points north in ENU (yaw 90 deg about up); scale 0.5 m per VO unit.
  const Quat enu_k = QuatFromAxisAngle({0, 0, 1}, kPi / 2);
  absl::StatusOr<PredictedPose> got =
      PredictPose(GlobalPose(1, enu_k, 0.5), Rigid3{}, Rigid3{Quat{}, {10, 0, 0}});
  ASSERT_TRUE(got.ok());
  EXPECT_NEAR(got->offset_enu_m.x, 0, 1e-12);
  EXPECT_NEAR(got->offset_enu_m.y, 5, 1e-12);
  EXPECT_NEAR(got->position.latitude_deg - 47.3,
              5.0 / (MeridianRadiusM(47.3) + 500) * 180 / kPi, 1e-12);
}

TEST(PredictPoseTest, RejectsMissingPositionAndScale) {
  v1::KeyframePose not_init;
  not_init.set_status(v1::POSE_STATUS_NOT_INITIALIZED);
  EXPECT_EQ(PredictPose(not_init, {}, {}).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(PredictPose(GlobalPose(1, {}, 0), {}, {}).status().code(),
            absl::StatusCode::kFailedPrecondition);
  v1::KeyframePose no_orientation = GlobalPose(1, {}, 1.0);
  no_orientation.clear_enu_from_cam();
  EXPECT_EQ(PredictPose(no_orientation, {}, {}).status().code(),
            absl::StatusCode::kFailedPrecondition);
}

TEST(PoseTrackerTest, CurrentPoseUsesNewestGlobalPoseAndCorrections) {
  PoseTracker t;
  const auto now = PoseTracker::Clock::now();
  EXPECT_EQ(t.CurrentPose({}).status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(t.RecordSent(Sent(1, Rigid3{Quat{}, {0, 0, 0}}), now).ok());
  ASSERT_TRUE(t.RecordSent(Sent(2, Rigid3{Quat{}, {1, 0, 0}}), now).ok());
  ASSERT_TRUE(t.RecordSent(Sent(3, Rigid3{Quat{}, {2, 0, 0}}), now).ok());
  t.OnUpdate(PoseUpdate(GlobalPose(1, {}, 2.0)), now);
  v1::KeyframePose uninit;
  uninit.set_seq(3);
  uninit.set_status(v1::POSE_STATUS_NOT_INITIALIZED);
  t.OnUpdate(PoseUpdate(uninit), now);
  // Newest global is seq 1 (seq 3 has none): VO x 5 from seq 1 at 2 m/unit = 10 m east.
  absl::StatusOr<PredictedPose> p = t.CurrentPose(Rigid3{Quat{}, {5, 0, 0}});
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->base_seq, 1u);
  EXPECT_NEAR(p->offset_enu_m.x, 10, 1e-12);
  // A trajectory correction gives seq 2 a PREDICTED pose with scale 3.
  v1::FlightUpdate traj;
  *traj.mutable_trajectory()->add_poses() = GlobalPose(2, {}, 3.0, v1::POSE_STATUS_PREDICTED);
  t.OnUpdate(traj, now);
  p = t.CurrentPose(Rigid3{Quat{}, {5, 0, 0}});
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->base_seq, 2u);
  EXPECT_EQ(p->base_status, v1::POSE_STATUS_PREDICTED);
  EXPECT_NEAR(p->offset_enu_m.x, 12, 1e-12);
  // Unknown scale on the newest global pose.
  t.OnUpdate(PoseUpdate(GlobalPose(3, {}, 0.0)), now);
  EXPECT_EQ(t.CurrentPose({}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(PoseTrackerTest, VoSegmentChangeIsFailedPrecondition) {
  PoseTracker t;
  const auto now = PoseTracker::Clock::now();
  ASSERT_TRUE(t.RecordSent(Sent(1, {}, 0), now).ok());
  t.OnUpdate(PoseUpdate(GlobalPose(1, {}, 1.0)), now);
  ASSERT_TRUE(t.CurrentPose({}).ok());
  ASSERT_TRUE(t.RecordSent(Sent(2, {}, 1), now).ok());
  EXPECT_EQ(t.CurrentPose({}).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(PoseTrackerTest, SeqMustIncrease) {
  PoseTracker t;
  const auto now = PoseTracker::Clock::now();
  ASSERT_TRUE(t.RecordSent(Sent(5, {}), now).ok());
  EXPECT_EQ(t.RecordSent(Sent(5, {}), now).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(t.RecordSent(Sent(4, {}), now).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(t.RecordSent(Sent(6, {}), now).ok());
}

TEST(PoseTrackerTest, AcksAndLatency) {
  PoseTracker t;
  const auto t0 = PoseTracker::Clock::now();
  ASSERT_TRUE(t.RecordSent(Sent(1, {}), t0).ok());
  ASSERT_TRUE(t.RecordSent(Sent(2, {}), t0 + std::chrono::milliseconds(10)).ok());
  EXPECT_EQ(t.unacked_count(), 2u);
  v1::FlightUpdate ack;
  ack.mutable_ack()->set_seq(1);
  t.OnUpdate(ack, t0);
  EXPECT_EQ(t.unacked_count(), 1u);
  EXPECT_EQ(t.persisted_count(), 0u);
  ack.mutable_ack()->set_persisted(true);
  t.OnUpdate(ack, t0);  // second ack for seq 1, now persisted
  EXPECT_EQ(t.acked_count(), 1u);
  EXPECT_EQ(t.persisted_count(), 1u);
  t.OnUpdate(PoseUpdate(GlobalPose(2, {}, 1)), t0 + std::chrono::milliseconds(35));
  t.OnUpdate(PoseUpdate(GlobalPose(2, {}, 1)), t0 + std::chrono::milliseconds(99));
  ASSERT_TRUE(t.latency().Get(2).has_value());
  EXPECT_NEAR(*t.latency().Get(2), 25.0, 1e-6);  // first pose wins
  EXPECT_FALSE(t.latency().Get(1).has_value());
}

}  // namespace
}  // namespace geoloc
