#include "tools/batch_localize.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "db/sqlite_database.h"
#include "engine/localization/ortho_registrar.h"
#include "engine/localization/terrain.h"
#include "tools/map_crop.h"

namespace geoloc {
namespace {

double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }),
          v.end());
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

// Ground point (ENU) of the raw image centre seen from `enu_from_cam`.
std::optional<Eigen::Vector3d> CentreGround(const OrthoRegistrar& registrar,
                                            const CameraModel& camera,
                                            const Rigid3d& enu_from_cam) {
  const cv::Point2d c = camera.Undistort({0.5 * (camera.width - 1), 0.5 * (camera.height - 1)});
  const Eigen::Vector3d ray = enu_from_cam.rotation *
                              Eigen::Vector3d((c.x - camera.K(0, 2)) / camera.K(0, 0),
                                              (c.y - camera.K(1, 2)) / camera.K(1, 1), 1);
  const Eigen::Vector2d xy = enu_from_cam.translation.head<2>();
  const double range = 20 * std::max(100.0, enu_from_cam.translation.z());
  auto terrain = registrar.TerrainAround(xy, std::min(range, 20000.0), 0.0);
  if (!terrain.ok()) return std::nullopt;
  return IntersectTerrain(**terrain, enu_from_cam.translation, ray.normalized(),
                          std::min(range, 50000.0));
}

// The map file opened read-only, with its local ENU frame.
struct OpenMap {
  std::unique_ptr<SqliteDatabase> db;
  LocalFrame frame;
};

absl::StatusOr<OpenMap> OpenMapReadOnly(const std::string& map_path) {
  DatabaseOptions read_only;
  read_only.read_only = true;
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db,
                          SqliteDatabase::Open(map_path, read_only));
  GEOLOC_ASSIGN_OR_RETURN(const MapMeta meta, db->GetMapMeta());
  LocalFrame frame({meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  return OpenMap{std::move(db), std::move(frame)};
}

}  // namespace

Eigen::Quaterniond GimbalLikePrior(const Eigen::Quaterniond& truth, double tilt_sigma_deg,
                                   double yaw_sigma_deg, std::mt19937* rng) {
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> any(-M_PI, M_PI);
  const double d2r = M_PI / 180;
  const double yaw = yaw_sigma_deg >= 180 ? any(*rng) : normal(*rng) * yaw_sigma_deg * d2r;
  const double east = normal(*rng) * tilt_sigma_deg * d2r;
  const double north = normal(*rng) * tilt_sigma_deg * d2r;
  const Eigen::Quaterniond error = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(east, Eigen::Vector3d::UnitX()) *
                                   Eigen::AngleAxisd(north, Eigen::Vector3d::UnitY());
  return (error * truth).normalized();
}

absl::StatusOr<std::vector<TrialOutcome>> RunLocalize(const std::string& map_path,
                                                      const std::vector<LocalizeQuery>& queries,
                                                      const LocalizeOptions& options) {
  GEOLOC_ASSIGN_OR_RETURN(OpenMap map, OpenMapReadOnly(map_path));
  const std::unique_ptr<SqliteDatabase>& db = map.db;
  const LocalFrame& frame = map.frame;
  // The engine exactly as the server builds it: same options (the server's ortho.* section when
  // given), same code.
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<OrthoRegistrar> registrar,
                          OrthoRegistrar::Create(db.get(), frame, options.engine));
  std::mt19937 rng(options.seed);
  std::uniform_real_distribution<double> shift(options.wrong_shift_min_m,
                                               options.wrong_shift_max_m);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI);
  std::vector<TrialOutcome> outcomes;
  for (const LocalizeQuery& q : queries) {
    cv::Mat image = cv::imread(q.image_path, cv::IMREAD_COLOR);
    if (image.empty()) return absl::InvalidArgumentError(absl::StrCat("cannot read ", q.image_path));
    if (image.cols != q.camera.width || image.rows != q.camera.height) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s is %dx%d, its camera %dx%d", q.image_path, image.cols, image.rows, q.camera.width,
          q.camera.height));
    }
    TrialOutcome base;
    base.name = q.name;
    if (q.truth_enu_from_cam) {
      if (auto g = CentreGround(*registrar, q.camera,
                                Rigid3d(*q.truth_enu_from_cam, q.truth_position_enu))) {
        base.truth_centre_enu = g->head<2>();
        base.truth_centre_known = true;
      }
    }
    // Height of the ground under the prior, for the baseline's photo GSD.
    auto terrain = registrar->TerrainAround(q.prior_position_enu.head<2>(), 100, 0.0);
    double ground_up = 0;
    if (terrain.ok()) {
      if (auto up = (*terrain)->UpAt(q.prior_position_enu.x(), q.prior_position_enu.y())) {
        ground_up = *up;
      }
    }
    const double agl = q.prior_position_enu.z() - ground_up;
    for (int trial = 0; trial <= options.wrong_place_trials; ++trial) {
      TrialOutcome o = base;
      o.trial = trial;
      Eigen::Vector3d prior = q.prior_position_enu;
      if (trial > 0) {
        o.shift_m = shift(rng);
        const double a = angle(rng);
        prior += Eigen::Vector3d(o.shift_m * std::cos(a), o.shift_m * std::sin(a), 0);
      }
      if (options.run_engine) {
        OrthoPrior p;
        p.position_in_enu = prior;
        p.horizontal_sigma_m = q.prior_sigma_m;
        p.height_known = true;
        if (q.attitude_prior) {
          p.enu_from_cam = *q.attitude_prior;
          p.attitude_sigma_deg = q.tilt_sigma_deg;
          p.yaw_sigma_deg = q.yaw_sigma_deg;
        }
        const auto start = std::chrono::steady_clock::now();
        auto r = registrar->Register(image, q.camera, p, {});
        o.engine.ms = std::chrono::duration<double, std::milli>(
                          std::chrono::steady_clock::now() - start)
                          .count();
        o.engine.ran = true;
        if (!r.ok()) {
          o.engine.status = "ERROR";
          o.engine.reason = std::string(r.status().message());
        } else {
          o.engine.status = OrthoStatusName(r->status);
          o.engine.reason = r->reason;
          o.engine.attempts = r->attempts;
          o.engine.timings = r->timings;
          o.engine.inliers = r->inliers;
          o.engine.registered = r->success;
          if (r->success) {
            const Eigen::Vector3d c = r->enu_from_cam.translation;
            o.engine.camera_enu = c;
            // The engine answers a pose: its centre point is that pose's centre ray on the
            // terrain, as the truth's (the registration's plane model, ground_from_image, is off
            // by metres on an oblique view over relief; the fallback when the ray misses).
            if (auto ground = CentreGround(*registrar, q.camera, r->enu_from_cam)) {
              o.engine.centre_enu = ground->head<2>();
            } else {
              const cv::Point2d u = q.camera.Undistort(
                  {0.5 * (q.camera.width - 1), 0.5 * (q.camera.height - 1)});
              const cv::Vec3d g = r->ground_from_image * cv::Vec3d(u.x, u.y, 1);
              o.engine.centre_enu = Eigen::Vector2d(g[0] / g[2], g[1] / g[2]);
            }
            const Eigen::Vector3d e = c - q.truth_position_enu;
            o.engine.camera_h_error_m = e.head<2>().norm();
            o.engine.camera_3d_error_m = e.norm();
            const Eigen::Matrix3d cov = r->covariance.topLeftCorner<3, 3>();
            o.engine.sigma_h_m = std::sqrt(0.5 * (cov(0, 0) + cov(1, 1)));
            if (cov.allFinite() && cov.determinant() > 0) {
              o.engine.nees_3d = e.dot(cov.ldlt().solve(e));
              const Eigen::Matrix2d c2 = cov.topLeftCorner<2, 2>();
              o.engine.nees_2d = e.head<2>().dot(c2.ldlt().solve(Eigen::Vector2d(e.head<2>())));
            }
            if (o.truth_centre_known) {
              o.engine.centre_error_m = (o.engine.centre_enu - o.truth_centre_enu).norm();
            }
          }
        }
      }
      if (options.run_baseline) {
        o.baseline.ran = true;
        if (agl <= 0) {
          o.baseline.status = "NO_ALTITUDE";
          o.baseline.reason = absl::StrFormat("prior height %.1f m is not above the ground %.1f m",
                                              prior.z(), ground_up);
        } else {
          const double photo_gsd = agl / q.camera.K(0, 0);
          const double search = 3 * q.prior_sigma_m;
          GEOLOC_ASSIGN_OR_RETURN(
              const BaselineResult b,
              RegisterSiftBaseline(db.get(), frame, image, prior.head<2>(), photo_gsd, search,
                                   options.baseline));
          o.baseline.registered = b.success;
          o.baseline.status = b.success ? "OK" : "NOT_REGISTERED";
          o.baseline.reason = b.reason;
          o.baseline.inliers = b.inliers;
          o.baseline.ms = b.total_ms;
          if (b.success) {
            o.baseline.centre_enu = b.centre_ground_enu;
            if (o.truth_centre_known) {
              o.baseline.centre_error_m = (b.centre_ground_enu - o.truth_centre_enu).norm();
            }
          }
        }
      }
      outcomes.push_back(o);
    }
  }
  return outcomes;
}

absl::StatusOr<std::string> WriteLocalizeResults(const std::string& out_dir,
                                                 const std::string& map_path,
                                                 const std::vector<TrialOutcome>& outcomes,
                                                 const LocalizeOptions& options) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat("cannot create ", out_dir, ": ", ec.message()));
  GEOLOC_ASSIGN_OR_RETURN(OpenMap map, OpenMapReadOnly(map_path));
  const std::unique_ptr<SqliteDatabase>& db = map.db;
  const LocalFrame& frame = map.frame;
  // Wrong-answer threshold from the finest ortho GSD under the queries.
  double fa_m = options.false_accept_m;
  if (fa_m <= 0) {
    double gsd = 0;
    for (const TrialOutcome& o : outcomes) {
      if (!o.truth_centre_known) continue;
      // Tiles near the centre (an aerial frame's centre may lie beyond the reference's edge).
      auto g = OrthoGsdAround(db.get(), frame, o.truth_centre_enu.x(), o.truth_centre_enu.y(), 2000);
      if (g.ok()) gsd = std::max(gsd, *g);
    }
    fa_m = std::max(10.0, 5 * gsd);
  }

  std::ofstream csv(out_dir + "/localize.csv");
  if (!csv) return absl::InvalidArgumentError(absl::StrCat("cannot write ", out_dir, "/localize.csv"));
  csv << "name,trial,shift_m,method,registered,status,inliers,centre_error_m,camera_h_error_m,"
         "camera_3d_error_m,sigma_h_m,nees_3d,nees_2d,ms,reason\n";
  auto f = [](double v) { return std::isfinite(v) ? absl::StrFormat("%.3f", v) : std::string(); };
  nlohmann::json features = nlohmann::json::array();
  auto point = [&](const Eigen::Vector2d& en, double up, const std::string& name,
                   const std::string& what, const std::string& method) {
    const GeodeticPoint g = frame.ToGeodetic(Eigen::Vector3d(en.x(), en.y(), up));
    features.push_back({{"type", "Feature"},
                        {"geometry",
                         {{"type", "Point"}, {"coordinates", {g.longitude_deg, g.latitude_deg}}}},
                        {"properties", {{"name", name}, {"what", what}, {"method", method}}}});
  };
  for (const TrialOutcome& o : outcomes) {
    for (const auto& [method, m] :
         {std::pair<std::string, const MethodOutcome*>{"engine", &o.engine},
          {"baseline", &o.baseline}}) {
      if (!m->ran) continue;
      std::string reason = m->reason;
      std::replace(reason.begin(), reason.end(), ',', ';');
      std::replace(reason.begin(), reason.end(), '\n', ' ');
      csv << o.name << ',' << o.trial << ',' << f(o.shift_m) << ',' << method << ','
          << (m->registered ? 1 : 0) << ',' << m->status << ',' << m->inliers << ','
          << f(m->centre_error_m) << ',' << f(m->camera_h_error_m) << ','
          << f(m->camera_3d_error_m) << ',' << f(m->sigma_h_m) << ',' << f(m->nees_3d) << ','
          << f(m->nees_2d) << ',' << f(m->ms) << ',' << reason << '\n';
      if (o.trial == 0 && m->registered) {
        point(m->centre_enu, 0, o.name, "image_centre_ground", method);
        if (method == "engine") point(m->camera_enu.head<2>(), 0, o.name, "camera", method);
      }
    }
    if (o.trial == 0 && o.truth_centre_known) {
      point(o.truth_centre_enu, 0, o.name, "image_centre_ground", "truth");
    }
  }
  std::ofstream geojson(out_dir + "/localize.geojson");
  geojson << nlohmann::json({{"type", "FeatureCollection"}, {"features", features}}).dump(1);

  nlohmann::json summary;
  summary["map"] = map_path;
  summary["false_accept_threshold_m"] = fa_m;
  summary["wrong_place_shift_m"] = {options.wrong_shift_min_m, options.wrong_shift_max_m};
  for (const std::string method : {"engine", "baseline"}) {
    int n = 0, registered = 0, within2 = 0, within5 = 0, trials = 0, accepted = 0, wrong = 0;
    int centre2 = 0, centre5 = 0;
    int nees_n = 0, inside95 = 0;
    std::vector<double> centre, cam_h, cam_3d, sigma, nees, ms;
    nlohmann::json per_photo = nlohmann::json::object();
    for (const TrialOutcome& o : outcomes) {
      const MethodOutcome& m = method == "engine" ? o.engine : o.baseline;
      if (!m.ran) continue;
      if (o.trial > 0) {
        ++trials;
        if (m.registered) {
          ++accepted;
          // Wrong place: the ground the answer claims to see (the image-centre point, which both
          // methods give) is off. The engine's camera position is scored apart (errors, NEES):
          // from 5 km a 0.5 degree tilt error moves it 40 m while the footprint is right.
          if (!(m.centre_error_m <= fa_m)) ++wrong;
        }
        continue;
      }
      ++n;
      ms.push_back(m.ms);
      per_photo[o.name] = {{"registered", m.registered}, {"status", m.status},
                           {"reason", m.reason}, {"inliers", m.inliers},
                           {"centre_error_m", Num(m.centre_error_m)},
                           {"camera_h_error_m", Num(m.camera_h_error_m)},
                           {"camera_3d_error_m", Num(m.camera_3d_error_m)},
                           {"sigma_h_m", Num(m.sigma_h_m)}, {"nees_3d", Num(m.nees_3d)},
                           {"ms", m.ms}, {"attempts", m.attempts}};
      if (method == "engine") {
        const OrthoTimings& t = m.timings;
        per_photo[o.name]["stage_ms"] = {{"map", t.map_ms},         {"features", t.features_ms},
                                         {"matching", t.matching_ms}, {"model", t.model_ms},
                                         {"verify", t.verify_ms},   {"pose", t.pose_ms}};
      }
      if (!m.registered) continue;
      ++registered;
      // "Placed within": the camera position for the engine, the image-centre ground point for
      // the baseline (its only output); within_*_centre compares both on the centre point.
      const double placed = method == "engine" ? m.camera_h_error_m : m.centre_error_m;
      if (placed <= 2) ++within2;
      if (placed <= 5) ++within5;
      if (m.centre_error_m <= 2) ++centre2;
      if (m.centre_error_m <= 5) ++centre5;
      centre.push_back(m.centre_error_m);
      cam_h.push_back(m.camera_h_error_m);
      cam_3d.push_back(m.camera_3d_error_m);
      sigma.push_back(m.sigma_h_m);
      if (std::isfinite(m.nees_2d)) {
        ++nees_n;
        nees.push_back(m.nees_3d);
        if (m.nees_2d <= 5.991) ++inside95;  // chi2(2) 95 %
      }
    }
    summary[method] = {{"photos", n},
                       {"registered", registered},
                       {"within_2m", within2},
                       {"within_5m", within5},
                       {"within_2m_centre", centre2},
                       {"within_5m_centre", centre5},
                       {"median_centre_error_m", Num(Median(centre))},
                       {"median_camera_h_error_m", Num(Median(cam_h))},
                       {"median_camera_3d_error_m", Num(Median(cam_3d))},
                       {"median_sigma_h_m", Num(Median(sigma))},
                       {"median_nees_3d", Num(Median(nees))},
                       {"inside_95_ellipse", nees_n ? nlohmann::json(inside95) : nlohmann::json()},
                       {"median_ms", Num(Median(ms))},
                       {"wrong_place_trials", trials},
                       {"wrong_place_accepted", accepted},
                       {"false_acceptances", wrong},
                       {"per_photo", per_photo}};
  }
  const std::string text = summary.dump(2);
  std::ofstream js(out_dir + "/summary.json");
  js << text << "\n";
  if (!js) return absl::InternalError(absl::StrCat("cannot write ", out_dir, "/summary.json"));
  return text;
}

}  // namespace geoloc
