// geoloc-landmark-eval: scores LandmarkEngine on a geoloc-sim flight (profile `landmarks`, or any
// nadir one) against its ground truth, without the server (issue 12, seed 003 experiment (b)).
// The map gets the world's landmark templates (cut from the summer reference ortho; the flight
// is autumn / another sensor) except the ones named by --decoys, which stay in the world as
// look-alikes that are not in the map. Per keyframe: a position prior (truth + Gaussian error),
// the attitude with 1 deg of tilt noise and an unknown heading, LandmarkEngine::Localize.
//   geoloc-landmark-eval --world WDIR --flight FDIR [--decoys roundabout_3,...]
//     [--prior-sigma-m 10] [--seed 1] [--frames N] [--csv OUT.csv] [--global]
// Reports: false positives (a fix more than --fp-error-m from the truth, or naming a landmark
// whose centre is not in the image) over the km flown with no map landmark fully in view;
// recall over the keyframes with a map landmark fully in view (its whole disc inside the image);
// the camera position error of each correct fix (seed 003 table 2); the engine's latency.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/cli.h"
#include "tests/bench/flight_files.h"
#include "db/importers/landmark_importer.h"
#include "db/sqlite_database.h"
#include "engine/localization/landmarks/landmark_engine.h"

namespace geoloc {
namespace {

using bench::D;
using bench::Percentile;
using bench::ReadCamera;
using bench::ReadCsv;
using bench::Rows;

struct WorldLandmark {
  int64_t map_id = 0;  // 0: a decoy (not in the map)
  std::string name, kind;
  Eigen::Vector3d centre_enu;
  double radius_m = 0;
};

// Image points of `points` (ENU) seen from `enu_from_cam`; false when any is behind the camera.
bool Project(const CameraModel& camera, const Rigid3d& enu_from_cam,
             const std::vector<Eigen::Vector3d>& points, std::vector<cv::Point2d>* px) {
  std::vector<cv::Point3d> cam;
  const Eigen::Matrix3d r = enu_from_cam.rotation.toRotationMatrix().transpose();
  for (const Eigen::Vector3d& p : points) {
    const Eigen::Vector3d c = r * (p - enu_from_cam.translation);
    if (c.z() <= 0.1) return false;
    cam.emplace_back(c.x(), c.y(), c.z());
  }
  cv::projectPoints(cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(camera.K),
                    camera.dist, *px);
  return true;
}

bool Inside(const CameraModel& camera, const cv::Point2d& p) {
  return p.x >= 0 && p.y >= 0 && p.x <= camera.width - 1 && p.y <= camera.height - 1;
}

// The landmark's whole disc (16 rim points at its centre height) inside the image.
bool FullyInView(const CameraModel& camera, const Rigid3d& pose, const WorldLandmark& l) {
  std::vector<Eigen::Vector3d> rim;
  for (int k = 0; k < 16; ++k) {
    const double a = k * M_PI / 8;
    rim.push_back(l.centre_enu + l.radius_m * Eigen::Vector3d(std::cos(a), std::sin(a), 0));
  }
  std::vector<cv::Point2d> px;
  if (!Project(camera, pose, rim, &px)) return false;
  return std::all_of(px.begin(), px.end(), [&](const cv::Point2d& p) { return Inside(camera, p); });
}

bool CentreInView(const CameraModel& camera, const Rigid3d& pose, const WorldLandmark& l) {
  std::vector<cv::Point2d> px;
  return Project(camera, pose, {l.centre_enu}, &px) && Inside(camera, px[0]);
}

int Main(int argc, char** argv) {
  constexpr char kProgram[] = "geoloc-landmark-eval";
  CLI::App app{"Scores LandmarkEngine on a geoloc-sim flight against its ground truth.", kProgram};
  std::string world_dir, flight_dir, decoys = "", csv_path;
  double prior_sigma = 10, fp_error = 10;
  int seed = 1, max_frames = 1 << 30;
  bool global = false, verbose = false;
  app.add_option("--world", world_dir, "geoloc-sim world directory WDIR")->required();
  app.add_option("--flight", flight_dir, "geoloc-sim flight directory FDIR")->required();
  app.add_option("--decoys", decoys,
                 "Comma-separated landmark names left out of the map (look-alike decoys)");
  app.add_option("--prior-sigma-m", prior_sigma, "Horizontal prior error, 1 sigma (default 10)")
      ->check(CLI::PositiveNumber);
  app.add_option("--fp-error-m", fp_error, "A fix farther than this from the truth is false")
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "Seed of the prior errors")->check(CLI::NonNegativeNumber);
  app.add_option("--frames", max_frames, "Keyframes to score (default all)")
      ->check(CLI::PositiveNumber);
  app.add_option("--csv", csv_path, "Per-keyframe rows to this CSV file");
  app.add_flag("--global", global, "No position prior: every template is a candidate");
  app.add_flag("--verbose", verbose, "Print every keyframe with a landmark or a fix");
  cli::AddVersionFlags(app);
  if (std::optional<int> code =
          cli::Parse(app, std::vector<std::string>(argv + 1, argv + argc), std::cout, std::cerr)) {
    return *code;
  }
  std::ifstream wj(world_dir + "/world.json");
  if (!wj) return cli::Fail(std::cerr, kProgram, "cannot read " + world_dir + "/world.json");
  nlohmann::json world;
  try {
    world = nlohmann::json::parse(wj);
  } catch (const std::exception& e) {
    return cli::Fail(std::cerr, kProgram, std::string("world.json: ") + e.what());
  }
  const GeodeticPoint origin{world["origin"]["latitude_deg"].get<double>(),
                             world["origin"]["longitude_deg"].get<double>(),
                             world["origin"]["height_m"].get<double>()};
  const LocalFrame frame(origin);
  CameraModel camera;
  if (!ReadCamera(flight_dir + "/camera.yaml", &camera)) {
    return cli::Fail(std::cerr, kProgram, "cannot read " + flight_dir + "/camera.yaml");
  }
  auto db = SqliteDatabase::Open(":memory:", {});
  if (!db.ok()) return cli::Fail(std::cerr, kProgram, db.status());
  MapMeta meta;
  meta.origin_latitude_deg = origin.latitude_deg;
  meta.origin_longitude_deg = origin.longitude_deg;
  meta.origin_height_m = origin.height_m;
  meta.crs = absl::StrFormat("EPSG:%d", world["epsg"].get<int>());
  if (absl::Status s = (*db)->InitMap(meta); !s.ok()) return cli::Fail(std::cerr, kProgram, s);

  // Templates + GCPs (landmarks_gcp.csv: landmark,u_px,v_px,latitude_deg,longitude_deg,height_m).
  std::map<std::string, std::vector<GroundControlPoint>> gcps;
  for (const auto& r : ReadCsv(world_dir + "/landmarks_gcp.csv")) {
    if (r.size() < 6) continue;
    GroundControlPoint g;
    g.u_px = D(r[1]), g.v_px = D(r[2]);
    g.latitude_deg = D(r[3]), g.longitude_deg = D(r[4]), g.height_m = D(r[5]);
    gcps[r[0]].push_back(g);
  }
  const std::vector<std::string> decoy_list = absl::StrSplit(decoys, ',', absl::SkipEmpty());
  const std::set<std::string> decoy_names(decoy_list.begin(), decoy_list.end());
  std::vector<WorldLandmark> landmarks;
  for (const auto& l : world["landmarks"]) {
    WorldLandmark w;
    w.name = l["name"].get<std::string>();
    w.kind = l["kind"].get<std::string>();
    w.radius_m = l["radius_m"].get<double>();
    const auto& e = l["center"]["enu"];
    w.centre_enu = Eigen::Vector3d(e[0].get<double>(), e[1].get<double>(), e[2].get<double>());
    if (!decoy_names.count(w.name)) {
      const cv::Mat image = cv::imread(world_dir + "/" + l["template"].get<std::string>());
      if (image.empty()) return cli::Fail(std::cerr, kProgram, "cannot read template " + w.name);
      auto report = ImportLandmark(db->get(), frame, image, cv::Mat(), gcps[w.name], w.name,
                                   LandmarkImportOptions());
      if (!report.ok()) return cli::Fail(std::cerr, kProgram, report.status());
      w.map_id = report->landmark_id;
    }
    std::printf("landmark %-14s %-10s r %.1f m  %s\n", w.name.c_str(), w.kind.c_str(), w.radius_m,
                w.map_id ? "in the map" : "decoy (not in the map)");
    landmarks.push_back(w);
  }
  for (const std::string& d : decoy_names) {
    if (std::none_of(landmarks.begin(), landmarks.end(),
                     [&](const WorldLandmark& l) { return l.name == d; })) {
      return cli::Fail(std::cerr, kProgram, "--decoys: no landmark named " + d);
    }
  }
  LandmarkEngine engine(db->get(), LandmarkEngineOptions());

  std::mt19937 rng(static_cast<uint32_t>(seed));
  std::normal_distribution<double> normal(0, 1);
  std::ofstream csv;
  if (!csv_path.empty()) {
    csv.open(csv_path);
    csv << "seq,in_view,decoy_in_view,fix,landmark,correct,error_m,up_error_m,sigma_e_m,ms\n";
  }
  int frames = 0, in_view_frames = 0, recalled = 0, fp = 0, decoy_frames = 0;
  int fixes_wrong_in_view = 0;
  double km_free = 0, km_total = 0;
  std::vector<double> errors, up_errors, sigmas, latencies;
  std::map<std::string, int> reasons;
  Eigen::Vector3d previous = Eigen::Vector3d::Constant(NAN);
  for (const auto& row : ReadCsv(flight_dir + "/groundtruth.csv")) {
    if (frames >= max_frames || row.size() < 12) break;
    const int seq = static_cast<int>(D(row[1]));
    const Eigen::Vector3d truth = frame.ToEnu({D(row[2]), D(row[3]), D(row[4])});
    const Eigen::Quaterniond q(D(row[8]), D(row[9]), D(row[10]), D(row[11]));
    const Rigid3d pose(q.normalized(), truth);
    const double step_km = std::isfinite(previous.x()) ? (truth - previous).head<2>().norm() / 1000 : 0;
    previous = truth;
    const cv::Mat grey =
        cv::imread(absl::StrFormat("%s/frames/%06d.jpg", flight_dir, seq), cv::IMREAD_GRAYSCALE);
    if (grey.empty()) return cli::Fail(std::cerr, kProgram, absl::StrFormat("frame %d", seq));
    ++frames;
    km_total += step_km;
    const WorldLandmark* in_view = nullptr;
    bool decoy_in_view = false;
    for (const WorldLandmark& l : landmarks) {
      if (!FullyInView(camera, pose, l)) continue;
      if (l.map_id) in_view = &l;
      else decoy_in_view = true;
    }
    if (in_view) ++in_view_frames;
    else km_free += step_km;
    if (decoy_in_view && !in_view) ++decoy_frames;

    engine::KeyframeInput input;
    input.image = std::make_shared<engine::KeyframeImage>(grey);
    input.camera = camera;
    if (!global) {
      engine::PositionPrior prior;
      prior.position_in_enu =
          truth + Eigen::Vector3d(prior_sigma * normal(rng), prior_sigma * normal(rng), 0);
      prior.horizontal_sigma_m = prior_sigma;
      prior.height_known = true;
      prior.vertical_sigma_m = 2;
      input.position = prior;
    }
    engine::CameraAttitudePrior attitude;
    const double deg = M_PI / 180;
    attitude.enu_from_cam =
        q.normalized() * Eigen::Quaterniond(Eigen::AngleAxisd(deg * normal(rng), Eigen::Vector3d::UnitX()) *
                                            Eigen::AngleAxisd(deg * normal(rng), Eigen::Vector3d::UnitY()));
    attitude.tilt_sigma_deg = 1;
    attitude.yaw_sigma_deg = 180;
    input.attitude = attitude;
    auto result = engine.Localize(input);
    if (!result.ok()) return cli::Fail(std::cerr, kProgram, result.status());
    latencies.push_back(result->elapsed_ms);
    bool fix = !result->fixes.empty(), correct = false;
    double error = NAN, up_error = NAN, sigma = NAN;
    std::string name;
    if (fix) {
      const engine::FixCandidate& f = result->fixes.front();
      for (const WorldLandmark& l : landmarks) {
        if (l.map_id == f.reference_id) name = l.name;
      }
      const WorldLandmark* named = nullptr;
      for (const WorldLandmark& l : landmarks) {
        if (l.map_id == f.reference_id) named = &l;
      }
      error = (f.enu_from_cam.translation - truth).head<2>().norm();
      up_error = f.enu_from_cam.translation.z() - truth.z();
      sigma = std::sqrt(f.covariance(0, 0));
      correct = named != nullptr && CentreInView(camera, pose, *named) && error <= fp_error;
      if (!correct) ++fp;
      if (correct && in_view && named == in_view) ++recalled;
      if (!correct && in_view) ++fixes_wrong_in_view;
      if (correct) {
        errors.push_back(error);
        up_errors.push_back(std::abs(up_error));
        sigmas.push_back(sigma);
      }
    } else if (in_view) {
      ++reasons[result->reason.substr(0, 60)];
    }
    if (verbose && (fix || in_view || decoy_in_view)) {
      std::printf("frame %4d in view %-14s decoy %d fix %d %-14s err %6.2f m up %6.2f sigma %5.2f  %s\n",
                  seq, in_view ? in_view->name.c_str() : "-", decoy_in_view, fix, name.c_str(),
                  error, up_error, sigma,
                  fix ? result->fixes.front().summary.c_str() : result->reason.c_str());
    }
    if (csv.is_open()) {
      csv << absl::StrFormat("%d,%s,%d,%d,%s,%d,%.3f,%.3f,%.3f,%.1f\n", seq,
                             in_view ? in_view->name : "", decoy_in_view, fix, name, correct,
                             error, up_error, sigma, result->elapsed_ms);
    }
  }
  std::printf("\n%d keyframes, %.2f km flown; %.2f km with no map landmark fully in view "
              "(%d keyframes over a decoy only)\n",
              frames, km_total, km_free, decoy_frames);
  std::printf("false positives: %d (fixes farther than %.0f m from the truth or naming a landmark "
              "not in the image)\n", fp, fp_error);
  std::printf("recall with a map landmark fully in view: %d / %d = %.1f %%\n", recalled,
              in_view_frames, in_view_frames ? 100.0 * recalled / in_view_frames : NAN);
  for (const auto& [reason, n] : reasons) std::printf("  missed %3d x %s\n", n, reason.c_str());
  std::printf("camera position error per correct fix (horizontal, %zu fixes): median %.2f m, "
              "p90 %.2f m, max %.2f m; |up| median %.2f m; claimed sigma_e median %.2f m\n",
              errors.size(), Percentile(errors, 0.5), Percentile(errors, 0.9),
              Percentile(errors, 1.0), Percentile(up_errors, 0.5), Percentile(sigmas, 0.5));
  std::printf("LandmarkEngine::Localize latency: median %.1f ms, p90 %.1f ms\n",
              Percentile(latencies, 0.5), Percentile(latencies, 0.9));
  return 0;
}

}  // namespace
}  // namespace geoloc

int main(int argc, char** argv) { return geoloc::Main(argc, argv); }
