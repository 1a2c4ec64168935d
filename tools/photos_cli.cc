#include "tools/photos_cli.h"

#include <iostream>
#include <optional>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <random>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/util/cli.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/camera_yaml.h"
#include "common/util/status_macros.h"
#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"
#include "server/server_options.h"
#include "tools/batch_localize.h"
#include "tools/geoid.h"
#include "tools/orthorectify.h"
#include "tools/photo_import.h"
#include "tools/streetview_photos.h"
#include "tools/posed_frame.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

bool IsImage(const fs::path& p) {
  const std::string ext = absl::AsciiStrToLower(p.extension().string());
  return ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" || ext == ".png";
}

// Height offset (world z -> WGS84 ellipsoidal) at a WGS84 point for a vertical datum name.
absl::StatusOr<double> HeightOffset(const std::string& vertical, double lat, double lon) {
  if (vertical == "ellipsoidal") return 0.0;
  if (vertical == "egm96") {
    GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<Geoid> geoid, Geoid::Load());
    return geoid->UndulationM(lat, lon);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--vertical must be ellipsoidal or egm96, not '", vertical, "'"));
}

absl::StatusOr<const PosedFrame*> FindPose(const std::vector<PosedFrame>& poses,
                                           const std::string& name, const std::string& source) {
  for (const PosedFrame& p : poses) {
    if (p.name == name) return &p;
  }
  return absl::NotFoundError(absl::StrCat("no pose for '", name, "' in ", source));
}

absl::StatusOr<CameraModel> FindCamera(const std::map<std::string, CameraModel>& cameras,
                                       const std::string& id, const std::string& source) {
  if (cameras.count(id)) return cameras.at(id);
  if (cameras.size() == 1) return cameras.begin()->second;
  return absl::NotFoundError(absl::StrCat("no camera '", id, "' in ", source));
}

// Opens (creating and initialising when new) a map whose ENU origin is `origin`.
absl::StatusOr<std::unique_ptr<SqliteDatabase>> OpenOrCreateMap(const std::string& path,
                                                               const GeodeticPoint& origin) {
  DatabaseOptions options;
  options.create_if_missing = true;
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, SqliteDatabase::Open(path, options));
  if (!db->GetMapMeta().ok()) {
    MapMeta meta;
    meta.origin_latitude_deg = origin.latitude_deg;
    meta.origin_longitude_deg = origin.longitude_deg;
    meta.origin_height_m = origin.height_m;
    meta.crs = UtmCrsFor(origin.latitude_deg, origin.longitude_deg);
    GEOLOC_RETURN_IF_ERROR(db->InitMap(meta));
    std::fprintf(stderr, "created map %s, origin %.7f, %.7f, %.2f m (ellipsoidal)\n",
                 path.c_str(), origin.latitude_deg, origin.longitude_deg, origin.height_m);
  }
  return db;
}

struct OrthoArgs {
  std::vector<std::string> images;
  std::string cameras, poses, pose_crs, dem, out, crs, map, vertical = "ellipsoidal", interp;
  double gsd = 0;
  bool import_dem = false;
};

absl::Status RunOrthorectify(const OrthoArgs& a) {
  GEOLOC_ASSIGN_OR_RETURN(const auto cameras, ReadInteriorParams(a.cameras));
  GEOLOC_ASSIGN_OR_RETURN(const auto poses, ReadExteriorParams(a.poses, a.pose_crs));
  GEOLOC_ASSIGN_OR_RETURN(const DemGrid dem, ReadDem(a.dem));
  OrthorectifyOptions options;
  options.output_crs = a.crs;
  options.gsd_m = a.gsd;
  if (a.interp == "cubic") options.interpolation = 2;
  if (a.images.size() != 1 && !a.out.empty() && !absl::EndsWith(a.out, "/")) {
    if (!fs::is_directory(a.out)) {
      return absl::InvalidArgumentError("several images need --out to be a directory");
    }
  }
  for (const std::string& image_path : a.images) {
    const std::string name = Stem(image_path);
    GEOLOC_ASSIGN_OR_RETURN(const PosedFrame* pose, FindPose(poses, name, a.poses));
    GEOLOC_ASSIGN_OR_RETURN(const CameraModel camera, FindCamera(cameras, pose->camera_id, a.cameras));
    cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
    if (image.empty()) return absl::InvalidArgumentError(absl::StrCat("cannot read ", image_path));
    GEOLOC_ASSIGN_OR_RETURN(const GeoImage ortho, Orthorectify(image, camera, *pose, dem, options));
    const std::string out = fs::is_directory(a.out) ? (fs::path(a.out) / (name + "_ortho.tif")).string()
                                                    : a.out;
    GEOLOC_RETURN_IF_ERROR(WriteGeoTiff(ortho, out));
    std::fprintf(stdout, "%s: %dx%d px at %.3f m, %s, %.1f %% valid -> %s\n", name.c_str(),
                 ortho.grid.width_px, ortho.grid.height_px, ortho.grid.geotransform[1],
                 ortho.grid.crs.size() < 40 ? ortho.grid.crs.c_str() : "(pose CRS)",
                 100.0 * cv::countNonZero(ortho.valid) / ortho.valid.total(), out.c_str());
    if (!a.map.empty()) {
      const double* g = ortho.grid.geotransform;
      const Eigen::Vector3d mid(g[0] + 0.5 * g[1] * ortho.grid.width_px,
                                g[3] + 0.5 * g[5] * ortho.grid.height_px,
                                pose->world_from_cam.translation.z());
      GEOLOC_ASSIGN_OR_RETURN(GeodeticPoint centre, WorldToGeodetic(ortho.grid.crs, mid, 0));
      GEOLOC_ASSIGN_OR_RETURN(const double offset,
                              HeightOffset(a.vertical, centre.latitude_deg, centre.longitude_deg));
      auto ground = GroundPointOfPixel(camera, *pose, dem, 0.5 * (camera.width - 1),
                                       0.5 * (camera.height - 1));
      centre.height_m = (ground ? ground->z() : 0) + offset;
      GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteDatabase> db, OpenOrCreateMap(a.map, centre));
      GEOLOC_ASSIGN_OR_RETURN(const MapMeta meta, db->GetMapMeta());
      const LocalFrame frame(
          {meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
      GEOLOC_ASSIGN_OR_RETURN(const ImportReport report,
                              ImportOrthoFile(db.get(), frame, out, OrthoImportOptions()));
      std::fprintf(stdout, "  imported %s: %d tiles, %ld features, GSD %.3f m\n",
                   report.source_name.c_str(), report.tiles, static_cast<long>(report.features),
                   report.gsd_m);
      if (a.import_dem) {
        DemImportOptions dem_options;
        dem_options.geoid_offset_m = offset;
        GEOLOC_ASSIGN_OR_RETURN(const ImportReport dem_report,
                                ImportDemFile(db.get(), frame, a.dem, dem_options));
        std::fprintf(stdout, "  imported DEM %s: %d tiles (height offset %+.3f m, %s)\n",
                     dem_report.source_name.c_str(), dem_report.tiles, offset,
                     a.vertical.c_str());
      }
    }
  }
  return absl::OkStatus();
}

struct LocalizeArgs {
  std::string map, cameras, poses, pose_crs, out, vertical = "ellipsoidal", attitude = "known";
  std::string config;              // server YAML: its ortho.* section configures the engine
  std::vector<std::string> set;    // KEY=VALUE server options on top (e.g. ortho.min_inliers=10)
  std::vector<std::string> photos;
  double prior_sigma = 10, prior_offset = 0, tilt_sigma = 2, yaw_sigma = 10;
  int wrong_place = 0;
  std::vector<double> wrong_shift = {50, 500};
  uint32_t seed = 1;
  bool engine_only = false, baseline_only = false;
};

absl::StatusOr<std::vector<LocalizeQuery>> BuildQueries(const LocalizeArgs& a,
                                                        const LocalFrame& frame) {
  std::vector<std::string> images;
  for (const std::string& p : a.photos) {
    if (fs::is_directory(p)) {
      const fs::path dir = fs::exists(fs::path(p) / "frames") ? fs::path(p) / "frames" : fs::path(p);
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(dir)) {
        if (e.is_regular_file() && IsImage(e.path())) found.push_back(e.path().string());
      }
      std::sort(found.begin(), found.end());
      images.insert(images.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(p)) {
      images.push_back(p);
    } else {
      return absl::NotFoundError(absl::StrCat("no such photo or directory: ", p));
    }
  }
  if (images.empty()) return absl::InvalidArgumentError("--photos names no image");
  if (a.poses.empty() || a.cameras.empty()) {
    return absl::InvalidArgumentError(
        "localize needs --cameras and --poses (known poses); photo-set flight directories "
        "(GPS truth) are read through their gnss.csv once `geoloc-photos import` wrote them");
  }
  GEOLOC_ASSIGN_OR_RETURN(const auto cameras, ReadInteriorParams(a.cameras));
  GEOLOC_ASSIGN_OR_RETURN(const auto poses, ReadExteriorParams(a.poses, a.pose_crs));
  std::mt19937 rng(a.seed + 7919);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI);
  std::vector<LocalizeQuery> queries;
  for (const std::string& image : images) {
    LocalizeQuery q;
    q.name = Stem(image);
    q.image_path = image;
    GEOLOC_ASSIGN_OR_RETURN(const PosedFrame* pose, FindPose(poses, q.name, a.poses));
    GEOLOC_ASSIGN_OR_RETURN(q.camera, FindCamera(cameras, pose->camera_id, a.cameras));
    GEOLOC_ASSIGN_OR_RETURN(const GeodeticPoint g,
                            WorldToGeodetic(pose->world_crs, pose->world_from_cam.translation, 0));
    GEOLOC_ASSIGN_OR_RETURN(const double offset,
                            HeightOffset(a.vertical, g.latitude_deg, g.longitude_deg));
    GEOLOC_ASSIGN_OR_RETURN(const Rigid3d enu_from_cam, EnuFromCam(*pose, frame, offset));
    q.truth_kind = "pose";
    q.truth_position_enu = enu_from_cam.translation;
    q.truth_enu_from_cam = enu_from_cam.rotation;
    const double phi = angle(rng);
    q.prior_position_enu =
        enu_from_cam.translation +
        a.prior_offset * Eigen::Vector3d(std::cos(phi), std::sin(phi), 0);
    q.prior_sigma_m = a.prior_sigma;
    if (a.attitude == "known" || a.attitude == "exact") {
      // "known": the truth with a seeded error of the stated sigmas, as a real gimbal reads;
      // "exact": the truth itself.
      q.attitude_prior = a.attitude == "exact"
                             ? enu_from_cam.rotation
                             : GimbalLikePrior(enu_from_cam.rotation, a.tilt_sigma, a.yaw_sigma, &rng);
      q.tilt_sigma_deg = a.tilt_sigma;
      q.yaw_sigma_deg = a.yaw_sigma;
    } else if (a.attitude != "none") {
      return absl::InvalidArgumentError("--attitude must be known, exact or none");
    }
    queries.push_back(q);
  }
  return queries;
}

absl::Status RunLocalizeCommand(const LocalizeArgs& a) {
  std::unique_ptr<SqliteDatabase> db;
  {
    DatabaseOptions read_only;
    read_only.read_only = true;
    GEOLOC_ASSIGN_OR_RETURN(db, SqliteDatabase::Open(a.map, read_only));
  }
  GEOLOC_ASSIGN_OR_RETURN(const MapMeta meta, db->GetMapMeta());
  db.reset();
  const LocalFrame frame(
      {meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  GEOLOC_ASSIGN_OR_RETURN(const auto queries, BuildQueries(a, frame));
  LocalizeOptions options;
  options.wrong_place_trials = a.wrong_place;
  if (a.wrong_shift.size() != 2 || !(a.wrong_shift[0] > 0) || a.wrong_shift[1] < a.wrong_shift[0]) {
    return absl::InvalidArgumentError("--wrong-shift-m needs MIN,MAX with 0 < MIN <= MAX");
  }
  options.wrong_shift_min_m = a.wrong_shift[0];
  options.wrong_shift_max_m = a.wrong_shift[1];
  options.seed = a.seed;
  options.run_engine = !a.baseline_only;
  {
    ServerOptions server;
    if (!a.config.empty()) GEOLOC_RETURN_IF_ERROR(LoadServerOptionsYaml(a.config, &server));
    for (const std::string& kv : a.set) {
      const size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) {
        return absl::InvalidArgumentError(absl::StrCat("--set needs KEY=VALUE, got '", kv, "'"));
      }
      GEOLOC_RETURN_IF_ERROR(SetServerOption(kv.substr(0, eq), kv.substr(eq + 1), &server));
    }
    GEOLOC_RETURN_IF_ERROR(server.ortho.Validate());
    options.engine = server.ortho;
  }
  options.run_baseline = !a.engine_only;
  GEOLOC_ASSIGN_OR_RETURN(const auto outcomes, RunLocalize(a.map, queries, options));
  for (const TrialOutcome& o : outcomes) {
    if (o.trial > 0) continue;
    for (const auto& [method, m] : {std::pair<const char*, const MethodOutcome*>{"engine", &o.engine},
                                    {"baseline", &o.baseline}}) {
      if (!m->ran) continue;
      std::fprintf(stderr, "%-28s %-8s %-3s centre %7.2f m camera %7.2f m sigma %6.2f m %7.0f ms  %s: %s\n",
                   o.name.c_str(), method, m->registered ? "OK" : "no", m->centre_error_m,
                   m->camera_h_error_m, m->sigma_h_m, m->ms, m->status.c_str(), m->reason.c_str());
    }
  }
  GEOLOC_ASSIGN_OR_RETURN(const std::string summary,
                          WriteLocalizeResults(a.out, a.map, outcomes, options));
  std::fprintf(stdout, "%s\n", summary.c_str());
  return absl::OkStatus();
}

}  // namespace

int PhotosMain(int argc, char** argv) {
  CLI::App app{"geoloc-photos: real-photo tools (orthorectify, import, localize)"};
  app.require_subcommand(1);

  OrthoArgs ortho;
  CLI::App* o = app.add_subcommand("orthorectify", "make a reference GeoTIFF ortho from posed frames");
  o->add_option("images", ortho.images, "frame image(s); the file stem names the pose")->required();
  o->add_option("--cameras", ortho.cameras,
                "interior parameters: orthority YAML / config.yaml, or OpenSfM reconstruction.json")
      ->required();
  o->add_option("--poses", ortho.poses,
                "exterior parameters: xyz_opk / lla_rpy CSV (orthority), or reconstruction.json")
      ->required();
  o->add_option("--pose-crs", ortho.pose_crs,
                "world CRS of the poses (default: .prj sidecar, else the UTM zone)");
  o->add_option("--dem", ortho.dem, "DEM/DSM GeoTIFF, heights in the poses' vertical datum")
      ->required();
  o->add_option("--out", ortho.out, "output GeoTIFF (a directory for several images)")->required();
  o->add_option("--crs", ortho.crs, "output CRS (default: the poses' CRS)");
  o->add_option("--gsd", ortho.gsd, "output pixel size, CRS units (default: the photo's GSD)");
  o->add_option("--interp", ortho.interp, "linear (default) or cubic");
  o->add_option("--map", ortho.map, "also import the ortho into this map (created if missing)");
  o->add_flag("--import-dem", ortho.import_dem, "with --map: import the DEM too");
  o->add_option("--vertical", ortho.vertical,
                "vertical datum of pose z and DEM heights: ellipsoidal (default) or egm96 "
                "(converted to ellipsoidal with the EGM96 grid)");

  LocalizeArgs loc;
  CLI::App* l = app.add_subcommand("localize", "register photos with the engine and the SIFT baseline");
  l->add_option("--map", loc.map, "map (SQLite) with ortho tiles (+ DEM)")->required();
  l->add_option("--photos", loc.photos, "photo files or directories")->required();
  l->add_option("--cameras", loc.cameras, "interior parameters (as orthorectify)");
  l->add_option("--poses", loc.poses, "known poses = truth (as orthorectify)");
  l->add_option("--pose-crs", loc.pose_crs, "world CRS of the poses");
  l->add_option("--vertical", loc.vertical, "vertical datum of pose z: ellipsoidal or egm96");
  l->add_option("--out", loc.out, "output directory (localize.csv, .geojson, summary.json)")
      ->required();
  l->add_option("--prior-sigma-m", loc.prior_sigma, "1-sigma of the horizontal prior (10)");
  l->add_option("--prior-offset-m", loc.prior_offset,
                "prior displaced from the truth by this distance, seeded direction (0)");
  l->add_option("--attitude", loc.attitude, "attitude prior for the engine: known (truth + seeded error of the sigmas, default), "
                "exact (the truth) or none");
  l->add_option("--tilt-sigma-deg", loc.tilt_sigma, "attitude prior tilt 1-sigma (2)");
  l->add_option("--yaw-sigma-deg", loc.yaw_sigma, "attitude prior yaw 1-sigma (10)");
  l->add_option("--wrong-place", loc.wrong_place, "wrong-place trials per photo (0)");
  l->add_option("--wrong-shift-m", loc.wrong_shift, "MIN,MAX prior shift of a trial (50,500)")
      ->delimiter(',')
      ->expected(2);
  l->add_option("--seed", loc.seed, "RNG seed (1)");
  l->add_option("--config", loc.config,
                "server YAML (geoloc-server --dump-config): the engine runs with its ortho.* section");
  l->add_option("--set", loc.set,
                "KEY=VALUE server option on top of --config, repeatable (ortho.min_inliers=10)");
  l->add_flag("--engine-only", loc.engine_only, "skip the baseline");
  l->add_flag("--baseline-only", loc.baseline_only, "skip the engine");

  std::string import_dir, import_out;
  PhotoImportOptions import_options;
  CLI::App* im = app.add_subcommand("import", "a folder of geotagged JPEGs -> a flight directory");
  im->add_option("photos", import_dir, "folder of .jpg photos (EXIF GPS, DJI XMP)")->required();
  im->add_option("--out", import_out, "flight directory to create")->required();
  im->add_option("--camera", import_options.camera_yaml, "camera.yaml to use instead of EXIF");
  im->add_option("--horizontal-sigma-m", import_options.horizontal_sigma_m, "GNSS 1-sigma (5)");
  im->add_option("--vertical-sigma-m", import_options.vertical_sigma_m, "GNSS 1-sigma (10)");
  im->add_option("--tilt-sigma-deg", import_options.tilt_sigma_deg, "gimbal pitch/roll (2)");
  im->add_option("--yaw-sigma-deg", import_options.yaw_sigma_deg, "gimbal yaw (30)");

  std::string sv_dir, sv_csv;
  StreetViewPhotoOptions sv_options;
  CLI::App* sv = app.add_subcommand(
      "streetview", "a folder of geotagged street photos -> a CSV for geoloc-map import-streetview");
  sv->add_option("photos", sv_dir, "folder of .jpg photos (EXIF GPS + GPSImgDirection, DJI XMP)")
      ->required();
  sv->add_option("--out", sv_csv, "street-view CSV to write (image paths relative to it)")
      ->required();
  sv->add_flag("--accept-magnetic-heading", sv_options.accept_magnetic_heading,
               "use a magnetic GPSImgDirection (ref M) as the heading");
  sv->add_option("--default-height-m", sv_options.default_height_m,
                 "ellipsoidal height for photos without a GPS altitude (default: leave them out)");

  app.name("geoloc-photos");
  cli::AddVersionFlags(app);
  std::vector<std::string> args(argv + 1, argv + argc);
  if (const std::optional<int> exit = cli::Parse(app, args, std::cout, std::cerr)) return *exit;
  absl::Status status;
  if (o->parsed()) status = RunOrthorectify(ortho);
  if (l->parsed()) status = RunLocalizeCommand(loc);
  if (im->parsed()) {
    auto report = ImportPhotoSet(import_dir, import_out, import_options);
    if (report.ok()) {
      std::fprintf(stdout,
                   "%s: %d photos, %d with GPS (heights: EXIF GPSAltitude + EGM96 = ellipsoidal), "
                   "%d with gimbal attitude; camera from %s\n",
                   import_out.c_str(), report->photos, report->with_gps, report->with_gimbal,
                   report->camera_source.c_str());
    }
    status = report.status();
  }
  if (sv->parsed()) {
    auto report = WriteStreetViewCsvFromPhotos(sv_dir, sv_csv, sv_options);
    if (report.ok()) {
      std::fprintf(stdout, "%s: %d of %d photos\n", sv_csv.c_str(), report->written,
                   report->photos);
      for (const std::string& s : report->skipped) std::fprintf(stdout, "  left out: %s\n", s.c_str());
    }
    status = report.status();
  }
  if (!status.ok()) return cli::Fail(std::cerr, "geoloc-photos", status);
  return 0;
}

}  // namespace geoloc
