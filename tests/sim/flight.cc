// RunFlight: trajectory -> render -> VO / GNSS / attitude / detections / map points -> files.
#include "tests/sim/flight.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_format.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "tests/sim/json_writer.h"
#include "tests/sim/map_point_sim.h"
#include "tests/sim/pose_util.h"
#include "tests/sim/renderer.h"
#include "tests/sim/trajectory.h"

namespace geoloc::sim {
namespace fs = std::filesystem;

absl::Status FlightOptions::Validate() const {
  if (out_dir.empty()) return absl::InvalidArgumentError("flight needs an output directory");
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    return absl::InvalidArgumentError("image size out of range");
  if (supersample < 1 || supersample > 8) return absl::InvalidArgumentError("supersample in [1, 8]");
  if (max_frames < 0) return absl::InvalidArgumentError("frames must be >= 0");
  GEOLOC_RETURN_IF_ERROR(appearance.Validate());
  GEOLOC_RETURN_IF_ERROR(vo.Validate());
  GEOLOC_RETURN_IF_ERROR(gnss.Validate());
  return detections.Validate();
}

void ApplyProfileDefaults(FlightOptions* o) {
  if (o->profile == "street") {
    o->vo.resets_per_km = 0.5;
  } else if (o->profile == "long") {
    o->vo.resets_per_km = 0.4;
    o->gnss.denied = {{120, 220}};
  } else if (o->profile == "transit") {
    o->gnss.denied = {{8, 1000000}};
  } else if (o->profile == "markers") {
    o->vo.scale_drift_pct_per_100m = 1.0;
  }
}

namespace {

absl::Status Write(const fs::path& p, const std::string& s) { return WriteTextFile(p.string(), s); }

std::string FlightJson(const FlightOptions& o, const ProfileInfo& info, int frames,
                       const VoTrack& vo, const World& w) {
  Json j = {{"format", "geoloc-sim-flight/1"},
            {"profile", o.profile},
            {"seed", o.seed},
            {"world", o.world_dir},
            {"world_seed", w.options.seed},
            {"frames", frames},
            {"frame_interval_s", info.frame_interval_s},
            {"speed_mps", info.speed_mps},
            {"camera_tilt_deg_below_horizon", info.tilt_deg},
            {"nominal_agl_m", info.nominal_agl_m},
            {"path_length_m", info.length_m},
            {"images", o.render},
            {"body_axes",
             "x forward, y right, z down; attitude aerospace ZYX, yaw clockwise from north"}};
  Json segments = Json::array();
  for (const VoSegment& s : vo.segments) {
    const Eigen::Quaterniond& q = s.vo_from_enu.rotation;
    const Eigen::Vector3d& t = s.vo_from_enu.translation;
    segments.push_back({{"first_frame", s.first_frame},
                        {"initial_scale", s.vo_from_enu.scale},
                        {"drift_sign", s.drift_sign},
                        {"vo_from_enu_q_wxyz", {q.w(), q.x(), q.y(), q.z()}},
                        {"vo_from_enu_t", {t.x(), t.y(), t.z()}}});
  }
  j["vo"] = {{"scale_drift_pct_per_100m", o.vo.scale_drift_pct_per_100m},
             {"scale_walk_pct_per_sqrt100m", o.vo.scale_walk_pct_per_sqrt100m},
             {"rotation_walk_deg_per_sqrt100m", o.vo.rotation_walk_deg_per_sqrt100m},
             {"translation_noise", o.vo.translation_noise},
             {"resets_per_km", o.vo.resets_per_km},
             {"segments", std::move(segments)}};
  Json denied = Json::array();
  for (const auto& [first, last] : o.gnss.denied) denied.push_back({first, last});
  j["gnss"] = {{"mode", o.gnss.mode},
               {"horizontal_noise_m", o.gnss.horizontal_noise_m},
               {"horizontal_bias_m", o.gnss.horizontal_bias_m},
               {"vertical_noise_m", o.gnss.vertical_noise_m},
               {"vertical_bias_m", o.gnss.vertical_bias_m},
               {"fault_max_m", o.gnss.fault_max_m},
               {"dropout_probability", o.gnss.dropout_probability},
               {"denied_frames", std::move(denied)}};
  const AppearanceOptions& a = o.appearance;
  j["appearance"] = {{"season", a.season},
                     {"gain", a.gain},
                     {"gamma", a.gamma},
                     {"blue_gain", a.blue_gain},
                     {"green_gain", a.green_gain},
                     {"red_gain", a.red_gain},
                     {"blur_sigma_px", a.blur_sigma_px},
                     {"noise_sigma", a.noise_sigma},
                     {"jpeg_quality", a.jpeg_quality},
                     {"colour_matrix", a.colour_matrix},
                     {"sun_azimuth_deg", a.sun_azimuth_deg},
                     {"sun_elevation_deg", a.sun_elevation_deg},
                     {"shadow_strength", a.shadow_strength}};
  j["detections"] = {{"box_sigma_px", o.detections.box_sigma_px},
                     {"miss_probability", o.detections.miss_probability},
                     {"false_positives_per_frame", o.detections.false_positives_per_frame}};
  return DumpJson(j, 2);
}

}  // namespace

absl::Status RunFlight(const World& w, const FlightOptions& o) {
  GEOLOC_RETURN_IF_ERROR(o.Validate());
  ProfileInfo info;
  GEOLOC_ASSIGN_OR_RETURN(std::vector<FlightPose> poses,
                          MakeTrajectory(w, o.profile, o.seed, o.max_frames, &info));
  const fs::path dir(o.out_dir);
  std::error_code ec;
  fs::create_directories(dir / "frames", ec);
  if (ec) return absl::InternalError("cannot create " + o.out_dir);
  Rng rng(o.seed * 0x9E3779B97F4A7C15ull + 12345);
  Rng vo_rng = rng.Fork(1), gnss_rng = rng.Fork(2), det_rng = rng.Fork(3), mp_rng = rng.Fork(4),
      img_rng = rng.Fork(5), att_rng = rng.Fork(6);
  const CameraModel cam = CameraModel::Default(o.width, o.height);
  GEOLOC_RETURN_IF_ERROR(Write(dir / "camera.yaml", cam.ToYaml()));
  std::vector<Rigid3d> truth;
  std::vector<double> times;
  for (const FlightPose& p : poses) { truth.push_back(p.enu_from_cam); times.push_back(p.t_s); }
  const VoTrack vo = SimulateVo(truth, o.vo, vo_rng);
  // Ground texture margin: oblique views at the edges see beyond the world.
  GroundStyle style;
  style.season = o.appearance.season;
  style.sun = {o.appearance.sun_azimuth_deg, o.appearance.sun_elevation_deg,
               o.appearance.shadow_strength};
  Scene scene(w, style, w.options.gsd_m, 100, o.render);
  RenderOptions ro;
  ro.supersample = o.supersample;
  std::unique_ptr<Renderer> renderer;
  if (o.render) renderer = std::make_unique<Renderer>(cam, ro);
  std::string vo_csv = "# t tx ty tz qx qy qz qw segment  (vo_from_cam, TUM order; arbitrary scale)\n";
  std::string gt_csv = "t,seq,latitude_deg,longitude_deg,height_m,east_m,north_m,up_m,qw,qx,qy,qz,agl_m\n";
  std::string att_csv = "t,roll_deg,pitch_deg,yaw_deg,sigma_deg\n";
  std::string det_csv = "t,track_id,class_name,x_min,y_min,x_max,y_max,score\n";
  std::string mp_csv = "t,point_id,x,y,z,u,v\n";
  std::map<int, std::vector<int>> seen_frames;  // vehicle index -> frames visible
  int next_false_id = 100000;
  MapPointOptions mp_options;
  mp_options.per_frame = o.map_points_per_frame;
  mp_options.sigma_px = o.map_point_sigma_px;
  MapPointSimulator map_points(cam, mp_options, mp_rng);
  for (size_t i = 0; i < poses.size(); ++i) {
    const FlightPose& p = poses[i];
    const Rigid3d& pose = p.enu_from_cam;
    scene.SetVehicles(p.t_s, false);
    if (renderer) {
      cv::Mat img = renderer->Render(scene, pose);
      ApplyPostEffects(o.appearance, img_rng, &img);
      const std::string name = absl::StrFormat("%06d.jpg", i + 1);
      if (!cv::imwrite((dir / "frames" / name).string(), img, {cv::IMWRITE_JPEG_QUALITY, o.appearance.jpeg_quality}))
        return absl::InternalError("cannot write frame " + name);
    }
    const Rigid3d& v = vo.vo_from_cam[i];
    absl::StrAppendFormat(&vo_csv, "%.3f %.6f %.6f %.6f %.9f %.9f %.9f %.9f %d\n", p.t_s, v.translation.x(),
                          v.translation.y(), v.translation.z(), v.rotation.x(), v.rotation.y(),
                          v.rotation.z(), v.rotation.w(), vo.segment[i]);
    const GeodeticPoint g = w.frame.ToGeodetic(pose.translation);
    const Eigen::Quaterniond& q = pose.rotation;
    absl::StrAppendFormat(&gt_csv, "%.3f,%d,%.9f,%.9f,%.4f,%.4f,%.4f,%.4f,%.9f,%.9f,%.9f,%.9f,%.3f\n", p.t_s,
                          static_cast<int>(i + 1), g.latitude_deg, g.longitude_deg, g.height_m,
                          pose.translation.x(), pose.translation.y(), pose.translation.z(), q.w(), q.x(),
                          q.y(), q.z(), p.agl_m);
    const double s = o.attitude_sigma_deg;
    double yaw = RadToDeg(p.attitude_rad.z()) + att_rng.Normal(0, s);
    yaw = std::fmod(yaw + 360.0, 360.0);
    absl::StrAppendFormat(&att_csv, "%.3f,%.4f,%.4f,%.4f,%.3f\n", p.t_s,
                          RadToDeg(p.attitude_rad.x()) + att_rng.Normal(0, s),
                          RadToDeg(p.attitude_rad.y()) + att_rng.Normal(0, s), yaw, s);
    std::vector<int> visible;
    for (const Detection& d : SimulateDetections(scene, cam, pose, o.detections, det_rng, &next_false_id, &visible)) {
      absl::StrAppendFormat(&det_csv, "%.3f,%d,%s,%.2f,%.2f,%.2f,%.2f,%.3f\n", p.t_s, d.track_id,
                            CsvEscape(d.class_name), d.box.x, d.box.y, d.box.x + d.box.width,
                            d.box.y + d.box.height, d.score);
    }
    for (int vi : visible) seen_frames[vi].push_back(static_cast<int>(i));
    // Map points: tracked across keyframes (tests/sim/map_point_sim.h).
    map_points.AddFrame(static_cast<int>(i), pose, vo.segment[i], scene);
  }
  map_points.Finish(vo, truth);
  for (const MapPointObservationSim& ob : map_points.observations()) {
    const SimMapPoint& mp = map_points.points()[ob.point];
    absl::StrAppendFormat(&mp_csv, "%.3f,%d,%.6f,%.6f,%.6f,%.3f,%.3f\n", poses[ob.frame].t_s, mp.id,
                          mp.in_vo.x(), mp.in_vo.y(), mp.in_vo.z(), ob.pixel.x(), ob.pixel.y());
  }
  // GNSS.
  std::vector<Eigen::Vector3d> truth_xyz;
  std::string gnss_csv = "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n";
  for (const GnssFix& f : SimulateGnss(times, o.gnss, gnss_rng)) {
    const GeodeticPoint g = w.frame.ToGeodetic(truth[f.frame].translation + f.error_enu);
    absl::StrAppendFormat(&gnss_csv, "%.3f,%.9f,%.9f,%.3f,%.3f,%.3f\n", times[f.frame], g.latitude_deg,
                          g.longitude_deg, g.height_m, o.gnss.ReportedHorizontalSigma(),
                          o.gnss.ReportedVerticalSigma());
  }
  // Object truth: every vehicle seen at least once; moving ones at their middle visible frame.
  std::string obj_csv = "track_id,class_name,latitude_deg,longitude_deg,height_m,east_m,north_m,up_m,moving\n";
  std::string tracks_csv = "t,track_id,latitude_deg,longitude_deg,height_m,east_m,north_m\n";
  auto ground_point = [&](const Vehicle& v, double t) {
    Eigen::Vector2d xy;
    double yaw;
    v.PoseAt(t, &xy, &yaw);
    return Eigen::Vector3d(xy.x(), xy.y(), w.terrain.Height(xy.x(), xy.y()));
  };
  for (const auto& [vi, frames] : seen_frames) {
    const Vehicle& v = w.vehicles[vi];
    const Eigen::Vector3d e = ground_point(v, times[frames[frames.size() / 2]]);
    const GeodeticPoint g = w.frame.ToGeodetic(e);
    absl::StrAppendFormat(&obj_csv, "%d,%s,%.9f,%.9f,%.4f,%.4f,%.4f,%.4f,%d\n", v.id,
                          CsvEscape(v.class_name), g.latitude_deg, g.longitude_deg, g.height_m,
                          e.x(), e.y(), e.z(), v.moving ? 1 : 0);
    if (!v.moving) continue;
    for (int f : frames) {
      const Eigen::Vector3d te = ground_point(v, times[f]);
      const GeodeticPoint tg = w.frame.ToGeodetic(te);
      absl::StrAppendFormat(&tracks_csv, "%.3f,%d,%.9f,%.9f,%.4f,%.4f,%.4f\n", times[f], v.id, tg.latitude_deg,
                            tg.longitude_deg, tg.height_m, te.x(), te.y());
    }
  }
  GEOLOC_RETURN_IF_ERROR(Write(dir / "vo.csv", vo_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "gnss.csv", gnss_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "attitude.csv", att_csv));
  // The camera mount the trajectory used (camera tilted info.tilt_deg below the body x axis), so
  // the client sends body_from_cam and the server turns attitude.csv into camera attitude priors.
  const Eigen::Quaterniond mount(BodyFromCam(DegToRad(info.tilt_deg)));
  GEOLOC_RETURN_IF_ERROR(
      Write(dir / "camera_mount.csv",
            absl::StrFormat("qw,qx,qy,qz\n%.9f,%.9f,%.9f,%.9f\n", mount.w(), mount.x(), mount.y(),
                            mount.z())));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "detections.csv", det_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "map_points.csv", mp_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "groundtruth.csv", gt_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "objects_truth.csv", obj_csv));
  GEOLOC_RETURN_IF_ERROR(Write(dir / "objects_truth_tracks.csv", tracks_csv));
  return Write(dir / "flight.json", FlightJson(o, info, static_cast<int>(poses.size()), vo, w));
}

}  // namespace geoloc::sim
