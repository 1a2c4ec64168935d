// The camera attitude prior reaches the ortho engine through a Session: a synthetic ortho scene
// (exact ground truth), one keyframe registered with a correct, a grossly wrong (heading 180 deg
// off, trusted) and a wrong-but-declared-unknown attitude, as a gimbal CameraAttitude and as a
// body AttitudePrior through the SessionStart camera mount.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "common/geo/attitude.h"
#include "server/map_context.h"
#include "server/session.h"
#include "tests/testing/synthetic_ortho_scene.h"

namespace geoloc {
namespace {

using testing::kSceneOrigin;

class SessionAttitudeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto db = OpenDatabase(":memory:", {.create_if_missing = true});
    ASSERT_TRUE(db.ok()) << db.status();
    db_ = db->release();
    MapMeta meta;
    meta.map_id = "attitude";
    meta.origin_latitude_deg = kSceneOrigin.latitude_deg;
    meta.origin_longitude_deg = kSceneOrigin.longitude_deg;
    meta.origin_height_m = kSceneOrigin.height_m;
    meta.crs = "EPSG:32632";
    ASSERT_TRUE(db_->InitMap(meta).ok());
    scene_ = new testing::SyntheticOrthoScene(1536, 0.1, 2024);
    auto report = scene_->Import(db_);
    ASSERT_TRUE(report.ok()) << report.status();
    auto map = LoadMapContext(db_);
    ASSERT_TRUE(map.ok()) << map.status();
    map_ = map->release();
    ASSERT_TRUE(EnableOrthoEngine(map_, {}).ok());
    // Oblique (15 deg) so the gimbal angles are well defined, heading 135 deg.
    truth_ = new Rigid3d(testing::LookDownPose(-5.0, 10.0, 45.0, 135, 15));
    const cv::Mat frame = scene_->Render(*truth_, testing::SceneCamera(), 9);
    std::vector<uchar> buf;
    cv::imencode(".jpg", frame, buf, {cv::IMWRITE_JPEG_QUALITY, 95});
    jpeg_ = new std::string(buf.begin(), buf.end());
  }
  static void TearDownTestSuite() {
    delete map_;
    delete db_;
    delete scene_;
    delete truth_;
    delete jpeg_;
  }

  static v1::SessionStart Start(bool with_mount) {
    v1::SessionStart s;
    s.set_drone_id("uav-attitude");
    const CameraModel c = testing::SceneCamera();
    auto* cam = s.mutable_camera();
    cam->set_width_px(c.width);
    cam->set_height_px(c.height);
    cam->set_fx_px(c.K(0, 0));
    cam->set_fy_px(c.K(1, 1));
    cam->set_cx_px(c.K(0, 2));
    cam->set_cy_px(c.K(1, 2));
    for (int i = 0; i < c.dist.cols; ++i) cam->add_distortion(c.dist.at<double>(0, i));
    if (with_mount) {
      const Eigen::Quaterniond q(Mount());
      s.mutable_body_from_cam()->set_w(q.w());
      s.mutable_body_from_cam()->set_x(q.x());
      s.mutable_body_from_cam()->set_y(q.y());
      s.mutable_body_from_cam()->set_z(q.z());
    }
    return s;
  }
  // A nadir camera, image top towards the nose.
  static Eigen::Matrix3d Mount() { return BodyFromForwardCam(90); }

  // GNSS prior 3.2 m off the truth (sigma 3 m); the wire attitudes are relative to north and up
  // there, not to the map's ENU axes.
  static GeodeticPoint PriorPosition() {
    return map_->frame.ToGeodetic(truth_->translation + Eigen::Vector3d(2.5, -2.0, 1.5));
  }
  static Eigen::Matrix3d LocalEnuFromCam(double yaw_offset_deg) {
    const Eigen::Matrix3d map_from_local = map_->frame.ThisEnuFromEnuAt(PriorPosition());
    return Eigen::AngleAxisd(-yaw_offset_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
           map_from_local.transpose() * truth_->rotation.toRotationMatrix();
  }

  static v1::Keyframe Keyframe() {
    v1::Keyframe k;
    k.set_seq(1);
    k.set_timestamp_s(1);
    k.set_jpeg(*jpeg_);
    k.mutable_vo_from_cam()->mutable_rotation()->set_w(1);
    const GeodeticPoint g = PriorPosition();
    k.mutable_gnss()->mutable_position()->set_latitude_deg(g.latitude_deg);
    k.mutable_gnss()->mutable_position()->set_longitude_deg(g.longitude_deg);
    k.mutable_gnss()->mutable_position()->set_height_m(g.height_m);
    k.mutable_gnss()->set_horizontal_sigma_m(3);
    k.mutable_gnss()->set_vertical_sigma_m(5);
    return k;
  }
  static v1::Keyframe WithGimbal(double yaw_offset_deg, double yaw_sigma_deg) {
    v1::Keyframe k = Keyframe();
    const Eigen::Vector3d angles = GimbalAnglesDeg(LocalEnuFromCam(yaw_offset_deg));
    v1::CameraAttitude* a = k.mutable_camera_attitude();
    a->set_roll_deg(angles[0]);
    a->set_pitch_deg(angles[1]);
    a->set_yaw_deg(angles[2]);
    a->set_tilt_sigma_deg(0.5);
    a->set_yaw_sigma_deg(yaw_sigma_deg);
    return k;
  }
  static v1::Keyframe WithBody(double yaw_offset_deg) {
    v1::Keyframe k = Keyframe();
    const Eigen::Vector3d angles =
        BodyAttitudeDeg(LocalEnuFromCam(yaw_offset_deg) * Mount().transpose());
    v1::AttitudePrior* a = k.mutable_attitude();
    a->set_roll_deg(angles[0]);
    a->set_pitch_deg(angles[1]);
    a->set_yaw_deg(angles[2]);
    a->set_sigma_deg(0.5);
    return k;
  }

  // The pose answer of a fresh session for `keyframe`.
  static v1::KeyframePose Answer(const v1::Keyframe& keyframe, bool with_mount = false) {
    Session session(map_, {});
    auto accepted = session.Start(Start(with_mount));
    EXPECT_TRUE(accepted.ok()) << accepted.status();
    const std::vector<v1::FlightUpdate> updates = session.ProcessKeyframe(keyframe);
    for (const v1::FlightUpdate& u : updates) {
      if (u.has_pose()) return u.pose();
    }
    ADD_FAILURE() << "no pose answer";
    return {};
  }

  static void ExpectOrthoFixAtTruth(const v1::KeyframePose& pose, const char* what) {
    ASSERT_EQ(pose.status(), v1::POSE_STATUS_LOCALIZED) << what << ": " << pose.reason();
    EXPECT_EQ(pose.last_fix_source(), v1::FIX_SOURCE_ORTHO) << what;
    const Eigen::Vector3d enu = map_->frame.ToEnu({pose.position().latitude_deg(),
                                                   pose.position().longitude_deg(),
                                                   pose.position().height_m()});
    const double error = (enu - truth_->translation).norm();
    std::printf("%s: position error %.3f m\n", what, error);
    EXPECT_LT(error, 0.5) << what;
  }
  static void ExpectNoOrthoFix(const v1::KeyframePose& pose, const char* what) {
    EXPECT_NE(pose.last_fix_source(), v1::FIX_SOURCE_ORTHO) << what;
    EXPECT_NE(pose.reason().find("ortho: "), std::string::npos) << what << ": " << pose.reason();
    std::printf("%s: %s\n", what, pose.reason().c_str());
  }

  static inline Database* db_ = nullptr;
  static inline MapContext* map_ = nullptr;
  static inline testing::SyntheticOrthoScene* scene_ = nullptr;
  static inline Rigid3d* truth_ = nullptr;
  static inline std::string* jpeg_ = nullptr;
};

TEST_F(SessionAttitudeTest, GimbalAttitudeIsThePriorOfTheRegistration) {
  ExpectOrthoFixAtTruth(Answer(Keyframe()), "no attitude");
  ExpectOrthoFixAtTruth(Answer(WithGimbal(0, 1)), "correct gimbal attitude");
  // Heading 180 deg off and trusted (0.5 deg): the registrar must refuse the disagreeing pose,
  // so the prior reached it.
  ExpectNoOrthoFix(Answer(WithGimbal(180, 0.5)), "gimbal heading 180 deg off, trusted");
  // The same wrong heading declared unknown (yaw sigma >= 180): heading from the data.
  ExpectOrthoFixAtTruth(Answer(WithGimbal(180, 180)), "gimbal heading 180 deg off, unknown");
}

TEST_F(SessionAttitudeTest, BodyAttitudeCountsOnlyThroughTheCameraMount) {
  ExpectOrthoFixAtTruth(Answer(WithBody(0), /*with_mount=*/true), "correct body attitude");
  ExpectNoOrthoFix(Answer(WithBody(180), /*with_mount=*/true),
                   "body heading 180 deg off, with mount");
  // Without SessionStart.body_from_cam the body attitude says nothing about the camera.
  ExpectOrthoFixAtTruth(Answer(WithBody(180), /*with_mount=*/false),
                        "body heading 180 deg off, no mount");
}

}  // namespace
}  // namespace geoloc
