// WriteFlightFixture: an L-shaped pass (2 m per frame north, then east) from the Zurich test
// origin; VO is the same path in a frame rotated 90 deg about up and scaled 0.1 units per metre.
#include "tests/integration/flight_fixture.h"

#include <filesystem>
#include <fstream>
#include <random>

#include "common/geo/geodetic.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace geoloc::testing {

Eigen::Vector3d FixturePositionInEnu(int i, int frames) {
  const int turn = frames / 2;
  if (i <= turn) return Eigen::Vector3d(0, 2.0 * i, 30);
  return Eigen::Vector3d(2.0 * (i - turn), 2.0 * turn, 30);
}

bool WriteFlightFixture(const std::string& dir, const FlightFixtureOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "frames", ec);
  if (ec) return false;
  std::mt19937 rng(o.seed);
  std::ofstream camera(fs::path(dir) / "camera.yaml");
  camera << "width: " << o.width_px << "\nheight: " << o.height_px << "\nfx: " << 0.8 * o.width_px
         << "\nfy: " << 0.8 * o.width_px << "\ncx: " << o.width_px / 2.0
         << "\ncy: " << o.height_px / 2.0 << "\ndistortion: [0, 0, 0, 0, 0]\n";
  std::ofstream vo(fs::path(dir) / "vo.csv");
  vo << "# t tx ty tz qx qy qz qw segment\n";
  std::ofstream gnss;
  if (o.with_gnss) {
    gnss.open(fs::path(dir) / "gnss.csv");
    gnss.precision(12);
    gnss << "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n";
  }
  std::ofstream detections;
  if (o.with_detections) {
    detections.open(fs::path(dir) / "detections.csv");
    detections << "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n";
  }
  for (int i = 0; i < o.frames; ++i) {
    cv::Mat image(o.height_px, o.width_px, CV_8UC3);
    cv::randu(image, cv::Scalar::all(40), cv::Scalar::all(200));
    cv::GaussianBlur(image, image, cv::Size(5, 5), 1.5);
    cv::rectangle(image, cv::Rect(10 + 3 * i, 20, 40, 30), cv::Scalar(20, 20, 220), cv::FILLED);
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.jpg", i + 1);
    if (!cv::imwrite((fs::path(dir) / "frames" / name).string(), image)) return false;
    const double t = 100.0 + 0.5 * i;
    const Eigen::Vector3d enu = FixturePositionInEnu(i, o.frames);
    // VO = R_z(90 deg) * enu * 0.1: x_vo = -north, y_vo = east.
    vo << std::fixed << t << " " << -0.1 * enu.y() << " " << 0.1 * enu.x() << " "
       << 0.1 * enu.z() << " 0 0 0 1 0\n";
    if (o.with_gnss) {
      const GeodeticPoint g = LocalFrame(kFixtureOrigin).ToGeodetic(enu);
      gnss << t << "," << g.latitude_deg << "," << g.longitude_deg << "," << g.height_m
           << ",3,5\n";
    }
    if (o.with_detections && i % 2 == 0) {
      detections << t << ",7,car,10,20,50,50,0.9\n";
    }
  }
  return static_cast<bool>(vo) && (!o.with_gnss || static_cast<bool>(gnss));
}

}  // namespace geoloc::testing
