// WriteWorld: world.json, ortho tiles, DEM, markers, landmarks, street view.
#include "tests/sim/world_writer.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <chrono>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geo/crs_transform.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "tests/sim/geotiff.h"
#include "tests/sim/ground_shader.h"
#include "tests/sim/json_writer.h"
#include "tests/sim/pose_util.h"
#include "tests/sim/random.h"
#include "tests/sim/renderer.h"

namespace geoloc::sim {
namespace fs = std::filesystem;

UtmPixelToEnu::UtmPixelToEnu(const World& w, double e0, double n0, double gsd, int width,
                             int height, int step)
    : step_(step), nx_(width / step + 2), ny_(height / step + 2) {
  nodes_.resize(static_cast<size_t>(nx_) * ny_);
  for (int j = 0; j < ny_; ++j) {
    for (int i = 0; i < nx_; ++i) {
      UtmPoint u{w.utm_zone, w.utm_north, e0 + i * step * gsd, n0 - j * step * gsd,
                 w.options.origin.height_m};
      const GeodeticPoint g = FromUtm(u).value();
      nodes_[static_cast<size_t>(j) * nx_ + i] = w.frame.ToEnu(g).head<2>();
    }
  }
}

Eigen::Vector2d UtmPixelToEnu::At(double col, double row) const {
  const double fx = std::clamp(col / step_, 0.0, nx_ - 1.000001);
  const double fy = std::clamp(row / step_, 0.0, ny_ - 1.000001);
  const int i = static_cast<int>(fx), j = static_cast<int>(fy);
  const double ax = fx - i, ay = fy - j;
  const Eigen::Vector2d* r0 = &nodes_[static_cast<size_t>(j) * nx_ + i];
  const Eigen::Vector2d* r1 = r0 + nx_;
  return (1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) + ay * ((1 - ax) * r1[0] + ax * r1[1]);
}

namespace {

struct UtmBox {
  double min_e, max_n, gsd;
  int width, height;
};

UtmBox UtmBounds(const World& w, double margin_m, double gsd) {
  double min_e = 1e18, max_e = -1e18, min_n = 1e18, max_n = -1e18;
  const double h = w.half_m() + margin_m;
  for (int k = 0; k <= 16; ++k) {
    const double s = -h + 2 * h * k / 16.0;
    const Eigen::Vector2d edge[4] = {{s, -h}, {s, h}, {-h, s}, {h, s}};
    for (const Eigen::Vector2d& p : edge) {
      const UtmPoint u = ToUtm(w.frame.ToGeodetic({p.x(), p.y(), 0})).value();
      min_e = std::min(min_e, u.easting_m); max_e = std::max(max_e, u.easting_m);
      min_n = std::min(min_n, u.northing_m); max_n = std::max(max_n, u.northing_m);
    }
  }
  UtmBox b;
  b.gsd = gsd;
  b.min_e = std::floor(min_e / gsd) * gsd;
  b.max_n = std::ceil(max_n / gsd) * gsd;
  b.width = static_cast<int>(std::ceil((max_e - b.min_e) / gsd));
  b.height = static_cast<int>(std::ceil((b.max_n - min_n) / gsd));
  return b;
}

cv::Point2f UtmPixel(const World& w, const UtmBox& box, const Eigen::Vector3d& enu) {
  const UtmPoint u = ToUtm(w.frame.ToGeodetic(enu)).value();
  return cv::Point2f(static_cast<float>((u.easting_m - box.min_e) / box.gsd),
                     static_cast<float>((box.max_n - u.northing_m) / box.gsd));
}

Json Geo(const World& w, const Eigen::Vector3d& enu) {
  const GeodeticPoint g = w.frame.ToGeodetic(enu);
  return {{"latitude_deg", g.latitude_deg},
          {"longitude_deg", g.longitude_deg},
          {"height_m", g.height_m},
          {"enu", {enu.x(), enu.y(), enu.z()}}};
}

// [[latitude_deg, longitude_deg, east_m, north_m], ...] on the terrain.
Json Polygon(const World& w, const std::vector<Eigen::Vector2d>& enu_xy) {
  Json out = Json::array();
  for (const auto& p : enu_xy) {
    const GeodeticPoint g = w.frame.ToGeodetic({p.x(), p.y(), w.terrain.Height(p.x(), p.y())});
    out.push_back({g.latitude_deg, g.longitude_deg, p.x(), p.y()});
  }
  return out;
}

std::string WorldJson(const World& w, const UtmBox& ortho, int tile_px, const UtmBox& dem) {
  const WorldOptions& o = w.options;
  Json j = Json::object();
  j["format"] = "geoloc-sim-world/1";
  j["generator"] = {{"seed", o.seed},
                    {"size_m", o.size_m},
                    {"gsd_m", o.gsd_m},
                    {"origin_latitude_deg", o.origin.latitude_deg},
                    {"origin_longitude_deg", o.origin.longitude_deg},
                    {"origin_height_m", o.origin.height_m},
                    {"relief_m", o.relief_m},
                    {"streetview_spacing_m", o.streetview_spacing_m},
                    {"reference_vehicles_removed", o.reference_vehicles_removed},
                    {"reference_sun_azimuth_deg", o.reference_sun_azimuth_deg},
                    {"reference_sun_elevation_deg", o.reference_sun_elevation_deg},
                    {"reference_shadow_strength", o.reference_shadow_strength}};
  j["origin"] = {{"latitude_deg", o.origin.latitude_deg},
                 {"longitude_deg", o.origin.longitude_deg},
                 {"height_m", o.origin.height_m}};
  j["frame"] = "ENU at origin (GeographicLib LocalCartesian); heights WGS84 ellipsoidal";
  j["utm_zone"] = w.utm_zone;
  j["utm_north"] = w.utm_north;
  j["epsg"] = UtmEpsg(w.utm_zone, w.utm_north);
  j["size_m"] = o.size_m;
  j["city_rotation_deg"] = RadToDeg(w.city_rotation_rad);
  j["ortho"] = {{"gsd_m", ortho.gsd},
                {"min_easting_m", ortho.min_e},
                {"max_northing_m", ortho.max_n},
                {"width_px", ortho.width},
                {"height_px", ortho.height},
                {"tile_px", tile_px},
                {"vehicles", "reference-time parked vehicles painted in"}};
  j["dem"] = {
      {"file", "dem.tif"}, {"spacing_m", dem.gsd}, {"heights", "WGS84 ellipsoidal, metres"}};
  Json& roads_json = j["roads"] = Json::array();
  for (int axis = 0; axis < 2; ++axis) {
    const auto& roads = axis == 0 ? w.roads_x : w.roads_y;
    for (size_t i = 0; i < roads.size(); ++i) {
      const double e = 1.5 * w.half_m();
      const Eigen::Vector2d a = axis == 0 ? Eigen::Vector2d(roads[i].pos_m, -e) : Eigen::Vector2d(-e, roads[i].pos_m);
      const Eigen::Vector2d b = axis == 0 ? Eigen::Vector2d(roads[i].pos_m, e) : Eigen::Vector2d(e, roads[i].pos_m);
      roads_json.push_back({{"id", static_cast<int>(axis * 1000 + i)},
                            {"width_m", roads[i].width_m},
                            {"centerline", Polygon(w, {w.FromCity(a), w.FromCity(b)})}});
    }
  }
  Json& areas = j["areas"] = Json::array();
  for (const Block& b : w.blocks) {
    if (b.type == BlockType::kOutside) continue;
    areas.push_back(
        {{"type", BlockTypeName(b.type)},
         {"polygon",
          Polygon(w, {w.FromCity(b.min_city), w.FromCity({b.max_city.x(), b.min_city.y()}),
                      w.FromCity(b.max_city), w.FromCity({b.min_city.x(), b.max_city.y()})})}});
  }
  static const char* roofs[] = {"gravel", "tiles", "membrane", "green", "helipad"};
  Json& buildings = j["buildings"] = Json::array();
  for (const Building& b : w.buildings) {
    const auto fp = w.Footprint(b);
    const Eigen::Vector2d c = w.FromCity(0.5 * (b.min_city + b.max_city));
    buildings.push_back(
        {{"id", b.id},
         {"height_m", b.height_m},
         {"ground_height_m", w.frame.ToGeodetic({c.x(), c.y(), b.top_z - b.height_m}).height_m},
         {"roof_height_m", w.frame.ToGeodetic({c.x(), c.y(), b.top_z}).height_m},
         {"roof", roofs[static_cast<int>(b.roof)]},
         {"shops", b.shops},
         {"footprint", Polygon(w, {fp.begin(), fp.end()})}});
  }
  Json& vehicles = j["vehicles"] = Json::array();
  for (const Vehicle& v : w.vehicles) {
    if (!w.InWorld(v.start_xy, 90) && !v.moving) continue;
    Json vj = {{"id", v.id},
               {"class_name", v.class_name},
               {"moving", v.moving},
               {"in_reference", v.in_reference},
               {"length_m", v.length_m},
               {"width_m", v.width_m},
               {"height_m", v.height_m},
               {"heading_deg", RadToDeg(YawOfDirection(v.dir))}};
    vj[v.moving ? "track_start" : "position"] =
        Geo(w, {v.start_xy.x(), v.start_xy.y(), w.terrain.Height(v.start_xy.x(), v.start_xy.y())});
    if (v.moving) {
      vj["speed_mps"] = v.speed_mps;
      vj["track_length_m"] = v.track_length_m;
      vj["phase_m"] = v.phase_m;
      vj["motion"] = "position(t) = track_start + dir * fmod(phase + speed * t, length)";
    }
    vehicles.push_back(std::move(vj));
  }
  Json& markers = j["markers"] = Json::array();
  for (const Marker& m : w.markers) {
    markers.push_back({{"id", m.id},
                       {"dictionary", "DICT_4X4_50"},
                       {"size_m", m.size_m},
                       {"role", m.role},
                       {"yaw_deg_ccw_from_east", RadToDeg(m.yaw_rad)},
                       {"center", Geo(w, m.center_enu)}});
  }
  Json& landmarks = j["landmarks"] = Json::array();
  for (const Landmark& l : w.landmarks) {
    landmarks.push_back({{"id", l.id},
                         {"name", l.name},
                         {"kind", l.kind},
                         {"radius_m", l.radius_m},
                         {"template", "landmarks/" + l.name + ".png"},
                         {"center", Geo(w, l.center_enu)}});
  }
  return DumpJson(j, 2);
}

absl::Status WriteText(const fs::path& path, const std::string& text) {
  return WriteTextFile(path.string(), text);
}

double SurfaceZ(const World& w, const Eigen::Vector2d& p) {
  for (const Building& b : w.buildings) {
    const Eigen::Vector2d c = w.ToCity(p);
    if (c.x() >= b.min_city.x() && c.x() <= b.max_city.x() && c.y() >= b.min_city.y() &&
        c.y() <= b.max_city.y())
      return b.top_z;
  }
  return w.terrain.Height(p.x(), p.y());
}

absl::Status WriteStreetView(const World& w, const fs::path& dir, const WorldWriteOptions& o) {
  fs::create_directories(dir / "streetview");
  Scene scene(w, ReferenceStyle(w.options), w.options.gsd_m, 60);
  scene.SetVehicles(0, /*reference=*/true);
  CameraModel cam;
  cam.width = o.streetview_width;
  cam.height = o.streetview_height;
  cam.fx = cam.fy = 0.55 * cam.width;
  cam.cx = 0.5 * cam.width - 0.5;
  cam.cy = 0.5 * cam.height - 0.5;
  RenderOptions ro;
  ro.supersample = o.supersample;
  ro.adaptive = o.adaptive_antialiasing;
  Rng rng(w.options.seed * 31 + 7);
  std::string csv = "name,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz,fx,fy,cx,cy,width,height\n";
  // The views' poses first (the random draws in their fixed order), then the renders, with a
  // progress line: a 1.5 km world has about 1,100 views.
  std::vector<Rigid3d> views;
  const double spacing = w.options.streetview_spacing_m;
  for (int axis = 0; axis < 2; ++axis) {
    for (const Road& road : axis == 0 ? w.roads_x : w.roads_y) {
      const Eigen::Vector2d along = axis == 0 ? Eigen::Vector2d(0, 1) : Eigen::Vector2d(1, 0);
      const Eigen::Vector2d across(along.y(), -along.x());
      for (double s = -1.5 * w.half_m(); s <= 1.5 * w.half_m(); s += spacing) {
        const Eigen::Vector2d c = (axis == 0 ? Eigen::Vector2d(road.pos_m, s) : Eigen::Vector2d(s, road.pos_m)) +
                                  rng.Uniform(-0.2, 0.2) * road.width_m * across;
        const Eigen::Vector2d p = w.FromCity(c);
        const double sign = rng.Bernoulli(0.5) ? 1 : -1;
        const double jitter = rng.Uniform(-0.5, 0.5);
        if (!w.InWorld(p, -10)) continue;
        const Eigen::Vector2d heading = w.FromCity(sign * along);
        const double yaw = YawOfDirection(heading) + jitter;
        Rigid3d& enu_from_cam = views.emplace_back();
        enu_from_cam.rotation = Eigen::Quaterniond(EnuFromBody(0, 0, yaw) * BodyFromCam(DegToRad(3)));
        enu_from_cam.translation = Eigen::Vector3d(p.x(), p.y(), w.terrain.Height(p.x(), p.y()) + 2.5);
      }
    }
  }
  // Render in parallel over views (each render single-threaded: no per-row fork/join, and the
  // JPEG encoding overlaps the ray casting); every view is a pure function of its pose, and
  // the CSV is assembled in view order, so the output does not depend on the thread count.
  RenderOptions ro1 = ro;
  ro1.threads = 1;
  const Renderer single(cam, ro1);
  int threads = o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, std::max(1, static_cast<int>(views.size())));
  std::vector<std::string> lines(views.size());
  std::vector<std::string> errors(views.size());
  std::atomic<size_t> next{0};
  std::mutex progress_mutex;
  size_t done = 0;
  const auto begin = std::chrono::steady_clock::now();
  auto last_report = begin;
  auto work = [&] {
    for (size_t i = next++; i < views.size(); i = next++) {
      const Rigid3d& enu_from_cam = views[i];
      const cv::Mat img = single.Render(scene, enu_from_cam);
      const std::string name = absl::StrFormat("sv_%06d.jpg", i + 1);
      const std::string path = (dir / "streetview" / name).string();
      if (!cv::imwrite(path, img, {cv::IMWRITE_JPEG_QUALITY, o.jpeg_quality})) {
        errors[i] = "cannot write " + path;
      }
      const GeodeticPoint g = w.frame.ToGeodetic(enu_from_cam.translation);
      const Eigen::Quaterniond& q = enu_from_cam.rotation;
      lines[i] = absl::StrFormat("%s,%.9f,%.9f,%.3f,%.9f,%.9f,%.9f,%.9f,%.4f,%.4f,%.4f,%.4f,%d,%d\n",
                                 name, g.latitude_deg, g.longitude_deg, g.height_m, q.w(), q.x(),
                                 q.y(), q.z(), cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height);
      std::lock_guard<std::mutex> lock(progress_mutex);
      ++done;
      const auto now = std::chrono::steady_clock::now();
      if (o.progress && (now - last_report > std::chrono::seconds(5) || done == views.size())) {
        last_report = now;
        const double elapsed = std::chrono::duration<double>(now - begin).count();
        std::fprintf(stderr, "street views: %zu / %zu rendered (%d threads), %.0f s, about %.0f s left\n",
                     done, views.size(), threads, elapsed,
                     elapsed / done * (views.size() - done));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  for (size_t i = 0; i < views.size(); ++i) {
    if (!errors[i].empty()) return absl::InternalError(errors[i]);
    csv += lines[i];
  }
  return WriteText(dir / "streetview.csv", csv);
}

}  // namespace

absl::Status WriteWorld(const World& w, const std::string& dir_str, const WorldWriteOptions& o) {
  const fs::path dir(dir_str);
  std::error_code ec;
  fs::create_directories(dir / "ortho", ec);
  fs::create_directories(dir / "landmarks", ec);
  if (ec) return absl::InternalError("cannot create " + dir_str + ": " + ec.message());
  const int epsg = UtmEpsg(w.utm_zone, w.utm_north);
  // Orthophoto mosaic in UTM: ShadeGround at every pixel centre, reference vehicles on top.
  const UtmBox box = UtmBounds(w, 0, w.options.gsd_m);
  const UtmPixelToEnu to_enu(w, box.min_e, box.max_n, box.gsd, box.width, box.height);
  cv::Mat mosaic(box.height, box.width, CV_8UC3);
  const GroundStyle reference_style = ReferenceStyle(w.options);
  {
    const int threads = std::max(1u, std::thread::hardware_concurrency());
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (int r = t; r < box.height; r += threads) {
          cv::Vec3b* row = mosaic.ptr<cv::Vec3b>(r);
          for (int c = 0; c < box.width; ++c) {
            const Eigen::Vector2d p = to_enu.At(c + 0.5, r + 0.5);
            const cv::Vec3f v = ShadeGround(w, p.x(), p.y(), reference_style);
            row[c] = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]),
                               cv::saturate_cast<uchar>(v[2]));
          }
        }
      });
    }
    for (auto& th : pool) th.join();
  }
  for (const Vehicle& v : w.vehicles) {
    if (v.moving || !v.in_reference || !w.InWorld(v.start_xy, 0)) continue;
    const Eigen::Vector2d f = 0.5 * v.length_m * v.dir, s(-0.5 * v.width_m * v.dir.y(), 0.5 * v.width_m * v.dir.x());
    auto quad = [&](double a0, double a1) {
      std::vector<cv::Point> pts;
      const Eigen::Vector2d corners[4] = {v.start_xy + a0 * f + s, v.start_xy + a1 * f + s,
                                          v.start_xy + a1 * f - s, v.start_xy + a0 * f - s};
      for (const Eigen::Vector2d& q : corners) {
        const cv::Point2f px = UtmPixel(w, box, {q.x(), q.y(), 0});
        pts.emplace_back(cvRound(px.x * 16 - 8), cvRound(px.y * 16 - 8));
      }
      return pts;
    };
    cv::fillConvexPoly(mosaic, quad(-1, 1), cv::Scalar(v.colour_bgr[0], v.colour_bgr[1], v.colour_bgr[2]), cv::LINE_AA, 4);
    cv::fillConvexPoly(mosaic, quad(0.2, 0.6), cv::Scalar(45, 40, 40), cv::LINE_AA, 4);
  }
  for (int ty = 0; ty * o.tile_px < box.height; ++ty) {
    for (int tx = 0; tx * o.tile_px < box.width; ++tx) {
      const cv::Rect roi(tx * o.tile_px, ty * o.tile_px, std::min(o.tile_px, box.width - tx * o.tile_px),
                         std::min(o.tile_px, box.height - ty * o.tile_px));
      const GeoTransform gt = {box.min_e + roi.x * box.gsd, box.gsd, 0, box.max_n - roi.y * box.gsd, 0, -box.gsd};
      GEOLOC_RETURN_IF_ERROR(WriteGeoTiff((dir / "ortho" / absl::StrFormat("tile_r%02d_c%02d.tif", ty, tx)).string(),
                                          mosaic(roi), gt, epsg));
    }
  }
  // DEM of the terrain (ellipsoidal heights) at dem_spacing_m posting.
  const UtmBox dem_box = UtmBounds(w, 20, o.dem_spacing_m);
  const UtmPixelToEnu dem_enu(w, dem_box.min_e, dem_box.max_n, dem_box.gsd, dem_box.width, dem_box.height);
  cv::Mat dem(dem_box.height, dem_box.width, CV_32FC1);
  for (int r = 0; r < dem.rows; ++r) {
    for (int c = 0; c < dem.cols; ++c) {
      const Eigen::Vector2d p = dem_enu.At(c + 0.5, r + 0.5);
      dem.at<float>(r, c) = static_cast<float>(
          w.frame.ToGeodetic({p.x(), p.y(), w.terrain.Height(p.x(), p.y())}).height_m);
    }
  }
  GEOLOC_RETURN_IF_ERROR(WriteGeoTiff((dir / "dem.tif").string(), dem,
                                      {dem_box.min_e, dem_box.gsd, 0, dem_box.max_n, 0, -dem_box.gsd}, epsg));
  // Markers.
  std::string markers = "dictionary,marker_id,size_m,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz\n";
  for (const Marker& m : w.markers) {
    const GeodeticPoint g = w.frame.ToGeodetic(m.center_enu);
    const Eigen::Quaterniond q(Eigen::AngleAxisd(m.yaw_rad, Eigen::Vector3d::UnitZ()));
    absl::StrAppendFormat(&markers, "DICT_4X4_50,%d,%.3f,%.9f,%.9f,%.4f,%.9f,%.9f,%.9f,%.9f\n", m.id,
                          m.size_m, g.latitude_deg, g.longitude_deg, g.height_m, q.w(), q.x(), q.y(), q.z());
  }
  GEOLOC_RETURN_IF_ERROR(WriteText(dir / "markers.csv", markers));
  // Landmark templates cut from the orthophoto, GCPs on a 3x3 grid of template pixels.
  std::string gcps = "landmark,u_px,v_px,latitude_deg,longitude_deg,height_m\n";
  for (const Landmark& l : w.landmarks) {
    const cv::Point2f c = UtmPixel(w, box, {l.center_enu.x(), l.center_enu.y(), 0});
    const int half = static_cast<int>(std::ceil((l.radius_m + 8) / box.gsd));
    cv::Rect roi(cvRound(c.x) - half, cvRound(c.y) - half, 2 * half, 2 * half);
    roi &= cv::Rect(0, 0, box.width, box.height);
    if (roi.area() == 0) continue;
    cv::imwrite((dir / "landmarks" / (l.name + ".png")).string(), mosaic(roi));
    for (double fy : {0.15, 0.5, 0.85}) {
      for (double fx : {0.15, 0.5, 0.85}) {
        const double u = fx * roi.width, v = fy * roi.height;
        UtmPoint up{w.utm_zone, w.utm_north, box.min_e + (roi.x + u) * box.gsd,
                    box.max_n - (roi.y + v) * box.gsd, 0};
        GEOLOC_ASSIGN_OR_RETURN(GeodeticPoint g, FromUtm(up));
        const Eigen::Vector3d e = w.frame.ToEnu(g);
        g.height_m = w.frame.ToGeodetic({e.x(), e.y(), SurfaceZ(w, e.head<2>())}).height_m;
        absl::StrAppendFormat(&gcps, "%s,%.3f,%.3f,%.9f,%.9f,%.3f\n", CsvEscape(l.name), u, v,
                              g.latitude_deg, g.longitude_deg, g.height_m);
      }
    }
  }
  GEOLOC_RETURN_IF_ERROR(WriteText(dir / "landmarks_gcp.csv", gcps));
  if (w.options.streetview_spacing_m > 0) GEOLOC_RETURN_IF_ERROR(WriteStreetView(w, dir, o));
  return WriteText(dir / "world.json", WorldJson(w, box, o.tile_px, dem_box));
}

absl::StatusOr<WorldOptions> ReadWorldOptions(const std::string& world_dir) {
  const std::string path = (fs::path(world_dir) / "world.json").string();
  GEOLOC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path));
  try {
    const Json root = Json::parse(text);
    if (!root.contains("generator")) {
      return absl::InvalidArgumentError(path + " has no generator object");
    }
    const Json& g = root.at("generator");
    WorldOptions o;
    o.seed = g.at("seed").get<uint64_t>();
    o.size_m = g.at("size_m").get<double>();
    o.gsd_m = g.at("gsd_m").get<double>();
    o.origin = {g.at("origin_latitude_deg").get<double>(),
                g.at("origin_longitude_deg").get<double>(), g.at("origin_height_m").get<double>()};
    o.relief_m = g.at("relief_m").get<double>();
    o.streetview_spacing_m = g.at("streetview_spacing_m").get<double>();
    o.reference_vehicles_removed = g.at("reference_vehicles_removed").get<double>();
    // Worlds written before shadows existed have none.
    o.reference_sun_azimuth_deg = g.value("reference_sun_azimuth_deg", 180.0);
    o.reference_sun_elevation_deg = g.value("reference_sun_elevation_deg", 45.0);
    o.reference_shadow_strength = g.value("reference_shadow_strength", 0.0);
    GEOLOC_RETURN_IF_ERROR(o.Validate());
    return o;
  } catch (const Json::exception& e) {
    // parse_error, missing key (out_of_range) or wrong type (type_error), with nlohmann's detail.
    return absl::InvalidArgumentError(absl::StrCat("cannot read ", path, ": ", e.what()));
  }
}

}  // namespace geoloc::sim
