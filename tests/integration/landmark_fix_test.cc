// A landmark end to end (seed 003): `geoloc-map import-landmarks` stores a template with its GCP
// file in a real map, the real geoloc-server loads the landmark engine, and LocalizeFrame on a
// nadir JPEG with the landmark in view answers the camera position from it
// (FIX_SOURCE_LANDMARK) near the truth.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iomanip>

#include <opencv2/imgcodecs.hpp>

#include "common/geo/geodetic.h"
#include "engine/localization/landmarks/landmark_scene_test_util.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

TEST(LandmarkFixTest, LocalizeFrameAnswersFromAnImportedLandmark) {
  const std::string dir = ::testing::TempDir() + "/landmark_fix_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  const LandmarkScene scene = MakeLandmarkScene(2000, 1600, 31);  // 1 m/px "satellite" image
  const GeodeticPoint o = scene.frame.origin();
  std::ostringstream origin;
  origin << std::setprecision(12) << o.latitude_deg << ',' << o.longitude_deg << ',' << o.height_m;
  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", origin.str()});
  ASSERT_EQ(init.exit_code, 0) << init.output;
  // The template (240 x 200 px) and its GCP file, imported by the real command.
  cv::Mat image;
  const LandmarkRecord record = scene.Template({900, 700, 240, 200}, "square", &image);
  ASSERT_TRUE(cv::imwrite(dir + "/square.png", image));
  {
    std::ofstream gcps(dir + "/square.csv");
    gcps << "pixel_x,pixel_y,lat,lon,h\n" << std::setprecision(12);
    for (const GroundControlPoint& g : record.gcps) {
      gcps << g.u_px << ',' << g.v_px << ',' << g.latitude_deg << ',' << g.longitude_deg
           << ',' << g.height_m << '\n';
    }
  }
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-landmarks", map,
                              dir + "/square.png", "--gcps", dir + "/square.csv"});
  ASSERT_EQ(imported.exit_code, 0) << imported.output;

  // Nadir camera 500 m up over the landmark, heading 30 deg, f = 500 px (1 m/px on the ground).
  const Eigen::Vector2d centre = scene.EnuOfScenePx({1020, 800});
  const NadirView view = MakeNadirView(scene, centre, 500, 30, 500);
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", view.bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 92});

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  auto stub = v1::Localization::NewStub(TestChannel(server.address()));
  v1::LocalizeFrameRequest request;
  v1::CameraIntrinsics* k = request.mutable_camera();
  k->set_width_px(640);
  k->set_height_px(480);
  k->set_fx_px(view.camera.K(0, 0));
  k->set_fy_px(view.camera.K(1, 1));
  k->set_cx_px(view.camera.K(0, 2));
  k->set_cy_px(view.camera.K(1, 2));
  request.set_jpeg(std::string(jpeg.begin(), jpeg.end()));
  // GNSS 15 m off with a 20 m sigma.
  const GeodeticPoint prior = scene.frame.ToGeodetic(view.centre_enu + Eigen::Vector3d(15, -5, 0));
  request.mutable_prior()->mutable_position()->set_latitude_deg(prior.latitude_deg);
  request.mutable_prior()->mutable_position()->set_longitude_deg(prior.longitude_deg);
  request.mutable_prior()->mutable_position()->set_height_m(prior.height_m);
  request.mutable_prior()->set_horizontal_sigma_m(20);
  request.mutable_prior()->set_vertical_sigma_m(10);
  grpc::ClientContext context;
  v1::LocalizeFrameResponse answer;
  const grpc::Status status = stub->LocalizeFrame(&context, request, &answer);
  ASSERT_TRUE(status.ok()) << status.error_message() << "\n" << server.log();
  EXPECT_EQ(answer.pose().last_fix_source(), v1::FIX_SOURCE_LANDMARK) << answer.pose().reason();
  EXPECT_GT(answer.reference_id(), 0u);
  const Eigen::Vector3d got = scene.frame.ToEnu({answer.pose().position().latitude_deg(),
                                                 answer.pose().position().longitude_deg(),
                                                 answer.pose().position().height_m()});
  const Eigen::Vector3d error = got - view.centre_enu;
  std::printf("LocalizeFrame from a landmark: camera error %.2f m horizontal, %.2f m up (%s)\n",
              error.head<2>().norm(), error.z(), answer.pose().reason().c_str());
  // 1 m/px template seen from 500 m; the engine test measures 0.81 m with an attitude prior,
  // here none is sent (the tilt is free): within the 15 m prior error by far.
  EXPECT_LT(error.head<2>().norm(), 5.0);
  EXPECT_EQ(server.Stop(), 0) << server.log();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace geoloc::testing
