// Markers over a whole session, end to end (issue 13 items 4 and 5): a short walk past four
// surveyed floor markers (imported with `geoloc-map import-markers` into a real SQLite map) and
// one marker that is not in the map, rendered into 640x480 JPEGs, with a drifting monocular VO
// (random-walk scale and rotation under an unknown similarity) and noisy GNSS, written as a
// flight directory; the real geoloc-client flies it against the real geoloc-server on
// 127.0.0.1. Scored against the truth: the fused trajectory where two or more surveyed markers
// are in view (goal 0.3 m), and the unknown marker's ObjectUpdate against its covariance.
//
// Why not a `geoloc-sim flight --profile markers` flight: that profile flies at 8 m AGL looking
// straight down (a 10 m x 7.5 m footprint) over the world's markers, which are 13.7 m or more
// apart, so no keyframe ever has two surveyed markers in view.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <random>
#include <set>

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/geo/geodetic.h"
#include "engine/localization/markers/marker_scene_test_util.h"
#include "tests/integration/csv_rows.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

constexpr double kDeg = M_PI / 180;

Eigen::Quaterniond SmallRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

TEST(MarkerSessionFlightTest, SurveyedMarkersFixTheTrajectoryAndAnUnknownOneIsGeolocated) {
  const std::string dir = ::testing::TempDir() + "/marker_session_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  const std::string flight = dir + "/flight", map = dir + "/map.sqlite";
  std::filesystem::create_directories(flight + "/frames");
  const GeodeticPoint origin{47.3769, 8.5417, 450};
  const LocalFrame frame(origin);
  ASSERT_EQ(RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"})
                .exit_code,
            0);

  // Floor markers (x east, y north, z up: the CSV default orientation), 0.4 m, DICT_4X4_50.
  constexpr int kUnknownId = 20;
  struct Placed { int id; double east, north; bool surveyed; };
  const std::vector<Placed> placed = {{7, 0.0, 6.0, true},   {11, 1.5, 8.0, true},
                                      {3, -1.0, 13.0, true}, {5, 1.2, 16.0, true},
                                      {kUnknownId, 0.8, 10.5, false}};
  std::vector<SyntheticMarker> markers;
  std::set<int> surveyed;
  std::ofstream csv(dir + "/markers.csv");
  csv << "dictionary,marker_id,size_m,lat,lon,h\n";
  for (const Placed& p : placed) {
    SyntheticMarker m;
    m.id = p.id;
    m.size_m = 0.4;
    m.world_from_marker = Rigid3d(Eigen::Quaterniond::Identity(), {p.east, p.north, 0});
    markers.push_back(m);
    if (!p.surveyed) continue;
    surveyed.insert(p.id);
    const GeodeticPoint g = frame.ToGeodetic({p.east, p.north, 0});
    csv << "DICT_4X4_50," << p.id << ",0.4," << std::setprecision(12) << g.latitude_deg << ','
        << g.longitude_deg << ',' << g.height_m << '\n';
  }
  csv.close();
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-markers", map, dir + "/markers.csv"});
  ASSERT_EQ(imported.exit_code, 0) << imported.output;

  // The walk: north along x = 0.3 from y = -2 to y = 16, 3 m up, 40 deg down, 0.4 m a keyframe
  // every 0.5 s, with a 1 deg attitude wobble. VO: random walks of 0.4 % scale and 0.1 deg
  // rotation per keyframe plus 1 % translation noise, under a similarity (scale 0.5).
  const CameraModel camera = SyntheticCamera640(500);
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  std::mt19937_64 rng(13);
  std::normal_distribution<double> gauss(0, 1);
  const double pitch = 40 * kDeg;
  Eigen::Matrix3d level;
  const Eigen::Vector3d z(0, std::cos(pitch), -std::sin(pitch)), x(1, 0, 0);
  level << x, z.cross(x), z;
  std::vector<Rigid3d> enu_from_cam;
  for (double north = -2; north <= 16.01; north += 0.4) {
    const Eigen::Vector3d wobble(gauss(rng), gauss(rng), gauss(rng));
    enu_from_cam.emplace_back((SmallRotation(wobble * kDeg) * Eigen::Quaterniond(level)).normalized(),
                              Eigen::Vector3d(0.3, north, 3.0 + 0.03 * gauss(rng)));
  }
  const int n = static_cast<int>(enu_from_cam.size());
  const double vo_scale = 0.5;
  const Eigen::Quaterniond vo_rotation = SmallRotation(Eigen::Vector3d(0.4, -0.2, 1.1));
  const Eigen::Vector3d vo_offset(3, -1, 2);
  std::ofstream vo(flight + "/vo.csv");
  std::ofstream gnss(flight + "/gnss.csv");
  vo << "# t tx ty tz qx qy qz qw\n" << std::setprecision(10);
  gnss << "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
       << std::setprecision(12);
  Rigid3d drifted = enu_from_cam[0];
  double log_scale = 0;
  const Eigen::Vector3d gnss_bias(1.0, -0.8, 1.5);
  std::vector<std::vector<int>> drawn(n);
  for (int k = 0; k < n; ++k) {
    if (k > 0) {
      const Rigid3d step = enu_from_cam[k - 1].Inverse() * enu_from_cam[k];
      log_scale += 0.004 * gauss(rng);
      Rigid3d noisy = step;
      noisy.translation = std::exp(log_scale) * step.translation +
                          0.01 * step.translation.norm() *
                              Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      noisy.rotation = (step.rotation * SmallRotation(0.1 * kDeg * Eigen::Vector3d(
                                                          gauss(rng), gauss(rng), gauss(rng))))
                           .normalized();
      drifted = drifted * noisy;
    }
    const Eigen::Quaterniond q = (vo_rotation * drifted.rotation).normalized();
    const Eigen::Vector3d t = vo_scale * (vo_rotation * drifted.translation) + vo_offset;
    const double time = 0.5 * k;
    vo << std::fixed << std::setprecision(3) << time << std::setprecision(8) << ' ' << t.x()
       << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' '
       << q.w() << '\n';
    const GeodeticPoint g = frame.ToGeodetic(
        enu_from_cam[k].translation + gnss_bias +
        Eigen::Vector3d(0.5 * gauss(rng), 0.5 * gauss(rng), 1.0 * gauss(rng)));
    gnss << std::fixed << std::setprecision(3) << time << std::setprecision(9) << ','
         << g.latitude_deg << ',' << g.longitude_deg << ',' << std::setprecision(3)
         << g.height_m << ",1.5,3.0\n";
    MarkerRenderOptions render;
    render.seed = 1000 + k;
    const cv::Mat image = RenderMarkers(MakeTexturedBackground({640, 480}, 50 + k), camera,
                                        enu_from_cam[k].Inverse(), markers, dictionary, render,
                                        &drawn[k]);
    char name[32];
    std::snprintf(name, sizeof(name), "/frames/%06d.jpg", k + 1);
    ASSERT_TRUE(cv::imwrite(flight + name, image, {cv::IMWRITE_JPEG_QUALITY, 92}));
  }
  vo.close();
  gnss.close();
  std::ofstream yaml(flight + "/camera.yaml");
  yaml << "width: 640\nheight: 480\nfx: " << camera.K(0, 0) << "\nfy: " << camera.K(1, 1)
       << "\ncx: " << camera.K(0, 2) << "\ncy: " << camera.K(1, 2) << "\n";
  yaml.close();

  // Twice: the default server (unknown markers from rays: their size is unknown) and one told
  // the printed size of markers not in the map (PnP depth too).
  for (const bool sized : {false, true}) {
    SCOPED_TRACE(sized ? "unknown markers sized 0.4 m" : "unknown markers from rays");
    const std::string results = dir + (sized ? "/results_sized" : "/results");
    ServerProcess server;
    std::vector<std::string> args;
    if (sized) args = {"--marker-unknown-size-m", "0.4"};
    ASSERT_TRUE(server.Start(map, args)) << server.log();
    auto fly = RunCommand({BinaryPath("geoloc-client"), "fly", flight, "--server", server.address(),
                           "--out", results, "--timeout-s", "120"});
    ASSERT_EQ(fly.exit_code, 0) << fly.output << "\n" << server.log();
    EXPECT_EQ(server.Stop(), 0);

    // The trajectory where >= 2 surveyed markers are in view (drawn fully inside the image).
    for (const char* which : {"poses_live.csv", "poses.csv"}) {
      const auto rows = ReadCsvRows(results + "/" + which);
      ASSERT_EQ(rows.size(), static_cast<size_t>(n)) << which;
      int two_in_view = 0, localized = 0;
      double sum2 = 0, worst = 0;
      for (int k = 0; k < n; ++k) {
        int seen = 0;
        for (int id : drawn[k]) seen += surveyed.count(id);
        if (seen < 2) continue;
        ++two_in_view;
        const auto& row = rows[k];
        if (row.at("status") != "LOCALIZED") continue;
        ++localized;
        const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                                 std::stod(row.at("longitude_deg")),
                                                 std::stod(row.at("height_m"))});
        const double e = (est - enu_from_cam[k].translation).norm();
        sum2 += e * e;
        worst = std::max(worst, e);
      }
      ASSERT_GT(two_in_view, 10) << "the walk should see two surveyed markers most of the time";
      std::printf("measured %s%s: %d of %d keyframes with >= 2 surveyed markers in view LOCALIZED, "
                  "position error RMSE %.3f m, max %.3f m (goal 0.3 m)\n", sized ? "sized " : "",
                  which, localized,
                  two_in_view, std::sqrt(sum2 / std::max(1, localized)), worst);
      RecordProperty(std::string(sized ? "sized_" : "") + which + "_max_error_m",
                     std::to_string(worst));
      EXPECT_GE(localized, two_in_view - 3) << which;
      EXPECT_LE(worst, 0.3) << which;
    }

    // The unknown marker: one object, its class naming the marker, within 3 sigma of the truth
    // horizontally (sigma_m is the horizontal 1-sigma) and within 0.1 m.
    int found = 0;
    for (const auto& row : ReadCsvRows(results + "/objects.csv")) {
      if (row.at("class_name").rfind("marker:", 0) != 0) continue;
      ++found;
      EXPECT_EQ(row.at("class_name"), "marker:DICT_4X4_50:" + std::to_string(kUnknownId));
      const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                               std::stod(row.at("longitude_deg")),
                                               std::stod(row.at("height_m"))});
      const Eigen::Vector3d truth(0.8, 10.5, 0);
      const double horizontal = (est - truth).head<2>().norm();
      const double sigma = std::stod(row.at("sigma_m"));
      std::printf("measured %sunknown marker at (%.4f, %.4f, %.4f) m ENU: horizontal error %.4f m, "
                  "vertical %.4f m, sigma %.3f m, %s keyframes\n", sized ? "sized " : "", est.x(),
                  est.y(), est.z(),
                  horizontal, est.z() - truth.z(), sigma, row.at("observation_count").c_str());
      RecordProperty(sized ? "sized_unknown_marker_error_m" : "unknown_marker_error_m",
                     std::to_string(horizontal));
      EXPECT_GT(sigma, 0);
      EXPECT_LE(horizontal, 3 * sigma);
      EXPECT_LE(horizontal, 0.1);
      EXPECT_LE(std::abs(est.z() - truth.z()), 0.1);
    }
    EXPECT_EQ(found, 1) << "the marker not in the map should come back as one object\n"
                        << server.log();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace geoloc::testing
