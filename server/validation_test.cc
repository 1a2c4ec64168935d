// Every rejection rule of server/validation.h, one by one, against a valid baseline.
#include "server/validation.h"

#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgcodecs.hpp>

namespace geoloc {
namespace {

v1::CameraIntrinsics Camera() {
  v1::CameraIntrinsics c;
  c.set_width_px(64);
  c.set_height_px(48);
  c.set_fx_px(50);
  c.set_fy_px(50);
  c.set_cx_px(32);
  c.set_cy_px(24);
  return c;
}

std::string Jpeg(int w, int h) {
  std::vector<uchar> buf;
  cv::imencode(".jpg", cv::Mat(h, w, CV_8UC3, cv::Scalar(10, 20, 30)), buf);
  return std::string(buf.begin(), buf.end());
}

v1::Keyframe Keyframe(uint64_t seq) {
  v1::Keyframe k;
  k.set_seq(seq);
  k.set_timestamp_s(1.5);
  k.set_jpeg(Jpeg(64, 48));
  k.mutable_vo_from_cam()->mutable_rotation()->set_w(1);
  return k;
}

TEST(ValidateCamera, AcceptsGoodRejectsAbsurd) {
  EXPECT_TRUE(ValidateCamera(Camera()).ok());
  auto c = Camera();
  c.set_fx_px(0);
  EXPECT_FALSE(ValidateCamera(c).ok());
  c = Camera();
  c.set_fy_px(NAN);
  EXPECT_FALSE(ValidateCamera(c).ok());
  c = Camera();
  c.set_width_px(0);
  EXPECT_FALSE(ValidateCamera(c).ok());
  c = Camera();
  c.set_cx_px(1000);
  EXPECT_FALSE(ValidateCamera(c).ok());
  c = Camera();
  c.add_distortion(0.1);  // one coefficient is not a valid OpenCV model
  EXPECT_FALSE(ValidateCamera(c).ok());
  for (int i = 0; i < 4; ++i) c.add_distortion(0.01);
  EXPECT_TRUE(ValidateCamera(c).ok());  // five
}

TEST(ValidateSessionStart, NeedsDroneIdAndCamera) {
  v1::SessionStart s;
  EXPECT_FALSE(ValidateSessionStart(s).ok());
  s.set_drone_id("uav-1");
  EXPECT_FALSE(ValidateSessionStart(s).ok());
  *s.mutable_camera() = Camera();
  EXPECT_TRUE(ValidateSessionStart(s).ok());
  s.set_drone_id(std::string(200, 'x'));
  EXPECT_FALSE(ValidateSessionStart(s).ok());
}

TEST(ValidateKeyframe, BaselineIsValid) {
  EXPECT_TRUE(ValidateKeyframe(Keyframe(1), Camera(), 0).ok());
}

TEST(ValidateKeyframe, RejectsEachProblem) {
  const auto camera = Camera();
  EXPECT_FALSE(ValidateKeyframe(Keyframe(0), camera, 0).ok());           // seq 0
  EXPECT_FALSE(ValidateKeyframe(Keyframe(5), camera, 5).ok());           // not increasing
  EXPECT_FALSE(ValidateKeyframe(Keyframe(4), camera, 5).ok());
  auto k = Keyframe(6);
  k.mutable_vo_from_cam()->mutable_translation()->set_x(NAN);
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());
  k = Keyframe(6);
  k.mutable_vo_from_cam()->mutable_translation()->set_z(INFINITY);
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());
  k = Keyframe(6);
  k.mutable_vo_from_cam()->mutable_rotation()->set_w(2);                 // not unit
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());
  k = Keyframe(6);
  k.set_jpeg("definitely not a jpeg");
  auto s = ValidateKeyframe(k, camera, 5);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("not a JPEG"), std::string::npos) << s.message();
  k = Keyframe(6);
  k.set_jpeg(Jpeg(32, 48));                                              // wrong size
  s = ValidateKeyframe(k, camera, 5);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("32x48"), std::string::npos) << s.message();
  k = Keyframe(6);
  k.clear_jpeg();
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());                     // no content
  k = Keyframe(6);
  k.mutable_gnss()->mutable_position()->set_latitude_deg(95);
  k.mutable_gnss()->set_horizontal_sigma_m(5);
  k.mutable_gnss()->set_vertical_sigma_m(5);
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());                     // bad GNSS
  k = Keyframe(6);
  auto* d = k.add_detections();
  d->set_x_min_px(10);
  d->set_x_max_px(5);
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());                     // inverted box
  k = Keyframe(6);
  k.clear_vo_from_cam();
  EXPECT_FALSE(ValidateKeyframe(k, camera, 5).ok());
}

TEST(ValidateKeyframe, FeaturesMustBeConsistent) {
  auto k = Keyframe(1);
  auto* f = k.mutable_features();
  f->set_detector("ORB");
  f->set_descriptor_size(32);
  for (int i = 0; i < 6; ++i) f->add_xy_px(i);
  f->set_descriptors(std::string(3 * 32, '\1'));
  EXPECT_TRUE(ValidateKeyframe(k, Camera(), 0).ok());
  f->set_descriptors(std::string(2 * 32, '\1'));
  EXPECT_FALSE(ValidateKeyframe(k, Camera(), 0).ok());
}

v1::CameraAttitude Gimbal() {
  v1::CameraAttitude a;
  a.set_roll_deg(0.5);
  a.set_pitch_deg(-90);
  a.set_yaw_deg(359.5);
  a.set_tilt_sigma_deg(1);
  a.set_yaw_sigma_deg(180);  // heading unknown is valid
  return a;
}

void ExpectInvalid(const absl::Status& s, const std::string& needle) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_NE(s.message().find(needle), std::string_view::npos) << s;
}

TEST(ValidateSessionStart, BodyFromCamMustBeAUnitQuaternion) {
  v1::SessionStart s;
  s.set_drone_id("uav-1");
  *s.mutable_camera() = Camera();
  // Nadir camera: camera z (optical axis) = body z (down), camera x = body y (right).
  auto* q = s.mutable_body_from_cam();
  q->set_w(std::sqrt(0.5));
  q->set_z(std::sqrt(0.5));
  EXPECT_TRUE(ValidateSessionStart(s).ok());
  q->set_w(0);
  q->set_z(0);  // set but all zero: degenerate
  ExpectInvalid(ValidateSessionStart(s), "body_from_cam is not a unit quaternion (norm 0.000000)");
  q->set_w(2);
  ExpectInvalid(ValidateSessionStart(s), "norm 2.000000");
  q->set_w(NAN);
  ExpectInvalid(ValidateSessionStart(s), "body_from_cam has a NaN");
  q->set_w(1.0005);  // within 1e-3: text-file precision is fine
  EXPECT_TRUE(ValidateSessionStart(s).ok());
}

TEST(ValidateCameraAttitude, RangesAndSigmas) {
  EXPECT_TRUE(ValidateCameraAttitude(Gimbal()).ok());
  auto a = Gimbal();
  a.set_pitch_deg(-90.5);
  ExpectInvalid(ValidateCameraAttitude(a), "pitch in [-90, 90]");
  a = Gimbal();
  a.set_roll_deg(181);
  ExpectInvalid(ValidateCameraAttitude(a), "|roll| <= 180");
  a = Gimbal();
  a.set_yaw_deg(INFINITY);
  ExpectInvalid(ValidateCameraAttitude(a), "must be finite");
  a = Gimbal();
  a.set_tilt_sigma_deg(0);
  ExpectInvalid(ValidateCameraAttitude(a), "tilt_sigma_deg 0 must be in (0, 180]");
  a = Gimbal();
  a.set_tilt_sigma_deg(NAN);
  ExpectInvalid(ValidateCameraAttitude(a), "tilt_sigma_deg");
  a = Gimbal();
  a.set_yaw_sigma_deg(-1);
  ExpectInvalid(ValidateCameraAttitude(a), "yaw_sigma_deg -1");
  a = Gimbal();
  a.set_yaw_sigma_deg(INFINITY);
  ExpectInvalid(ValidateCameraAttitude(a), "yaw_sigma_deg");
}

TEST(ValidateKeyframe, CameraAttitudeIsChecked) {
  auto k = Keyframe(1);
  *k.mutable_camera_attitude() = Gimbal();
  EXPECT_TRUE(ValidateKeyframe(k, Camera(), 0).ok());
  k.mutable_camera_attitude()->set_tilt_sigma_deg(-2);
  ExpectInvalid(ValidateKeyframe(k, Camera(), 0), "keyframe seq 1: camera_attitude.tilt_sigma_deg");
}

TEST(ValidateLocalizeFrameRequest, CameraAttitudeIsChecked) {
  v1::LocalizeFrameRequest r;
  *r.mutable_camera() = Camera();
  r.set_jpeg(Jpeg(64, 48));
  *r.mutable_camera_attitude() = Gimbal();
  EXPECT_TRUE(ValidateLocalizeFrameRequest(r).ok());
  r.mutable_camera_attitude()->set_pitch_deg(95);
  ExpectInvalid(ValidateLocalizeFrameRequest(r), "pitch 95");
}

}  // namespace
}  // namespace geoloc
