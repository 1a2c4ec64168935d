// geoloc-photos localize: batch registration of photos against a map with the real engine
// (OrthoRegistrar over the SQLite map, in-process: the code the server runs) and the plain SIFT
// baseline side by side, scored against the truth (known pose, else camera GPS) on equal terms
// (the ground point of the image centre for both; the camera position for the engine), plus
// wrong-place trials (prior shifted by a seeded random 50-500 m) counting false acceptances.
// Writes per-photo CSV, GeoJSON and summary.json.
#pragma once

#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "engine/localization/ortho_registrar_options.h"
#include "engine/localization/ortho_types.h"
#include "tools/sift_baseline.h"

namespace geoloc {

// One photo to register, in the map's ENU frame.
struct LocalizeQuery {
  std::string name;
  std::string image_path;
  CameraModel camera;
  std::string truth_kind;           // "pose" (known 6-DoF pose) or "gps" (camera GNSS fix)
  Eigen::Vector3d truth_position_enu = Eigen::Vector3d::Zero();
  std::optional<Eigen::Quaterniond> truth_enu_from_cam;  // known pose, or GPS + gimbal
  Eigen::Vector3d prior_position_enu = Eigen::Vector3d::Zero();
  double prior_sigma_m = 10;
  std::optional<Eigen::Quaterniond> attitude_prior;  // enu_from_cam given to the engine
  double tilt_sigma_deg = 2, yaw_sigma_deg = 10;
};

// An attitude prior as a real gimbal reads it: `truth` (enu_from_cam) with a seeded error of the
// stated 1-sigmas, tilt about the ENU east and north axes, heading about up (any heading when
// yaw_sigma_deg >= 180).
Eigen::Quaterniond GimbalLikePrior(const Eigen::Quaterniond& truth, double tilt_sigma_deg,
                                   double yaw_sigma_deg, std::mt19937* rng);

struct LocalizeOptions {
  int wrong_place_trials = 0;  // per query
  double wrong_shift_min_m = 50, wrong_shift_max_m = 500;
  double false_accept_m = 0;   // error counted as a wrong answer; 0: max(10 m, 5 x ortho GSD)
  uint32_t seed = 1;
  BaselineOptions baseline;
  OrthoRegistrarOptions engine;  // the server's defaults unless --config / --set say otherwise
  bool run_engine = true, run_baseline = true;
};

struct MethodOutcome {
  bool ran = false, registered = false;
  std::string status, reason;
  std::vector<std::string> attempts;  // engine: every hypothesis tried and why it failed
  OrthoTimings timings;               // engine: per stage
  int inliers = 0;
  double centre_error_m = NAN;       // horizontal, image-centre ground point
  double camera_h_error_m = NAN;     // engine only
  double camera_3d_error_m = NAN;    // engine only
  double sigma_h_m = NAN;            // engine: sqrt((var_e + var_n) / 2)
  double nees_3d = NAN, nees_2d = NAN;
  double ms = 0;
  Eigen::Vector2d centre_enu = Eigen::Vector2d::Zero();
  Eigen::Vector3d camera_enu = Eigen::Vector3d::Zero();
};

struct TrialOutcome {
  std::string name;
  int trial = 0;            // 0 = true prior, k > 0 = wrong-place trial k
  double shift_m = 0;       // prior displacement of a wrong-place trial
  Eigen::Vector2d truth_centre_enu = Eigen::Vector2d::Zero();
  bool truth_centre_known = false;
  MethodOutcome engine, baseline;
};

// Runs every query (and its wrong-place trials). Errors: map / store failures, unreadable
// images (named). `frame` is the map's.
absl::StatusOr<std::vector<TrialOutcome>> RunLocalize(const std::string& map_path,
                                                      const std::vector<LocalizeQuery>& queries,
                                                      const LocalizeOptions& options);

// Writes OUT/localize.csv, OUT/localize.geojson and OUT/summary.json (creating OUT); the
// summary JSON text is also returned (for the CLI's stdout and the realdata test).
absl::StatusOr<std::string> WriteLocalizeResults(const std::string& out_dir,
                                                 const std::string& map_path,
                                                 const std::vector<TrialOutcome>& outcomes,
                                                 const LocalizeOptions& options);

}  // namespace geoloc
