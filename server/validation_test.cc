// Every rejection rule of server/validation.h, one by one, against a valid baseline.
#include "server/validation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <opencv2/core.hpp>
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

// The cost bounds of issue 15: each refused with a message naming the limit.
TEST(InputLimits, RefuseExpensiveInputsUpFront) {
  InputLimits limits;
  v1::CameraIntrinsics huge;
  huge.set_width_px(16384);
  huge.set_height_px(16384);
  huge.set_fx_px(10000);
  huge.set_fy_px(10000);
  huge.set_cx_px(8192);
  huge.set_cy_px(8192);
  const absl::Status too_big = ValidateCamera(huge, limits);
  EXPECT_FALSE(too_big.ok());
  EXPECT_NE(too_big.message().find("max_image_pixels"), std::string::npos);

  // Progressive JPEG with libjpeg's 10 scans passes the default (16) and fails a limit of 4.
  cv::Mat img(48, 64, CV_8UC3);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  std::vector<uchar> buf;
  ASSERT_TRUE(cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
  const std::string progressive(buf.begin(), buf.end());
  v1::CameraIntrinsics cam;
  cam.set_width_px(64);
  cam.set_height_px(48);
  cam.set_fx_px(50);
  cam.set_fy_px(50);
  cam.set_cx_px(32);
  cam.set_cy_px(24);
  EXPECT_TRUE(ValidateJpeg(progressive, cam, limits).ok());
  InputLimits strict;
  strict.max_jpeg_scans = 4;
  const absl::Status scans = ValidateJpeg(progressive, cam, strict);
  EXPECT_NE(scans.message().find("10 scans"), std::string::npos) << scans;
  strict.max_image_bytes = static_cast<int64_t>(progressive.size()) - 1;
  EXPECT_NE(ValidateJpeg(progressive, cam, strict).message().find("max_image_bytes"),
            std::string::npos);
}

TEST(InputLimits, KeyframeCountsStringsAndNonFiniteFields) {
  InputLimits limits;
  limits.max_detections = 2;
  limits.max_class_name_bytes = 8;
  v1::CameraIntrinsics cam;
  cam.set_width_px(64);
  cam.set_height_px(48);
  cam.set_fx_px(50);
  cam.set_fy_px(50);
  cam.set_cx_px(32);
  cam.set_cy_px(24);
  std::vector<uchar> buf;
  ASSERT_TRUE(cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(9)), buf));
  v1::Keyframe k;
  k.set_seq(1);
  k.set_jpeg(std::string(buf.begin(), buf.end()));
  k.mutable_vo_from_cam()->mutable_rotation()->set_w(1);
  auto add = [&](const std::string& name, float x_max) {
    auto* d = k.add_detections();
    d->set_class_name(name);
    d->set_x_min_px(1);
    d->set_y_min_px(1);
    d->set_x_max_px(x_max);
    d->set_y_max_px(5);
    d->set_score(0.5);
  };
  add("car", 5);
  EXPECT_TRUE(ValidateKeyframe(k, cam, 0, limits).ok());
  add("car", std::numeric_limits<float>::infinity());  // +inf passed the old check
  EXPECT_FALSE(ValidateKeyframe(k, cam, 0, limits).ok());
  k.mutable_detections(1)->set_x_max_px(6);
  EXPECT_TRUE(ValidateKeyframe(k, cam, 0, limits).ok());
  add("car", 5);
  EXPECT_NE(ValidateKeyframe(k, cam, 0, limits).message().find("3 detections"), std::string::npos);
  k.mutable_detections()->RemoveLast();
  k.mutable_detections(0)->set_class_name("a-very-long-class");
  EXPECT_NE(ValidateKeyframe(k, cam, 0, limits).message().find("class_name"), std::string::npos);
  k.mutable_detections(0)->set_class_name("car\x1b[2J");
  EXPECT_NE(ValidateKeyframe(k, cam, 0, limits).message().find("control character"),
            std::string::npos);
  k.mutable_detections(0)->set_class_name("car");
  k.mutable_altitude()->set_has_agl(true);
  k.mutable_altitude()->set_agl_m(std::numeric_limits<double>::infinity());
  EXPECT_NE(ValidateKeyframe(k, cam, 0, limits).message().find("altitude"), std::string::npos);
  // Absent values: NaN is the protocol's "absent", +-inf is refused even where it is ignored.
  k.mutable_altitude()->set_has_agl(false);
  EXPECT_FALSE(ValidateKeyframe(k, cam, 0, limits).ok());
  k.mutable_altitude()->set_agl_m(std::nan(""));
  k.mutable_altitude()->set_barometric_height_m(std::nan(""));
  EXPECT_TRUE(ValidateKeyframe(k, cam, 0, limits).ok());
  k.mutable_altitude()->set_barometric_height_m(-std::numeric_limits<double>::infinity());
  EXPECT_FALSE(ValidateKeyframe(k, cam, 0, limits).ok());
  k.mutable_altitude()->set_has_barometric(true);
  k.mutable_altitude()->set_barometric_height_m(std::nan(""));
  EXPECT_FALSE(ValidateKeyframe(k, cam, 0, limits).ok());
  k.mutable_altitude()->set_barometric_height_m(480.5);
  EXPECT_TRUE(ValidateKeyframe(k, cam, 0, limits).ok());
}

TEST(ValidateSessionStart, DroneIdMustBePrintable) {
  v1::SessionStart s;
  s.set_drone_id("evil\x1b]0;pwned\x07");
  auto* c = s.mutable_camera();
  c->set_width_px(64);
  c->set_height_px(48);
  c->set_fx_px(50);
  c->set_fy_px(50);
  c->set_cx_px(32);
  c->set_cy_px(24);
  EXPECT_NE(ValidateSessionStart(s).message().find("control character"), std::string::npos);
  s.set_drone_id("uav-7 \xc3\xa9");  // UTF-8 is fine
  EXPECT_TRUE(ValidateSessionStart(s).ok());
}

}  // namespace
}  // namespace geoloc
