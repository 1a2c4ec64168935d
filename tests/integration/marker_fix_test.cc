// Surveyed markers end to end: `geoloc-map import-markers` fills a real map, the real
// geoloc-server loads the marker engine, and LocalizeFrame on a JPEG with two of the markers in
// view answers the camera position from them (FIX_SOURCE_MARKER) near the truth.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iomanip>

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/geo/geodetic.h"
#include "engine/localization/markers/marker_scene_test_util.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

TEST(MarkerFixTest, LocalizeFrameAnswersFromSurveyedMarkers) {
  const std::string dir = ::testing::TempDir() + "/marker_fix_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  const LocalFrame frame(GeodeticPoint{47.3769, 8.5417, 450});
  ASSERT_EQ(RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"})
                .exit_code,
            0);
  // Two floor markers (x east, y north, z up: the CSV default orientation), 0.4 m.
  std::vector<SyntheticMarker> markers;
  std::ofstream csv(dir + "/markers.csv");
  csv << "dictionary,marker_id,size_m,lat,lon,h\n";
  for (const auto& [id, east, north] : {std::tuple{7, 0.0, 4.0}, std::tuple{11, 1.5, 6.0}}) {
    SyntheticMarker m;
    m.id = id;
    m.size_m = 0.4;
    m.world_from_marker = Rigid3d(Eigen::Quaterniond::Identity(), {east, north, 0});
    markers.push_back(m);
    const GeodeticPoint g = frame.ToGeodetic({east, north, 0});
    csv << "DICT_4X4_50," << id << ",0.4," << std::setprecision(12) << g.latitude_deg << ','
        << g.longitude_deg << ',' << g.height_m << '\n';
  }
  csv.close();
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-markers", map, dir + "/markers.csv"});
  ASSERT_EQ(imported.exit_code, 0) << imported.output;

  // Camera 3 m up at the origin looking north, 40 deg down.
  const double pitch = 40 * M_PI / 180;
  Eigen::Matrix3d r;
  const Eigen::Vector3d z(0, std::cos(pitch), -std::sin(pitch)), x(1, 0, 0);
  r << x, z.cross(x), z;
  const Rigid3d enu_from_cam(Eigen::Quaterniond(r), {0, 0, 3.0});
  const CameraModel camera = SyntheticCamera640(500);
  std::vector<int> drawn;
  const cv::Mat image = RenderMarkers(MakeTexturedBackground({640, 480}, 3), camera,
                                      enu_from_cam.Inverse(), markers,
                                      cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50),
                                      {}, &drawn);
  ASSERT_EQ(drawn.size(), 2u);
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95});

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  auto stub = v1::Localization::NewStub(TestChannel(server.address()));
  v1::LocalizeFrameRequest request;
  v1::CameraIntrinsics* k = request.mutable_camera();
  k->set_width_px(640);
  k->set_height_px(480);
  k->set_fx_px(camera.K(0, 0));
  k->set_fy_px(camera.K(1, 1));
  k->set_cx_px(camera.K(0, 2));
  k->set_cy_px(camera.K(1, 2));
  request.set_jpeg(std::string(jpeg.begin(), jpeg.end()));
  const GeodeticPoint prior = frame.ToGeodetic({3, -2, 3});  // GNSS a few metres off
  request.mutable_prior()->mutable_position()->set_latitude_deg(prior.latitude_deg);
  request.mutable_prior()->mutable_position()->set_longitude_deg(prior.longitude_deg);
  request.mutable_prior()->mutable_position()->set_height_m(prior.height_m);
  request.mutable_prior()->set_horizontal_sigma_m(5);
  request.mutable_prior()->set_vertical_sigma_m(10);
  grpc::ClientContext context;
  v1::LocalizeFrameResponse answer;
  const grpc::Status status = stub->LocalizeFrame(&context, request, &answer);
  ASSERT_TRUE(status.ok()) << status.error_message() << "\n" << server.log();
  EXPECT_EQ(answer.pose().last_fix_source(), v1::FIX_SOURCE_MARKER) << answer.pose().reason();
  EXPECT_GT(answer.reference_id(), 0u);
  const Eigen::Vector3d got = frame.ToEnu({answer.pose().position().latitude_deg(),
                                           answer.pose().position().longitude_deg(),
                                           answer.pose().position().height_m()});
  std::printf("LocalizeFrame from markers: camera error %.3f m (%s)\n",
              (got - enu_from_cam.translation).norm(), answer.pose().reason().c_str());
  EXPECT_LT((got - enu_from_cam.translation).norm(), 0.15);
  EXPECT_EQ(server.Stop(), 0) << server.log();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace geoloc::testing
