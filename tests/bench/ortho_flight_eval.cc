// geoloc-ortho-eval: scores OrthoRegistrar and object geolocation on a geoloc-sim flight against
// its ground truth, without the server: per keyframe a prior (GNSS fix, or the true position
// plus a uniform error of up to +-E m per axis as in seed 001's faulty-GNSS experiment), the
// registration, its pose error; per static vehicle the OML estimate (through the registration)
// and the ODL baseline (GNSS position + attitude prior ray cast onto the DEM) vs the truth.
//   geoloc-ortho-eval --map MAP.sqlite --flight FDIR [--prior gnss|truth] [--prior-error-m E]
//     [--frames N] [--detector SIFT|AKAZE|ORB] [--model homography|affine] [--filter-vehicles]
//     [--no-altitude] [--no-attitude] [--seed S] [--csv OUT.csv]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/cli.h"
#include "tests/bench/flight_files.h"
#include "engine/localization/object_geolocator.h"
#include "engine/localization/ortho_registrar.h"
#include "engine/localization/terrain.h"
#include "db/sqlite_database.h"

namespace geoloc {
namespace {

using bench::D;
using bench::Percentile;
using bench::ReadCamera;
using bench::ReadCsv;
using bench::Rows;

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

int Main(int argc, char** argv) {
  constexpr char kProgram[] = "geoloc-ortho-eval";
  CLI::App app{"Scores OrthoRegistrar and object geolocation on a geoloc-sim flight against its "
               "ground truth, without the server.",
               kProgram};
  // Every value lands in `flags` (name -> text) for the code below; CLI11 checks the syntax.
  std::map<std::string, std::string> flags;
  std::vector<std::pair<std::string, CLI::Option*>> given;
  std::map<std::string, std::string> texts;
  auto value = [&](const std::string& name, const std::string& help) {
    CLI::Option* option = app.add_option(name, texts[name], help);
    given.emplace_back(name, option);
    return option;
  };
  std::map<std::string, bool> switches;
  auto flag = [&](const std::string& name, const std::string& help) {
    given.emplace_back(name, app.add_flag(name, switches[name], help));
  };
  value("--map", "Map file with the world's ortho (and DEM) imported")->required();
  value("--flight", "geoloc-sim flight directory FDIR")->required();
  value("--prior", "Prior: the GNSS fix, or the truth plus a uniform error")
      ->check(CLI::IsMember({"gnss", "truth"}));
  value("--prior-error-m", "Uniform prior error bound per axis, metres (--prior truth)")
      ->check(CLI::NonNegativeNumber);
  value("--frames", "Keyframes to score (default all)")->check(CLI::PositiveNumber);
  value("--detector", "Keyframe detector")->check(CLI::IsMember({"SIFT", "AKAZE", "ORB"}));
  value("--model", "Image-to-ortho model")->check(CLI::IsMember({"homography", "affine"}));
  flag("--filter-vehicles", "Drop keypoints inside detection boxes");
  flag("--no-altitude", "Give the registrar no altitude");
  flag("--no-attitude", "Give the registrar no attitude prior");
  value("--seed", "Seed of the prior errors")->check(CLI::NonNegativeNumber);
  value("--csv", "Per-keyframe rows to this CSV file");
  value("--gsd-ratio", "OrthoRegistrarOptions.matching_gsd_ratio")->check(CLI::PositiveNumber);
  value("--lowe-ratio", "OrthoRegistrarOptions.matching.ratio")->check(CLI::PositiveNumber);
  value("--min-inliers", "OrthoRegistrarOptions.min_inliers")->check(CLI::NonNegativeNumber);
  value("--max-features", "OrthoRegistrarOptions.features.max_features")
      ->check(CLI::NonNegativeNumber);
  value("--ransac-px", "OrthoRegistrarOptions.ransac_threshold_px")->check(CLI::PositiveNumber);
  value("--min-edge", "OrthoRegistrarOptions.min_edge_correlation")->check(CLI::Number);
  value("--tilts", "OrthoRegistrarOptions.features.affine_tilts")->check(CLI::NonNegativeNumber);
  flag("--no-refine", "OrthoRegistrarOptions.refine_points = false (no sub-pixel refinement)");
  value("--raised-surface-sigmas", "OrthoRegistrarOptions.raised_surface_sigmas (0 = off)")
      ->check(CLI::NonNegativeNumber);
  value("--clahe", "OrthoRegistrarOptions.features.clahe_clip_limit (0 = off)")
      ->check(CLI::NonNegativeNumber);
  flag("--no-mutual", "No mutual nearest-neighbour check");
  value("--max-upsample", "OrthoRegistrarOptions.max_ortho_upsample (1 = never)")
      ->check(CLI::PositiveNumber);
  value("--min-view-px", "OrthoRegistrarOptions.min_view_px")->check(CLI::PositiveNumber);
  value("--max-log-nfa", "OrthoRegistrarOptions.max_log_nfa")->check(CLI::Number);
  value("--gsd-sigma-fraction", "OrthoRegistrarOptions.ortho_gsd_sigma_fraction")
      ->check(CLI::NonNegativeNumber);
  value("--yaw-sigma-deg", "Prior heading sigma (>= 180: unknown)")->check(CLI::NonNegativeNumber);
  value("--yaw-offset-deg", "Error added to the prior heading (e.g. 180)")->check(CLI::Number);
  flag("--plain-object-mean",
       "ObjectGeolocatorOptions.propagate_pose_covariance = false (plain mean, position sigma)");
  value("--contact", "Object ground contact")->check(CLI::IsMember({"centre", "bottom"}));
  value("--centre-height", "ObjectGeolocatorOptions.centre_height_m")->check(CLI::Number);
  flag("--verbose", "Print why each failed keyframe failed");
  cli::AddVersionFlags(app);
  if (std::optional<int> code =
          cli::Parse(app, std::vector<std::string>(argv + 1, argv + argc), std::cout, std::cerr)) {
    return *code;
  }
  for (const auto& [name, option] : given) {
    if (option->count() == 0) continue;
    flags[name] = switches.count(name) > 0 ? "1" : texts[name];
  }
  const std::string fdir = flags["--flight"];
  DatabaseOptions read_only;
  read_only.read_only = true;
  auto db = SqliteDatabase::Open(flags["--map"], read_only);
  if (!db.ok()) return cli::Fail(std::cerr, kProgram, db.status());
  auto meta = (*db)->GetMapMeta();
  if (!meta.ok()) return cli::Fail(std::cerr, kProgram, meta.status());
  const LocalFrame frame(
      {meta->origin_latitude_deg, meta->origin_longitude_deg, meta->origin_height_m});
  CameraModel camera;
  if (!ReadCamera(fdir + "/camera.yaml", &camera)) {
    return cli::Fail(std::cerr, kProgram, "cannot read " + fdir + "/camera.yaml");
  }

  OrthoRegistrarOptions options;
  if (flags.count("--detector"))
    options.features.detector = *ParseFeatureDetector(flags["--detector"]);
  if (flags["--model"] == "affine") options.model = OrthoModel::kAffine;
  options.filter_vehicles = flags.count("--filter-vehicles") > 0;
  // Tuning knobs (defaults are OrthoRegistrarOptions').
  if (flags.count("--gsd-ratio")) options.matching_gsd_ratio = D(flags["--gsd-ratio"]);
  if (flags.count("--lowe-ratio")) options.matching.ratio = D(flags["--lowe-ratio"]);
  if (flags.count("--min-inliers"))
    options.min_inliers = static_cast<int>(D(flags["--min-inliers"]));
  if (flags.count("--max-features"))
    options.features.max_features = static_cast<int>(D(flags["--max-features"]));
  if (flags.count("--ransac-px")) options.ransac_threshold_px = D(flags["--ransac-px"]);
  if (flags.count("--min-edge")) options.min_edge_correlation = D(flags["--min-edge"]);
  if (flags.count("--tilts")) options.features.affine_tilts = static_cast<int>(D(flags["--tilts"]));
  if (flags.count("--clahe")) options.features.clahe_clip_limit = D(flags["--clahe"]);
  if (flags.count("--no-refine")) options.refine_points = false;
  if (flags.count("--raised-surface-sigmas")) {
    options.raised_surface_sigmas = D(flags["--raised-surface-sigmas"]);
  }
  if (flags.count("--no-mutual")) options.matching.mutual = false;
  if (flags.count("--max-upsample")) options.max_ortho_upsample = D(flags["--max-upsample"]);
  if (flags.count("--min-view-px")) options.min_view_px = D(flags["--min-view-px"]);
  if (flags.count("--max-log-nfa")) options.max_log_nfa = D(flags["--max-log-nfa"]);
  if (flags.count("--gsd-sigma-fraction")) {
    options.ortho_gsd_sigma_fraction = D(flags["--gsd-sigma-fraction"]);
  }
  auto registrar = OrthoRegistrar::Create(db->get(), frame, options);
  if (!registrar.ok()) return cli::Fail(std::cerr, kProgram, registrar.status());

  const Rows truth = ReadCsv(fdir + "/groundtruth.csv");
  std::map<std::string, std::vector<std::string>> gnss;
  for (const auto& r : ReadCsv(fdir + "/gnss.csv")) gnss[r[0]] = r;
  std::map<std::string, std::vector<DetectionBox>> detections;
  for (const auto& r : ReadCsv(fdir + "/detections.csv")) {
    DetectionBox box;
    box.track_id = static_cast<uint64_t>(D(r[1]));
    box.class_name = r[2];
    box.x_min_px = D(r[3]), box.y_min_px = D(r[4]), box.x_max_px = D(r[5]), box.y_max_px = D(r[6]);
    box.score = D(r[7]);
    detections[r[0]].push_back(box);
  }
  std::map<uint64_t, Eigen::Vector3d> objects;  // static vehicles only
  for (const auto& r : ReadCsv(fdir + "/objects_truth.csv")) {
    if (r.size() >= 9 && r[8] == "0") {
      objects[static_cast<uint64_t>(D(r[0]))] = frame.ToEnu({D(r[2]), D(r[3]), D(r[4])});
    }
  }
  const std::string prior_mode = flags.count("--prior") ? flags["--prior"] : "gnss";
  const double prior_error = flags.count("--prior-error-m") ? D(flags["--prior-error-m"]) : 0;
  const int max_frames = flags.count("--frames") ? static_cast<int>(D(flags["--frames"])) : 1 << 30;
  std::mt19937 rng(flags.count("--seed") ? static_cast<uint32_t>(D(flags["--seed"])) : 1);
  std::uniform_real_distribution<double> uniform(-prior_error, prior_error);
  std::normal_distribution<double> attitude_noise(0, 0.5 * M_PI / 180);
  std::ofstream csv;
  if (flags.count("--csv")) {
    csv.open(flags["--csv"]);
    csv << "seq,success,status,error_m,heading_error_deg,up_error_m,inliers,edge,sigma_e_m,total_"
           "ms,rot_error_deg,pose_inliers,rms_px,surface_lift_m\n";
  }

  // DEM for the ODL baseline (the same terrain the registrar uses).
  auto dem_records = (*db)->QueryDemTiles({-1e7, -1e7, 1e7, 1e7}, 10000);
  std::vector<std::shared_ptr<const DemRaster>> dems;
  if (dem_records.ok()) {
    for (const DemTileRecord& r : *dem_records) {
      if (auto d = DemRaster::Create(r, frame); d.ok()) dems.push_back(*d);
    }
  }
  const DemTerrain terrain(dems, 0.0);
  ObjectGeolocatorOptions object_options;
  if (flags.count("--plain-object-mean")) object_options.propagate_pose_covariance = false;
  if (flags["--contact"] == "centre") object_options.contact = GroundContact::kCentre;
  if (flags["--contact"] == "bottom") object_options.contact = GroundContact::kBottomCentre;
  if (flags.count("--centre-height")) object_options.centre_height_m = D(flags["--centre-height"]);
  ObjectGeolocator oml(object_options), odl(object_options);
  std::vector<double> errors, heading_errors, up_errors, latencies, stage[7];
  // Uncertainty consistency: horizontal NEES e^T S^-1 e of each registration (S the 2x2
  // position block of its covariance); 95 % of a consistent filter's NEES lie below 5.991.
  std::vector<double> nees, sigmas;
  int frames = 0, registered = 0;
  std::map<std::string, int> failures;
  for (const auto& row : truth) {
    if (frames >= max_frames) break;
    const std::string& t = row[0];
    const int seq = static_cast<int>(D(row[1]));
    const Eigen::Vector3d truth_enu = frame.ToEnu({D(row[2]), D(row[3]), D(row[4])});
    const Eigen::Quaterniond truth_q(D(row[8]), D(row[9]), D(row[10]), D(row[11]));
    const Rigid3d truth_pose(truth_q.normalized(), truth_enu);
    OrthoPrior prior;
    Eigen::Vector3d prior_enu = truth_enu;
    double sigma = std::max(2.0, 0.7 * prior_error);
    if (prior_mode == "gnss") {
      auto g = gnss.find(t);
      if (g == gnss.end()) continue;  // dropout: the session would predict instead
      prior_enu = frame.ToEnu({D(g->second[1]), D(g->second[2]), D(g->second[3])});
      sigma = std::max(sigma, D(g->second[4]));
      if (g->second.size() > 5) prior.vertical_sigma_m = D(g->second[5]);
    }
    prior_enu += Eigen::Vector3d(uniform(rng), uniform(rng), 0);
    prior.position_in_enu = prior_enu;
    prior.horizontal_sigma_m = sigma;
    prior.height_known = flags.count("--no-altitude") == 0;
    const Eigen::Quaterniond attitude =
        truth_q *
        Eigen::Quaterniond(Eigen::AngleAxisd(attitude_noise(rng), Eigen::Vector3d::UnitX()) *
                           Eigen::AngleAxisd(attitude_noise(rng), Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(attitude_noise(rng), Eigen::Vector3d::UnitZ()));
    if (!flags.count("--no-attitude")) prior.enu_from_cam = attitude;
    if (flags.count("--yaw-offset-deg") && prior.enu_from_cam) {
      prior.enu_from_cam = Eigen::Quaterniond(Eigen::AngleAxisd(
                               D(flags["--yaw-offset-deg"]) * M_PI / 180, Eigen::Vector3d::UnitZ())) *
                           *prior.enu_from_cam;
    }
    prior.attitude_sigma_deg = 0.5;
    if (flags.count("--yaw-sigma-deg")) prior.yaw_sigma_deg = D(flags["--yaw-sigma-deg"]);
    std::ifstream in(absl::StrFormat("%s/frames/%06d.jpg", fdir, seq), std::ios::binary);
    const std::string jpeg((std::istreambuf_iterator<char>(in)), {});
    const std::vector<DetectionBox>& boxes = detections[t];
    auto r = (*registrar)->RegisterEncoded(jpeg, camera, prior, boxes);
    ++frames;
    if (!r.ok()) {
      std::fprintf(stderr, "frame %d: %s\n", seq, r.status().ToString().c_str());
      continue;
    }
    latencies.push_back(r->timings.total_ms);
    const double s[7] = {r->timings.decode_ms,   r->timings.map_ms,   r->timings.features_ms,
                         r->timings.matching_ms, r->timings.model_ms, r->timings.verify_ms,
                         r->timings.pose_ms};
    for (int k = 0; k < 7; ++k) stage[k].push_back(s[k]);
    double error = NAN, heading = NAN, up = NAN;
    if (r->success) {
      ++registered;
      error = (r->enu_from_cam.translation - truth_enu).head<2>().norm();
      up = r->enu_from_cam.translation.z() - truth_enu.z();
      const Eigen::Vector3d f1 = r->enu_from_cam.rotation * Eigen::Vector3d::UnitY();
      const Eigen::Vector3d f2 = truth_q * Eigen::Vector3d::UnitY();
      heading = std::abs(std::remainder(std::atan2(f1.x(), f1.y()) - std::atan2(f2.x(), f2.y()),
                                        2 * M_PI)) *
                180 / M_PI;
      errors.push_back(error);
      const Eigen::Vector2d e = (r->enu_from_cam.translation - truth_enu).head<2>();
      nees.push_back(e.dot(r->covariance.topLeftCorner<2, 2>().inverse() * e));
      sigmas.push_back(std::sqrt(0.5 * r->covariance.topLeftCorner<2, 2>().trace()));
      heading_errors.push_back(heading);
      up_errors.push_back(std::abs(up));
      oml.AddDetections(*r, camera, boxes, &terrain);
    } else {
      ++failures[OrthoStatusName(r->status)];
      if (flags.count("--verbose")) std::printf("frame %d: %s\n", seq, r->reason.c_str());
    }
    // ODL: the prior position (GNSS, with its error) and the attitude prior.
    const Rigid3d odl_pose(attitude, Eigen::Vector3d(prior_enu.x(), prior_enu.y(), truth_enu.z()));
    for (const DetectionBox& box : boxes) {
      if (auto g = ObjectGroundPoint(odl_pose, camera, box, terrain, object_options)) {
        ObjectObservation o;
        o.track_id = box.track_id;
        o.class_name = box.class_name;
        o.point_enu = *g;
        o.sigma_m = 1;
        odl.Add(o);
      }
    }
    if (csv.is_open()) {
      csv << absl::StrFormat("%d,%d,%s,%.4f,%.3f,%.3f,%d,%.3f,%.4f,%.1f,%.3f,%d,%.2f,%.2f\n", seq,
                             r->success ? 1 : 0, OrthoStatusName(r->status), error, heading, up,
                             r->inliers, r->edge_correlation, std::sqrt(r->covariance(0, 0)),
                             r->timings.total_ms,
                             r->enu_from_cam.rotation.angularDistance(truth_q) * 180 / M_PI,
                             r->pose_inliers, r->reprojection_rms_px, r->surface_lift_m);
    }
  }
  std::printf("frames %d, registered %d (%.1f%%), prior %s +- %.0f m\n", frames, registered,
              frames ? 100.0 * registered / frames : 0.0, prior_mode.c_str(), prior_error);
  for (const auto& [name, count] : failures) std::printf("  failed %s: %d\n", name.c_str(), count);
  std::printf(
      "position error (horizontal) m: median %.3f p95 %.3f max %.3f; up |err| median %.3f;"
      " heading error deg median %.3f p95 %.3f\n",
      Percentile(errors, 0.5), Percentile(errors, 0.95), Percentile(errors, 1.0),
      Percentile(up_errors, 0.5), Percentile(heading_errors, 0.5),
      Percentile(heading_errors, 0.95));
  const double inside95 =
      nees.empty() ? NAN
                   : 100.0 * std::count_if(nees.begin(), nees.end(), [](double v) {
                       return v <= 5.991;
                     }) / nees.size();
  std::printf(
      "uncertainty: horizontal NEES mean %.2f (consistent: 2.0) median %.2f; truth inside the "
      "95%% ellipse %.1f%%; horizontal sigma median %.3f m\n",
      Mean(nees), Percentile(nees, 0.5), inside95, Percentile(sigmas, 0.5));
  const char* names[7] = {"decode", "map", "features", "matching", "model", "verify", "pose"};
  std::printf("latency ms: median %.1f p95 %.1f;", Percentile(latencies, 0.5),
              Percentile(latencies, 0.95));
  for (int k = 0; k < 7; ++k) std::printf(" %s %.1f", names[k], Percentile(stage[k], 0.5));
  std::printf(" (medians)\n");
  for (auto [name, geolocator] : {std::pair{"OML", &oml}, std::pair{"ODL", &odl}}) {
    std::vector<double> object_errors, precision;
    for (const ObjectEstimate& e : geolocator->EstimateAll()) {
      auto it = objects.find(e.track_id);
      if (it == objects.end() || e.inliers < 2) continue;
      object_errors.push_back((e.position_enu - it->second).head<2>().norm());
      precision.push_back(e.mean_distance_m);
    }
    std::printf(
        "%s static objects %zu: error vs truth mean %.3f m p95 %.3f m; precision (mean "
        "distance to cluster centre) %.3f m\n",
        name, object_errors.size(), Mean(object_errors), Percentile(object_errors, 0.95),
        Mean(precision));
  }
  return 0;
}

}  // namespace
}  // namespace geoloc

int main(int argc, char** argv) { return geoloc::Main(argc, argv); }
