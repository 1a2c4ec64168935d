// Hand parser for the camera.yaml subset (see camera_yaml.h).
#include "client/camera_yaml.h"

#include <cmath>
#include <map>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/text_table.h"

namespace geoloc {
namespace {

bool IsKey(absl::string_view key) {
  if (key.empty()) return false;
  for (char c : key) {
    if (!(absl::ascii_islower(c) || absl::ascii_isdigit(c) || c == '_')) return false;
  }
  return true;
}

absl::StatusOr<std::vector<double>> ParseList(absl::string_view value, const std::string& where) {
  if (value.size() < 2 || value.front() != '[' || value.back() != ']') {
    return absl::InvalidArgumentError(
        absl::StrCat(where, "distortion must be a list like [k1, k2, p1, p2, k3]"));
  }
  std::vector<double> out;
  const absl::string_view inner = absl::StripAsciiWhitespace(value.substr(1, value.size() - 2));
  if (inner.empty()) return out;
  for (absl::string_view item : absl::StrSplit(inner, ',')) {
    absl::StatusOr<double> v =
        ParseFiniteDouble(absl::StripAsciiWhitespace(item), "distortion", where);
    if (!v.ok()) return v.status();
    out.push_back(*v);
  }
  return out;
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
  std::map<std::string, double> scalars;
  std::vector<double> distortion;
  bool have_distortion = false;
  std::vector<absl::string_view> lines = absl::StrSplit(text, '\n');
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string where = Where(path, static_cast<int>(i) + 1);
    absl::string_view line = lines[i];
    if (const size_t hash = line.find('#'); hash != absl::string_view::npos) {
      line = line.substr(0, hash);
    }
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line == "---") continue;
    const size_t colon = line.find(':');
    if (colon == absl::string_view::npos) {
      return absl::InvalidArgumentError(absl::StrCat(where, "expected 'key: value', got '",
                                                     line, "'"));
    }
    const std::string key(absl::StripAsciiWhitespace(line.substr(0, colon)));
    const absl::string_view value = absl::StripAsciiWhitespace(line.substr(colon + 1));
    if (!IsKey(key)) {
      return absl::InvalidArgumentError(absl::StrCat(where, "bad key '", key, "'"));
    }
    if (value.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(where, "key '", key, "' has no value"));
    }
    if (scalars.count(key) > 0 || (key == "distortion" && have_distortion)) {
      return absl::InvalidArgumentError(absl::StrCat(where, "duplicate key '", key, "'"));
    }
    if (key == "distortion") {
      absl::StatusOr<std::vector<double>> list = ParseList(value, where);
      if (!list.ok()) return list.status();
      distortion = *std::move(list);
      have_distortion = true;
    } else if (key == "model") {
      if (value != "pinhole") {
        return absl::InvalidArgumentError(
            absl::StrCat(where, "only 'model: pinhole' is supported, got '", value, "'"));
      }
      scalars[key] = 0;
    } else if (key == "width" || key == "height") {
      uint32_t v = 0;
      if (!absl::SimpleAtoi(value, &v)) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, key, ": '", value, "' is not a positive integer"));
      }
      scalars[key] = v;
    } else if (key == "fx" || key == "fy" || key == "cx" || key == "cy") {
      absl::StatusOr<double> v = ParseFiniteDouble(value, key, where);
      if (!v.ok()) return v.status();
      scalars[key] = *v;
    } else {
      return absl::InvalidArgumentError(absl::StrCat(
          where, "unknown key '", key, "' (expected width, height, fx, fy, cx, cy, distortion)"));
    }
  }
  for (const char* required : {"width", "height", "fx", "fy", "cx", "cy"}) {
    if (scalars.count(required) == 0) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": missing key '", required, "'"));
    }
  }
  v1::CameraIntrinsics camera;
  camera.set_width_px(static_cast<uint32_t>(scalars["width"]));
  camera.set_height_px(static_cast<uint32_t>(scalars["height"]));
  camera.set_fx_px(scalars["fx"]);
  camera.set_fy_px(scalars["fy"]);
  camera.set_cx_px(scalars["cx"]);
  camera.set_cy_px(scalars["cy"]);
  for (double d : distortion) camera.add_distortion(d);
  if (absl::Status s = ValidateCamera(camera); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", s.message()));
  }
  return camera;
}

absl::StatusOr<v1::CameraIntrinsics> ReadCameraYaml(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  return ParseCameraYaml(*text, path);
}

}  // namespace geoloc
