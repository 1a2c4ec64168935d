// camera.yaml reader on yaml-cpp: the geoloc layout and ROS camera_info (see camera_yaml.h).
#include "client/camera_yaml.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

// Errors of one document: every message starts with "path:line: ".
class Reader {
 public:
  explicit Reader(const std::string& path) : path_(path) {}

  std::string Where(const YAML::Node& node) const {
    return absl::StrCat(path_, ":", node.Mark().line + 1, ": ");
  }
  absl::Status Error(const YAML::Node& node, const std::string& what) const {
    return absl::InvalidArgumentError(Where(node) + what);
  }

  // The keys of a mapping, each once; `what` names the mapping in messages.
  absl::StatusOr<std::map<std::string, YAML::Node>> Members(const YAML::Node& map,
                                                            const std::string& what,
                                                            const std::set<std::string>& known) {
    if (!map.IsMap()) return Error(map, absl::StrCat(what, " must be a mapping of keys"));
    std::map<std::string, YAML::Node> members;
    for (const auto& kv : map) {
      if (!kv.first.IsScalar()) return Error(kv.first, "keys must be plain names");
      const std::string key = kv.first.Scalar();
      // yaml-cpp keeps both copies of a repeated key; the reader must not pick one silently.
      if (members.count(key) > 0) return Error(kv.first, absl::StrCat("duplicate key '", key, "'"));
      if (known.count(key) == 0) {
        return Error(kv.first, absl::StrCat("unknown key '", key, "' in ", what, " (expected ",
                                            absl::StrJoin(known, ", "), ")"));
      }
      // Every key of both layouts needs a value; a null's own mark is the next token's line.
      if (kv.second.IsNull()) return Error(kv.first, absl::StrCat("key '", key, "' has no value"));
      members.emplace(key, kv.second);
    }
    return members;
  }

  absl::StatusOr<double> Number(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar() || node.Scalar().empty()) {
      return Error(node, absl::StrCat("key '", key, "' must be a number"));
    }
    double v = 0;
    if (!absl::SimpleAtod(node.Scalar(), &v) || !std::isfinite(v)) {
      return Error(node, absl::StrCat(key, ": '", node.Scalar(), "' is not a finite number"));
    }
    return v;
  }

  absl::StatusOr<uint32_t> Count(const YAML::Node& node, const std::string& key) const {
    uint32_t v = 0;
    if (!node.IsScalar() || !absl::SimpleAtoi(node.Scalar(), &v)) {
      return Error(node,
                   absl::StrCat(key, ": '", node.IsScalar() ? node.Scalar() : "(not a scalar)",
                                "' is not a positive integer"));
    }
    return v;
  }

  std::string Text(const YAML::Node& node) const { return node.IsScalar() ? node.Scalar() : ""; }

  absl::StatusOr<std::vector<double>> List(const YAML::Node& node, const std::string& key) const {
    if (!node.IsSequence()) {
      return Error(node, absl::StrCat(key, " must be a list like [k1, k2, p1, p2, k3]"));
    }
    std::vector<double> out;
    for (const YAML::Node& item : node) {
      GEOLOC_ASSIGN_OR_RETURN(const double v, Number(item, key));
      out.push_back(v);
    }
    return out;
  }

  // Finds `key` or reports it missing ("path: missing key 'cy'").
  absl::StatusOr<YAML::Node> Required(const std::map<std::string, YAML::Node>& members,
                                      const std::string& key, const std::string& where) const {
    const auto it = members.find(key);
    if (it == members.end()) {
      return absl::InvalidArgumentError(absl::StrCat(where, "missing key '", key, "'"));
    }
    return it->second;
  }

  // A ROS matrix {rows, cols, data}: `rows` x `cols` numbers, row-major.
  absl::StatusOr<std::vector<double>> Matrix(const YAML::Node& node, const std::string& key,
                                             int rows, int cols) {
    GEOLOC_ASSIGN_OR_RETURN(auto m, Members(node, key, {"rows", "cols", "data"}));
    GEOLOC_ASSIGN_OR_RETURN(const YAML::Node data, Required(m, "data", Where(node) + key + ": "));
    GEOLOC_ASSIGN_OR_RETURN(std::vector<double> values, List(data, key + ".data"));
    for (const auto& [name, expected] :
         {std::pair<const char*, int>{"rows", rows}, {"cols", cols}}) {
      if (m.count(name) == 0 || expected < 0) continue;
      GEOLOC_ASSIGN_OR_RETURN(const uint32_t n, Count(m.at(name), absl::StrCat(key, ".", name)));
      if (static_cast<int>(n) != expected) {
        return Error(m.at(name), absl::StrCat(key, ".", name, " must be ", expected, ", got ", n));
      }
    }
    if (rows > 0 && cols > 0 && static_cast<int>(values.size()) != rows * cols) {
      return Error(
          data, absl::StrCat(key, ".data must have ", rows * cols, " values, got ", values.size()));
    }
    return values;
  }

 private:
  const std::string& path_;
};

absl::StatusOr<v1::CameraIntrinsics> ParseGeolocLayout(Reader& r, const YAML::Node& root,
                                                       const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(
      auto m, r.Members(root, "camera.yaml",
                        {"width", "height", "fx", "fy", "cx", "cy", "distortion", "model"}));
  if (m.count("model") > 0 && r.Text(m.at("model")) != "pinhole") {
    return r.Error(m.at("model"), absl::StrCat("only 'model: pinhole' is supported, got '",
                                               r.Text(m.at("model")), "'"));
  }
  const std::string where = path + ": ";
  v1::CameraIntrinsics camera;
  for (const char* key : {"width", "height"}) {
    GEOLOC_ASSIGN_OR_RETURN(const YAML::Node node, r.Required(m, key, where));
    GEOLOC_ASSIGN_OR_RETURN(const uint32_t v, r.Count(node, key));
    key == std::string("width") ? camera.set_width_px(v) : camera.set_height_px(v);
  }
  double f[4];
  const char* kFocal[] = {"fx", "fy", "cx", "cy"};
  for (int i = 0; i < 4; ++i) {
    GEOLOC_ASSIGN_OR_RETURN(const YAML::Node node, r.Required(m, kFocal[i], where));
    GEOLOC_ASSIGN_OR_RETURN(f[i], r.Number(node, kFocal[i]));
  }
  camera.set_fx_px(f[0]);
  camera.set_fy_px(f[1]);
  camera.set_cx_px(f[2]);
  camera.set_cy_px(f[3]);
  if (m.count("distortion") > 0) {
    GEOLOC_ASSIGN_OR_RETURN(const std::vector<double> d, r.List(m.at("distortion"), "distortion"));
    for (double v : d) camera.add_distortion(v);
  }
  return camera;
}

absl::StatusOr<v1::CameraIntrinsics> ParseRosLayout(Reader& r, const YAML::Node& root,
                                                    const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(
      auto m,
      r.Members(root, "ROS camera_info",
                {"image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
                 "distortion_coefficients", "rectification_matrix", "projection_matrix"}));
  const std::string where = path + ": ";
  v1::CameraIntrinsics camera;
  GEOLOC_ASSIGN_OR_RETURN(const YAML::Node width, r.Required(m, "image_width", where));
  GEOLOC_ASSIGN_OR_RETURN(const YAML::Node height, r.Required(m, "image_height", where));
  GEOLOC_ASSIGN_OR_RETURN(const uint32_t w, r.Count(width, "image_width"));
  GEOLOC_ASSIGN_OR_RETURN(const uint32_t h, r.Count(height, "image_height"));
  camera.set_width_px(w);
  camera.set_height_px(h);
  GEOLOC_ASSIGN_OR_RETURN(const YAML::Node k_node, r.Required(m, "camera_matrix", where));
  GEOLOC_ASSIGN_OR_RETURN(const std::vector<double> k, r.Matrix(k_node, "camera_matrix", 3, 3));
  // geoloc's pinhole has no skew: anything but [fx 0 cx; 0 fy cy; 0 0 1] would be misread.
  if (k[1] != 0 || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1) {
    return r.Error(k_node, "camera_matrix must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew)");
  }
  camera.set_fx_px(k[0]);
  camera.set_cx_px(k[2]);
  camera.set_fy_px(k[4]);
  camera.set_cy_px(k[5]);
  std::string model = m.count("distortion_model") > 0 ? r.Text(m.at("distortion_model")) : "";
  std::vector<double> d;
  if (m.count("distortion_coefficients") > 0) {
    GEOLOC_ASSIGN_OR_RETURN(
        d, r.Matrix(m.at("distortion_coefficients"), "distortion_coefficients", 1, -1));
  }
  // plumb_bob and rational_polynomial are OpenCV's k1 k2 p1 p2 k3 [k4 k5 k6] as they are.
  const std::map<std::string, size_t> kModels = {{"plumb_bob", 5}, {"rational_polynomial", 8}};
  const bool all_zero = std::all_of(d.begin(), d.end(), [](double v) { return v == 0; });
  if (kModels.count(model) > 0) {
    if (d.size() != kModels.at(model)) {
      return r.Error(m.count("distortion_coefficients") ? m.at("distortion_coefficients")
                                                        : m.at("distortion_model"),
                     absl::StrCat("distortion_model ", model, " needs ", kModels.at(model),
                                  " distortion_coefficients, got ", d.size()));
    }
  } else if (!model.empty() || !all_zero) {
    return r.Error(m.count("distortion_model") ? m.at("distortion_model") : root,
                   absl::StrCat("distortion_model '", model,
                                "' is not supported (plumb_bob or rational_polynomial)"));
  }
  if (!all_zero) {
    for (double v : d) camera.add_distortion(v);
  }
  return camera;
}

}  // namespace

absl::Status ValidateCamera(const v1::CameraIntrinsics& c) {
  auto bad = [](const std::string& what) { return absl::InvalidArgumentError(what); };
  if (c.width_px() == 0 || c.width_px() > 16384) return bad("width must be in (0, 16384]");
  if (c.height_px() == 0 || c.height_px() > 16384) return bad("height must be in (0, 16384]");
  if (!(c.fx_px() > 0 && c.fx_px() < 100000)) return bad("fx must be in (0, 100000)");
  if (!(c.fy_px() > 0 && c.fy_px() < 100000)) return bad("fy must be in (0, 100000)");
  if (!(c.cx_px() >= 0 && c.cx_px() <= c.width_px())) return bad("cx must be within [0, width]");
  if (!(c.cy_px() >= 0 && c.cy_px() <= c.height_px())) return bad("cy must be within [0, height]");
  const int n = c.distortion_size();
  if (n != 0 && n != 4 && n != 5 && n != 8) {
    return bad(absl::StrCat("distortion must have 0, 4, 5 or 8 coefficients, got ", n));
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::CameraIntrinsics> ParseCameraYaml(const std::string& text,
                                                     const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ":", e.mark.line + 1, ": YAML syntax error: ", e.msg));
  }
  if (!root.IsMap()) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": expected a mapping with width, height, fx, fy, cx, cy (or a ROS camera_info)"));
  }
  Reader reader(path);
  absl::StatusOr<v1::CameraIntrinsics> camera;
  try {
    // ROS camera_info is recognised by its own names; the two layouts never mix.
    camera = (root["image_width"] || root["camera_matrix"]) ? ParseRosLayout(reader, root, path)
                                                            : ParseGeolocLayout(reader, root, path);
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ":", e.mark.line + 1, ": ", e.msg));
  }
  if (!camera.ok()) return camera.status();
  if (absl::Status s = ValidateCamera(*camera); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", s.message()));
  }
  return camera;
}

absl::StatusOr<v1::CameraIntrinsics> ReadCameraYaml(const std::string& path) {
  absl::StatusOr<std::string> text = ReadTextFile(path);
  if (!text.ok()) return text.status();
  return ParseCameraYaml(*text, path);
}

}  // namespace geoloc
