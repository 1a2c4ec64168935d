#include "tools/posed_frame.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <yaml-cpp/yaml.h>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/geo/crs_transform.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

constexpr double kDeg = M_PI / 180;

absl::StatusOr<std::string> ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Stem(const std::string& name) {
  std::string base = name.substr(name.find_last_of('/') + 1);
  const size_t dot = base.find_last_of('.');
  return dot == std::string::npos ? base : base.substr(0, dot);
}

// Fields of one CSV line: separated by commas or runs of whitespace, quotes (' or ") group.
std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  std::string current;
  char quote = 0;
  bool pending = false;  // a field has started (so "a,,b" keeps the empty one)
  for (char c : line) {
    if (quote) {
      if (c == quote) {
        quote = 0;
      } else {
        current += c;
      }
    } else if (c == '\'' || c == '"') {
      quote = c;
      pending = true;
    } else if (c == ',') {
      fields.push_back(current);
      current.clear();
      pending = false;
    } else if (c == ' ' || c == '\t' || c == '\r') {
      if (!current.empty() || pending) {
        fields.push_back(current);
        current.clear();
        pending = false;
      }
    } else {
      current += c;
      pending = true;
    }
  }
  if (!current.empty() || pending) fields.push_back(current);
  return fields;
}

absl::StatusOr<Eigen::Vector3d> Transform(const std::string& from, const std::string& to,
                                          const Eigen::Vector3d& p) {
  GEOLOC_ASSIGN_OR_RETURN(CrsTransform t, CrsTransform::Create(from, to));
  return t.Forward(p);
}

}  // namespace

Eigen::Matrix3d WorldFromPatb(double omega_deg, double phi_deg, double kappa_deg) {
  return (Eigen::AngleAxisd(omega_deg * kDeg, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(phi_deg * kDeg, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(kappa_deg * kDeg, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

Eigen::Vector3d OpkDeg(const Eigen::Matrix3d& r) {
  return Eigen::Vector3d(std::atan2(-r(1, 2), r(2, 2)), std::asin(std::clamp(r(0, 2), -1.0, 1.0)),
                         std::atan2(-r(0, 1), r(0, 0))) /
         kDeg;
}

Eigen::Matrix3d PatbFromCv() { return Eigen::Vector3d(1, -1, -1).asDiagonal(); }

std::string UtmCrsFor(double latitude_deg, double longitude_deg) {
  const int zone = std::clamp(static_cast<int>(std::floor((longitude_deg + 180) / 6)) + 1, 1, 60);
  return absl::StrCat("EPSG:", UtmEpsg(zone, latitude_deg >= 0));
}

absl::StatusOr<CameraModel> OrthorityCamera(int width, int height, double focal_x, double focal_y,
                                            double sensor_w, double sensor_h, double cx_norm,
                                            double cy_norm, const std::vector<double>& distortion) {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("bad image size ", width, "x", height));
  }
  const double longest = std::max(width, height);
  double fx = 0, fy = 0;
  if (sensor_w > 0 && sensor_h > 0) {
    fx = focal_x * width / sensor_w;
    fy = focal_y * height / sensor_h;
  } else {
    fx = focal_x * longest;
    fy = focal_y * longest;
  }
  CameraModel camera;
  camera.width = width;
  camera.height = height;
  camera.K = cv::Matx33d(fx, 0, (width - 1) / 2.0 + cx_norm * longest, 0, fy,
                         (height - 1) / 2.0 + cy_norm * longest, 0, 0, 1);
  if (!distortion.empty()) camera.dist = cv::Mat(distortion, true).reshape(1, 1);
  GEOLOC_RETURN_IF_ERROR(camera.Validate());
  return camera;
}

absl::StatusOr<std::map<std::string, CameraModel>> ReadInteriorParams(const std::string& path) {
  std::map<std::string, CameraModel> cameras;
  if (absl::EndsWith(path, ".json")) {
    GEOLOC_ASSIGN_OR_RETURN(const std::string text, ReadText(path));
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not JSON"));
    if (j.is_array() && !j.empty() && j[0].contains("cameras")) j = j[0]["cameras"];
    if (!j.is_object()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": no OpenSfM cameras object"));
    }
    for (auto it = j.begin(); it != j.end(); ++it) {
      std::string id = it.key();
      if (absl::StartsWith(id, "v2 ")) id = id.substr(3);
      const nlohmann::json& c = it.value();
      const std::string type = c.value("projection_type", "perspective");
      if (type != "perspective" && type != "brown" && type != "simple_radial" &&
          type != "radial") {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": camera '", id, "' has unsupported projection ", type));
      }
      const double fx = c.contains("focal") ? c.value("focal", 0.0) : c.value("focal_x", 0.0);
      const double fy = c.contains("focal") ? fx : c.value("focal_y", fx);
      std::vector<double> dist;
      if (type == "brown") {
        dist = {c.value("k1", 0.0), c.value("k2", 0.0), c.value("p1", 0.0), c.value("p2", 0.0),
                c.value("k3", 0.0)};
      } else if (c.contains("k1")) {
        dist = {c.value("k1", 0.0), c.value("k2", 0.0), 0, 0};
      }
      auto camera = OrthorityCamera(c.value("width", 0), c.value("height", 0), fx, fy, 0, 0,
                                    c.value("c_x", 0.0), c.value("c_y", 0.0), dist);
      if (!camera.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": camera '", id, "': ", camera.status().message()));
      }
      cameras[id] = *camera;
    }
    return cameras;
  }
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  if (root["camera"]) {  // legacy simple-ortho config.yaml
    YAML::Node flat = root["camera"];
    root = YAML::Node();
    root[flat["name"] ? flat["name"].as<std::string>() : std::string("unknown")] = flat;
  } else if (root.IsMap() && root["type"]) {  // flat orthority file
    YAML::Node flat = root;
    root = YAML::Node();
    root[flat["name"] ? flat["name"].as<std::string>() : std::string("unknown")] = flat;
  }
  if (!root.IsMap()) return absl::InvalidArgumentError(absl::StrCat(path, ": not a YAML map"));
  try {
    for (auto it = root.begin(); it != root.end(); ++it) {
      const std::string id = it->first.as<std::string>();
      const YAML::Node c = it->second;
      if (!c["type"] || !c["im_size"] || !c["focal_len"]) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": camera '", id, "' needs type, im_size and focal_len"));
      }
      const std::string type = absl::AsciiStrToLower(c["type"].as<std::string>());
      double fx = 0, fy = 0;
      if (c["focal_len"].IsSequence()) {
        fx = c["focal_len"][0].as<double>();
        fy = c["focal_len"][1].as<double>();
      } else {
        fx = fy = c["focal_len"].as<double>();
      }
      double sw = 0, sh = 0;
      if (c["sensor_size"]) {
        sw = c["sensor_size"][0].as<double>();
        sh = c["sensor_size"][1].as<double>();
      }
      std::vector<double> dist;
      auto coefficient = [&](const char* key) { return c[key] ? c[key].as<double>() : 0.0; };
      if (type == "brown" || type == "opencv") {
        dist = {coefficient("k1"), coefficient("k2"), coefficient("p1"), coefficient("p2"),
                coefficient("k3")};
        if (type == "opencv" && (c["k4"] || c["k5"] || c["k6"])) {
          for (const char* k : {"k4", "k5", "k6"}) dist.push_back(coefficient(k));
        }
      } else if (type != "pinhole") {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": camera '", id, "' has unsupported type ", type));
      }
      auto camera = OrthorityCamera(c["im_size"][0].as<int>(), c["im_size"][1].as<int>(), fx, fy,
                                    sw, sh, coefficient("cx"), coefficient("cy"), dist);
      if (!camera.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": camera '", id, "': ", camera.status().message()));
      }
      cameras[id] = *camera;
    }
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", e.what()));
  }
  if (cameras.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no camera"));
  return cameras;
}

absl::StatusOr<Rigid3d> WorldFromCamLlaRpy(const GeodeticPoint& lla, double roll_deg,
                                           double pitch_deg, double yaw_deg,
                                           const std::string& crs) {
  GEOLOC_RETURN_IF_ERROR(ValidateGeodetic(lla));
  GEOLOC_ASSIGN_OR_RETURN(CrsTransform t, CrsTransform::Create("EPSG:4979", crs));
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d xyz,
                          t.Forward({lla.longitude_deg, lla.latitude_deg, lla.height_m}));
  // Grid direction of north at the camera, as orthority finds it (central difference).
  constexpr double kDelta = 1e-7;
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d p1, t.Forward({lla.longitude_deg,
                                                               lla.latitude_deg + kDelta,
                                                               lla.height_m}));
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d p2, t.Forward({lla.longitude_deg,
                                                               lla.latitude_deg - kDelta,
                                                               lla.height_m}));
  Eigen::Vector3d x_n = p1 - p2;
  x_n.z() = 0;
  x_n.normalize();
  const Eigen::Vector3d z_n(0, 0, -1);
  Eigen::Matrix3d world_from_ned;
  world_from_ned << x_n, z_n.cross(x_n), z_n;
  const Eigen::Matrix3d ned_from_body =
      (Eigen::AngleAxisd(yaw_deg * kDeg, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(pitch_deg * kDeg, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  const Eigen::Matrix3d body_from_patb =
      (Eigen::Matrix3d() << 0, 1, 0, 1, 0, 0, 0, 0, -1).finished();
  const Eigen::Matrix3d world_from_cv = world_from_ned * ned_from_body * body_from_patb * PatbFromCv();
  return Rigid3d(Eigen::Quaterniond(world_from_cv).normalized(), xyz);
}

absl::StatusOr<std::vector<PosedFrame>> ReadExteriorCsv(const std::string& path,
                                                        const std::string& crs_in) {
  GEOLOC_ASSIGN_OR_RETURN(const std::string text, ReadText(path));
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (absl::StripAsciiWhitespace(line).empty() || line[0] == '#') continue;
    std::vector<std::string> fields = SplitFields(line);
    if (header.empty()) {
      for (std::string& f : fields) f = absl::AsciiStrToLower(f);
      header = fields;
      continue;
    }
    if (fields.size() < header.size()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": ", fields.size(),
                                                     " fields, header has ", header.size()));
    }
    rows.push_back(fields);
  }
  std::map<std::string, int> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = static_cast<int>(i);
  auto has = [&](std::initializer_list<const char*> keys) {
    for (const char* k : keys) {
      if (!col.count(k)) return false;
    }
    return true;
  };
  const bool xyz = has({"x", "y", "z"}), lla = has({"latitude", "longitude", "altitude"});
  const bool opk = has({"omega", "phi", "kappa"}), rpy = has({"roll", "pitch", "yaw"});
  if (!col.count("filename") || !(xyz || lla) || !(opk || rpy)) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": header needs filename, x/y/z or latitude/longitude/altitude, and "
              "omega/phi/kappa or roll/pitch/yaw"));
  }
  if (!(xyz && opk) && !(lla && rpy)) {
    return absl::UnimplementedError(
        absl::StrCat(path, ": only the xyz_opk and lla_rpy formats are supported"));
  }
  std::string crs = crs_in;
  if (crs.empty() && xyz) {
    const std::string prj = path.substr(0, path.find_last_of('.')) + ".prj";
    auto prj_text = ReadText(prj);
    if (!prj_text.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": xyz positions need a CRS (--crs or a sidecar ", prj, ")"));
    }
    crs = std::string(absl::StripAsciiWhitespace(*prj_text));
  }
  auto number = [&](const std::vector<std::string>& row, const char* key, int row_no,
                    double* out) -> absl::Status {
    if (!absl::SimpleAtod(row[col[key]], out) || !std::isfinite(*out)) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": row ", row_no, ": bad ", key, " '", row[col[key]], "'"));
    }
    return absl::OkStatus();
  };
  if (crs.empty() && lla && !rows.empty()) {
    double lat_sum = 0, lon_sum = 0;
    for (size_t r = 0; r < rows.size(); ++r) {
      double lat = 0, lon = 0;
      GEOLOC_RETURN_IF_ERROR(number(rows[r], "latitude", r + 1, &lat));
      GEOLOC_RETURN_IF_ERROR(number(rows[r], "longitude", r + 1, &lon));
      lat_sum += lat;
      lon_sum += lon;
    }
    crs = UtmCrsFor(lat_sum / rows.size(), lon_sum / rows.size());
  }
  std::vector<PosedFrame> frames;
  for (size_t r = 0; r < rows.size(); ++r) {
    const std::vector<std::string>& row = rows[r];
    PosedFrame f;
    f.name = Stem(row[col["filename"]]);
    if (col.count("camera")) f.camera_id = row[col["camera"]];
    f.world_crs = crs;
    if (xyz) {
      double x, y, z, o, p, k;
      GEOLOC_RETURN_IF_ERROR(number(row, "x", r + 1, &x));
      GEOLOC_RETURN_IF_ERROR(number(row, "y", r + 1, &y));
      GEOLOC_RETURN_IF_ERROR(number(row, "z", r + 1, &z));
      GEOLOC_RETURN_IF_ERROR(number(row, "omega", r + 1, &o));
      GEOLOC_RETURN_IF_ERROR(number(row, "phi", r + 1, &p));
      GEOLOC_RETURN_IF_ERROR(number(row, "kappa", r + 1, &k));
      f.world_from_cam = Rigid3d(Eigen::Quaterniond(WorldFromPatb(o, p, k) * PatbFromCv()),
                                 Eigen::Vector3d(x, y, z));
    } else {
      double lat, lon, alt, roll, pitch, yaw;
      GEOLOC_RETURN_IF_ERROR(number(row, "latitude", r + 1, &lat));
      GEOLOC_RETURN_IF_ERROR(number(row, "longitude", r + 1, &lon));
      GEOLOC_RETURN_IF_ERROR(number(row, "altitude", r + 1, &alt));
      GEOLOC_RETURN_IF_ERROR(number(row, "roll", r + 1, &roll));
      GEOLOC_RETURN_IF_ERROR(number(row, "pitch", r + 1, &pitch));
      GEOLOC_RETURN_IF_ERROR(number(row, "yaw", r + 1, &yaw));
      GEOLOC_ASSIGN_OR_RETURN(f.world_from_cam,
                              WorldFromCamLlaRpy({lat, lon, alt}, roll, pitch, yaw, crs));
    }
    frames.push_back(f);
  }
  return frames;
}

absl::StatusOr<std::vector<PosedFrame>> ReadOpenSfmShots(const std::string& path,
                                                         const std::string& crs_in) {
  GEOLOC_ASSIGN_OR_RETURN(const std::string text, ReadText(path));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_array() || j.empty() || !j[0].contains("shots") ||
      !j[0].contains("reference_lla")) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not an OpenSfM reconstruction (needs shots and reference_lla)"));
  }
  const nlohmann::json& rec = j[0];
  const GeodeticPoint ref{rec["reference_lla"].value("latitude", 0.0),
                          rec["reference_lla"].value("longitude", 0.0),
                          rec["reference_lla"].value("altitude", 0.0)};
  GEOLOC_RETURN_IF_ERROR(ValidateGeodetic(ref));
  const std::string crs = crs_in.empty() ? UtmCrsFor(ref.latitude_deg, ref.longitude_deg) : crs_in;
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d ref_xyz,
                          Transform("EPSG:4979", crs,
                                    {ref.longitude_deg, ref.latitude_deg, ref.height_m}));
  std::vector<PosedFrame> frames;
  for (auto it = rec["shots"].begin(); it != rec["shots"].end(); ++it) {
    const nlohmann::json& shot = it.value();
    if (!shot.contains("rotation") || !shot.contains("translation") ||
        shot["rotation"].size() != 3 || shot["translation"].size() != 3) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": shot '", it.key(), "' needs rotation and translation"));
    }
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << shot["rotation"][0].get<double>(),
                    shot["rotation"][1].get<double>(), shot["rotation"][2].get<double>());
    cv::Mat r;
    cv::Rodrigues(rvec, r);  // cam_from_topocentric
    Eigen::Matrix3d cam_from_topo;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) cam_from_topo(a, b) = r.at<double>(a, b);
    const Eigen::Vector3d t(shot["translation"][0].get<double>(),
                            shot["translation"][1].get<double>(),
                            shot["translation"][2].get<double>());
    PosedFrame f;
    f.name = Stem(it.key());
    f.camera_id = shot.value("camera", "");
    if (absl::StartsWith(f.camera_id, "v2 ")) f.camera_id = f.camera_id.substr(3);
    f.world_crs = crs;
    // As orthority (and ODM) do: the topocentric frame is taken as the CRS axes, offset by the
    // reference point's projected coordinates (good to the grid convergence near the reference).
    f.world_from_cam = Rigid3d(Eigen::Quaterniond(cam_from_topo.transpose()),
                               ref_xyz - cam_from_topo.transpose() * t);
    frames.push_back(f);
  }
  return frames;
}

absl::StatusOr<std::vector<PosedFrame>> ReadExteriorParams(const std::string& path,
                                                           const std::string& crs) {
  if (absl::EndsWith(path, ".json")) return ReadOpenSfmShots(path, crs);
  return ReadExteriorCsv(path, crs);
}

absl::StatusOr<GeodeticPoint> WorldToGeodetic(const std::string& crs, const Eigen::Vector3d& xyz,
                                              double height_offset_m) {
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d lla, Transform(crs, "EPSG:4326", xyz));
  return GeodeticPoint{lla.y(), lla.x(), xyz.z() + height_offset_m};
}

absl::StatusOr<Eigen::Matrix3d> EnuFromWorldAxes(const std::string& crs,
                                                 const Eigen::Vector3d& p) {
  GEOLOC_ASSIGN_OR_RETURN(const GeodeticPoint g0, WorldToGeodetic(crs, p, 0));
  GEOLOC_ASSIGN_OR_RETURN(const GeodeticPoint gx,
                          WorldToGeodetic(crs, p + Eigen::Vector3d(10, 0, 0), 0));
  const LocalFrame local(g0);
  Eigen::Vector3d ex = local.ToEnu(gx);
  ex.z() = 0;
  ex.normalize();
  Eigen::Matrix3d enu_from_world;
  enu_from_world << ex, Eigen::Vector3d::UnitZ().cross(ex), Eigen::Vector3d::UnitZ();
  return enu_from_world;
}

absl::StatusOr<Rigid3d> EnuFromCam(const PosedFrame& pose, const LocalFrame& frame,
                                   double height_offset_m) {
  const Eigen::Vector3d& xyz = pose.world_from_cam.translation;
  GEOLOC_ASSIGN_OR_RETURN(const GeodeticPoint g, WorldToGeodetic(pose.world_crs, xyz,
                                                                 height_offset_m));
  GEOLOC_ASSIGN_OR_RETURN(const Eigen::Matrix3d enu_here_from_world,
                          EnuFromWorldAxes(pose.world_crs, xyz));
  const Eigen::Matrix3d r = frame.ThisEnuFromEnuAt(g) * enu_here_from_world *
                            pose.world_from_cam.rotation.toRotationMatrix();
  return Rigid3d(Eigen::Quaterniond(r).normalized(), frame.ToEnu(g));
}

}  // namespace geoloc
