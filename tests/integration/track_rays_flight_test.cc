// Points the client asks for, geolocated by ray convergence end to end (issue 13 item 4): a
// walk past four surveyed floor markers (imported with `geoloc-map import-markers` into a real
// SQLite map without ortho tiles), rendered into 640x480 JPEGs, with a drifting monocular VO and
// GNSS biased by 1-1.5 m, carries the client's detection tracks of two known points (the
// flight's detections.csv: boxes around their projections, the centre jittered by 1.5 px and the
// size by 10 %); the real geoloc-client flies it against the real geoloc-server on 127.0.0.1.
// Each track's ObjectUpdate is scored against its truth: the error, and that sigma is honest
// (horizontal error <= 3 sigma_m).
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
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "common/geo/geodetic.h"
#include "engine/localization/markers/line_convergence.h"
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

int CountOccurrences(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(TrackRaysFlightTest, ClientTracksAreGeolocatedByRaysThroughTheFusedPoses) {
  const std::string dir = ::testing::TempDir() + "/track_rays_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  const std::string flight = dir + "/flight", map = dir + "/map.sqlite";
  std::filesystem::create_directories(flight + "/frames");
  const GeodeticPoint origin{47.3769, 8.5417, 450};
  const LocalFrame frame(origin);
  ASSERT_EQ(RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"})
                .exit_code,
            0);

  // Surveyed floor markers, 0.4 m, DICT_4X4_50 (as integration/marker_session_flight).
  struct Placed { int id; double east, north; };
  const std::vector<Placed> placed = {{7, 0.0, 6.0}, {11, 1.5, 8.0}, {3, -1.0, 13.0}, {5, 1.2, 16.0}};
  std::vector<SyntheticMarker> markers;
  std::ofstream csv(dir + "/markers.csv");
  csv << "dictionary,marker_id,size_m,lat,lon,h\n";
  for (const Placed& p : placed) {
    SyntheticMarker m;
    m.id = p.id;
    m.size_m = 0.4;
    m.world_from_marker = Rigid3d(Eigen::Quaterniond::Identity(), {p.east, p.north, 0});
    markers.push_back(m);
    const GeodeticPoint g = frame.ToGeodetic({p.east, p.north, 0});
    csv << "DICT_4X4_50," << p.id << ",0.4," << std::setprecision(12) << g.latitude_deg << ','
        << g.longitude_deg << ',' << g.height_m << '\n';
  }
  csv.close();
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-markers", map, dir + "/markers.csv"});
  ASSERT_EQ(imported.exit_code, 0) << imported.output;

  // The points the client tracks: the centres of a traffic cone (0.7 m tall) beside the path and
  // of a sign on a post across it; their boxes' sizes (m) for the pixel extent.
  struct Target { uint64_t track_id; const char* class_name; Eigen::Vector3d enu; double w, h; };
  const std::vector<Target> targets = {{101, "cone", {2.2, 9.0, 0.35}, 0.4, 0.7},
                                       {102, "sign", {-1.2, 12.5, 0.8}, 0.5, 0.5}};

  // The walk: north along x = 0.3 from y = -2 to y = 16, 3 m up, 40 deg down, 0.4 m a keyframe
  // every 0.5 s, 1 deg attitude wobble. VO: random walks of 0.4 % scale and 0.1 deg rotation per
  // keyframe plus 1 % translation noise, under a similarity (scale 0.5).
  const CameraModel camera = SyntheticCamera640(500);
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  std::mt19937_64 rng(17);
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
  std::ofstream detections(flight + "/detections.csv");
  vo << "# t tx ty tz qx qy qz qw\n" << std::setprecision(10);
  gnss << "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n"
       << std::setprecision(12);
  detections << "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n";
  Rigid3d drifted = enu_from_cam[0];
  double log_scale = 0;
  const Eigen::Vector3d gnss_bias(1.0, -0.8, 1.5);
  std::map<uint64_t, int> boxes_of;
  std::map<uint64_t, std::vector<std::pair<int, cv::Point2d>>> centres_of;  // keyframe, pixel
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
    // The tracked points' boxes: centred on the projection (+1.5 px), sized by the object's
    // extent at its depth (+-10 %), kept when wholly inside the image.
    for (const Target& target : targets) {
      const Eigen::Vector3d in_cam = enu_from_cam[k].Inverse() * target.enu;
      if (in_cam.z() < 0.5) continue;
      std::vector<cv::Point3d> object = {cv::Point3d(in_cam.x(), in_cam.y(), in_cam.z())};
      std::vector<cv::Point2d> image;
      cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), camera.K, camera.dist, image);
      const double cx = image[0].x + 1.5 * gauss(rng), cy = image[0].y + 1.5 * gauss(rng);
      const double half_w = 0.5 * target.w * camera.K(0, 0) / in_cam.z() * (1 + 0.1 * gauss(rng));
      const double half_h = 0.5 * target.h * camera.K(1, 1) / in_cam.z() * (1 + 0.1 * gauss(rng));
      if (cx - half_w < 0 || cy - half_h < 0 || cx + half_w > 639 || cy + half_h > 479) continue;
      detections << std::fixed << std::setprecision(3) << time << ',' << target.track_id << ','
                 << target.class_name << ',' << std::setprecision(2) << cx - half_w << ','
                 << cy - half_h << ',' << cx + half_w << ',' << cy + half_h << ",0.9\n";
      ++boxes_of[target.track_id];
      centres_of[target.track_id].push_back({k, cv::Point2d(cx, cy)});
    }
    MarkerRenderOptions render;
    render.seed = 2000 + k;
    const cv::Mat frame_image = RenderMarkers(MakeTexturedBackground({640, 480}, 70 + k), camera,
                                              enu_from_cam[k].Inverse(), markers, dictionary, render);
    char name[32];
    std::snprintf(name, sizeof(name), "/frames/%06d.jpg", k + 1);
    ASSERT_TRUE(cv::imwrite(flight + name, frame_image, {cv::IMWRITE_JPEG_QUALITY, 92}));
  }
  vo.close();
  gnss.close();
  detections.close();
  std::ofstream yaml(flight + "/camera.yaml");
  yaml << "width: 640\nheight: 480\nfx: " << camera.K(0, 0) << "\nfy: " << camera.K(1, 1)
       << "\ncx: " << camera.K(0, 2) << "\ncy: " << camera.K(1, 2) << "\n";
  yaml.close();
  for (const Target& target : targets) {
    ASSERT_GE(boxes_of[target.track_id], 10) << target.class_name << " should be in view for a while";
  }

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  const std::string results = dir + "/results";
  auto fly = RunCommand({BinaryPath("geoloc-client"), "fly", flight, "--server", server.address(),
                         "--out", results, "--timeout-s", "120"});
  ASSERT_EQ(fly.exit_code, 0) << fly.output << "\n" << server.log();
  EXPECT_EQ(server.Stop(), 0);
  const std::string log = server.log();

  // References: the same boxes' rays through the true poses (the floor set by the pixel noise)
  // and through the poses the server answered (poses_live.csv), by the same convergence.
  const auto live = ReadCsvRows(results + "/poses_live.csv");
  ASSERT_EQ(live.size(), static_cast<size_t>(n));
  auto converge = [&](uint64_t id, bool truth) {
    std::vector<Ray> rays;
    for (const auto& [k, px] : centres_of[id]) {
      Rigid3d pose = enu_from_cam[k];
      if (!truth) {
        const auto& row = live[k];
        if (row.at("status") == "NOT_INITIALIZED") continue;
        pose.translation = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                        std::stod(row.at("longitude_deg")), std::stod(row.at("height_m"))});
        pose.rotation = Eigen::Quaterniond(std::stod(row.at("qw")), std::stod(row.at("qx")),
                                           std::stod(row.at("qy")), std::stod(row.at("qz")))
                            .normalized();
      }
      const Eigen::Vector3d in_cam((px.x - camera.K(0, 2)) / camera.K(0, 0),
                                   (px.y - camera.K(1, 2)) / camera.K(1, 1), 1);
      rays.push_back({pose.translation, pose.rotation * in_cam});
    }
    LineConvergenceOptions o;
    o.min_baseline_angle_deg = 3;
    return ConvergeRays(rays, o);
  };
  for (const Target& t : targets) {
    for (const bool truth : {true, false}) {
      auto c = converge(t.track_id, truth);
      ASSERT_TRUE(c.ok()) << c.status();
      std::printf("reference %s through the %s poses: error %.4f m horizontal, %.4f m vertical, "
                  "%d of %zu rays inliers\n", t.class_name, truth ? "true" : "answered",
                  (c->point - t.enu).head<2>().norm(), c->point.z() - t.enu.z(), c->inlier_count,
                  c->inliers.size());
    }
    double sum2 = 0;
    for (const auto& [k, px] : centres_of[t.track_id]) {
      const auto& row = live[k];
      const Eigen::Vector3d p = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                             std::stod(row.at("longitude_deg")), std::stod(row.at("height_m"))});
      sum2 += (p - enu_from_cam[k].translation).squaredNorm();
    }
    std::printf("reference %s: answered camera position error RMS %.3f m over its %zu keyframes\n",
                t.class_name, std::sqrt(sum2 / centres_of[t.track_id].size()),
                centres_of[t.track_id].size());
  }

  // The server's answers, as it logged them.
  for (size_t at = log.find("geolocated by rays"); at != std::string::npos;
       at = log.find("geolocated by rays", at + 1)) {
    const size_t begin = log.rfind("seq ", at), end = log.find('\n', at);
    std::printf("server: %s\n", log.substr(begin, end - begin).c_str());
  }
  std::set<uint64_t> found;
  for (const auto& row : ReadCsvRows(results + "/objects.csv")) {
    const uint64_t id = std::stoull(row.at("track_id"));
    const Target* target = nullptr;
    for (const Target& t : targets) {
      if (t.track_id == id) target = &t;
    }
    ASSERT_NE(target, nullptr) << "unexpected object " << id;
    found.insert(id);
    EXPECT_EQ(row.at("class_name"), target->class_name);
    const Eigen::Vector3d est = frame.ToEnu({std::stod(row.at("latitude_deg")),
                                             std::stod(row.at("longitude_deg")),
                                             std::stod(row.at("height_m"))});
    const Eigen::Vector3d err = est - target->enu;
    const double horizontal = err.head<2>().norm();
    const double sigma = std::stod(row.at("sigma_m"));
    const int answers = CountOccurrences(
        log, absl::StrCat("track ", id, " (", target->class_name, ") geolocated by rays"));
    std::printf("measured %s (track %llu): error %.4f m horizontal, %.4f m vertical (%.4f m 3-D), "
                "sigma_m %.4f m (error / sigma %.2f), %s of %d keyframes, %d ObjectUpdates\n",
                target->class_name, static_cast<unsigned long long>(id), horizontal, err.z(),
                err.norm(), sigma, horizontal / sigma, row.at("observation_count").c_str(),
                boxes_of[id], answers);
    RecordProperty(absl::StrCat(target->class_name, "_error_m"), std::to_string(horizontal));
    RecordProperty(absl::StrCat(target->class_name, "_sigma_m"), std::to_string(sigma));
    EXPECT_GT(sigma, 0);
    EXPECT_LE(horizontal, 3 * sigma) << "sigma should be honest";
    EXPECT_LE(horizontal, 0.15);
    EXPECT_LE(std::abs(err.z()), 0.15);
    // The answer the client holds last: at least half the sightings (objects.rays.
    // update_keyframe_ratio 2), not necessarily all (answered again only when it moved beyond
    // its sigma, tightened by a fifth or doubled its keyframes).
    EXPECT_GE(2 * std::stoi(row.at("observation_count")), boxes_of[id] - 1);
    EXPECT_LE(std::stoi(row.at("observation_count")), boxes_of[id]);
    // Answered when new, moved or tightened: a few times, not once per keyframe.
    EXPECT_GE(answers, 1);
    EXPECT_LE(answers, boxes_of[id] / 2);
  }
  EXPECT_EQ(found.size(), targets.size()) << "every track should come back as an object\n" << log;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace geoloc::testing
