// Flight directory reader: camera.yaml, frames/, vo.csv and the optional per-keyframe CSVs.
#include "client/flight_directory.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "client/camera_yaml.h"
#include "client/pose_math.h"
#include "client/text_table.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

absl::Status Invalid(const std::string& where, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(where, what));
}

absl::StatusOr<std::vector<std::string>> ListJpegs(const fs::path& frames_dir) {
  std::error_code ec;
  if (!fs::is_directory(frames_dir, ec)) {
    return absl::NotFoundError(absl::StrCat(frames_dir.string(), ": no such directory"));
  }
  std::vector<std::string> out;
  for (const fs::directory_entry& e : fs::directory_iterator(frames_dir, ec)) {
    const std::string ext = absl::AsciiStrToLower(e.path().extension().string());
    if ((ext == ".jpg" || ext == ".jpeg") && e.is_regular_file(ec)) {
      out.push_back(e.path().string());
    }
  }
  if (ec) return absl::InvalidArgumentError(absl::StrCat(frames_dir.string(), ": ", ec.message()));
  std::sort(out.begin(), out.end());
  return out;
}

absl::StatusOr<std::vector<FlightFrame>> ReadVo(const std::string& path) {
  GEOLOC_ASSIGN_OR_RETURN(std::vector<TextRow> rows, ReadWhitespaceTable(path, 8, 9));
  static const char* kColumns[] = {"t", "tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  std::vector<FlightFrame> frames;
  for (const TextRow& row : rows) {
    const std::string where = Where(path, row.line);
    double v[8];
    for (int i = 0; i < 8; ++i) {
      GEOLOC_ASSIGN_OR_RETURN(v[i], ParseFiniteDouble(row.fields[i], kColumns[i], where));
    }
    uint64_t segment = 0;
    if (row.fields.size() == 9) {
      GEOLOC_ASSIGN_OR_RETURN(segment, ParseUint64(row.fields[8], "segment", where));
      if (segment > 0xffffffffu) return Invalid(where, "segment does not fit 32 bits");
    }
    if (!frames.empty() && !(v[0] > frames.back().keyframe.timestamp_s())) {
      return Invalid(where, absl::StrCat("t ", row.fields[0], " not after the previous line's t"));
    }
    const Quat q{v[7], v[4], v[5], v[6]};
    if (std::abs(Norm(q) - 1.0) > 1e-2) {
      return Invalid(where, absl::StrCat("quaternion norm ", Norm(q), " is not 1"));
    }
    FlightFrame frame;
    v1::Keyframe& kf = frame.keyframe;
    kf.set_seq(frames.size() + 1);
    kf.set_timestamp_s(v[0]);
    *kf.mutable_vo_from_cam() = ToProto(Rigid3{Normalized(q), Vec3{v[1], v[2], v[3]}});
    kf.set_vo_segment(static_cast<uint32_t>(segment));
    frames.push_back(std::move(frame));
  }
  if (frames.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no poses"));
  return frames;
}

// Index of the keyframe within kAttachToleranceS of t, or nullopt.
std::optional<size_t> Match(const std::vector<double>& times, double t) {
  const auto it = std::lower_bound(times.begin(), times.end(), t);
  std::optional<size_t> best;
  double best_dt = kAttachToleranceS;
  for (auto c : {it, it == times.begin() ? it : it - 1}) {
    if (c == times.end()) continue;
    const double dt = std::abs(*c - t);
    if (dt <= best_dt) {
      best_dt = dt;
      best = static_cast<size_t>(c - times.begin());
    }
  }
  return best;
}

// Reads optional `name` (if present) and calls parse(row, where, frame index, |dt|) per
// matched row; counts unmatched rows.
template <typename ParseRow>
absl::Status ReadOptional(const fs::path& root, const std::string& name,
                          const std::vector<std::string>& header, const std::vector<double>& times,
                          FlightDirectory* flight, ParseRow parse) {
  const std::string path = (root / name).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return absl::OkStatus();
  GEOLOC_ASSIGN_OR_RETURN(std::vector<TextRow> rows, ReadCsvTable(path, header));
  for (const TextRow& row : rows) {
    const std::string where = Where(path, row.line);
    GEOLOC_ASSIGN_OR_RETURN(const double t, ParseFiniteDouble(row.fields[0], "t", where));
    const std::optional<size_t> index = Match(times, t);
    // Parse even unmatched rows so malformed input is always reported.
    GEOLOC_RETURN_IF_ERROR(parse(row, where, index, index ? std::abs(times[*index] - t) : 0.0));
    if (!index) ++flight->unmatched_rows[name];
  }
  return absl::OkStatus();
}

absl::Status ReadGnss(const fs::path& root, const std::vector<double>& times,
                      FlightDirectory* flight) {
  std::vector<double> best_dt(times.size(), 1e9);
  return ReadOptional(
      root, "gnss.csv",
      {"t", "latitude_deg", "longitude_deg", "height_m", "horizontal_sigma_m", "vertical_sigma_m"},
      times, flight,
      [&](const TextRow& row, const std::string& where, std::optional<size_t> index,
          double dt) -> absl::Status {
        static const char* kCols[] = {"latitude_deg", "longitude_deg", "height_m",
                                      "horizontal_sigma_m", "vertical_sigma_m"};
        double v[5];
        for (int i = 0; i < 5; ++i) {
          GEOLOC_ASSIGN_OR_RETURN(v[i], ParseFiniteDouble(row.fields[i + 1], kCols[i], where));
        }
        if (v[0] < -90 || v[0] > 90) return Invalid(where, "latitude_deg outside [-90, 90]");
        if (v[1] < -180 || v[1] > 180) return Invalid(where, "longitude_deg outside [-180, 180]");
        if (!(v[3] > 0) || !(v[4] > 0)) return Invalid(where, "sigmas must be > 0");
        if (!index || dt >= best_dt[*index]) return absl::OkStatus();
        best_dt[*index] = dt;
        v1::GnssPrior* g = flight->frames[*index].keyframe.mutable_gnss();
        g->mutable_position()->set_latitude_deg(v[0]);
        g->mutable_position()->set_longitude_deg(v[1]);
        g->mutable_position()->set_height_m(v[2]);
        g->set_horizontal_sigma_m(v[3]);
        g->set_vertical_sigma_m(v[4]);
        return absl::OkStatus();
      });
}

absl::Status ReadAttitude(const fs::path& root, const std::vector<double>& times,
                          FlightDirectory* flight) {
  std::vector<double> best_dt(times.size(), 1e9);
  return ReadOptional(
      root, "attitude.csv", {"t", "roll_deg", "pitch_deg", "yaw_deg", "sigma_deg"}, times, flight,
      [&](const TextRow& row, const std::string& where, std::optional<size_t> index,
          double dt) -> absl::Status {
        static const char* kCols[] = {"roll_deg", "pitch_deg", "yaw_deg", "sigma_deg"};
        double v[4];
        for (int i = 0; i < 4; ++i) {
          GEOLOC_ASSIGN_OR_RETURN(v[i], ParseFiniteDouble(row.fields[i + 1], kCols[i], where));
        }
        if (v[1] < -90 || v[1] > 90) return Invalid(where, "pitch_deg outside [-90, 90]");
        if (!(v[3] > 0)) return Invalid(where, "sigma_deg must be > 0");
        if (!index || dt >= best_dt[*index]) return absl::OkStatus();
        best_dt[*index] = dt;
        double yaw = std::fmod(v[2], 360.0);
        if (yaw < 0) yaw += 360.0;
        if (yaw >= 360.0) yaw = 0;
        v1::AttitudePrior* a = flight->frames[*index].keyframe.mutable_attitude();
        a->set_roll_deg(v[0]);
        a->set_pitch_deg(v[1]);
        a->set_yaw_deg(yaw);
        a->set_sigma_deg(v[3]);
        return absl::OkStatus();
      });
}

absl::Status ReadDetections(const fs::path& root, const std::vector<double>& times,
                            FlightDirectory* flight) {
  return ReadOptional(
      root, "detections.csv",
      {"t", "track_id", "class_name", "x_min", "y_min", "x_max", "y_max", "score"}, times, flight,
      [&](const TextRow& row, const std::string& where, std::optional<size_t> index,
          double) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const uint64_t track, ParseUint64(row.fields[1], "track_id", where));
        if (row.fields[2].empty()) return Invalid(where, "column class_name: empty value");
        static const char* kCols[] = {"x_min", "y_min", "x_max", "y_max", "score"};
        double v[5];
        for (int i = 0; i < 5; ++i) {
          GEOLOC_ASSIGN_OR_RETURN(v[i], ParseFiniteDouble(row.fields[i + 3], kCols[i], where));
        }
        if (v[0] > v[2] || v[1] > v[3]) return Invalid(where, "box has min > max");
        if (v[4] < 0 || v[4] > 1) return Invalid(where, "score outside [0, 1]");
        if (!index) return absl::OkStatus();
        v1::Detection* d = flight->frames[*index].keyframe.add_detections();
        d->set_track_id(track);
        d->set_class_name(row.fields[2]);
        d->set_x_min_px(static_cast<float>(v[0]));
        d->set_y_min_px(static_cast<float>(v[1]));
        d->set_x_max_px(static_cast<float>(v[2]));
        d->set_y_max_px(static_cast<float>(v[3]));
        d->set_score(static_cast<float>(v[4]));
        return absl::OkStatus();
      });
}

absl::Status ReadMapPoints(const fs::path& root, const std::vector<double>& times,
                           FlightDirectory* flight) {
  return ReadOptional(
      root, "map_points.csv", {"t", "point_id", "x", "y", "z", "u", "v"}, times, flight,
      [&](const TextRow& row, const std::string& where, std::optional<size_t> index,
          double) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const uint64_t id, ParseUint64(row.fields[1], "point_id", where));
        static const char* kCols[] = {"x", "y", "z", "u", "v"};
        double v[5];
        for (int i = 0; i < 5; ++i) {
          GEOLOC_ASSIGN_OR_RETURN(v[i], ParseFiniteDouble(row.fields[i + 2], kCols[i], where));
        }
        if (!index) return absl::OkStatus();
        v1::MapPointObservation* m = flight->frames[*index].keyframe.add_map_points();
        m->set_point_id(id);
        *m->mutable_point_in_vo() = ToProto(Vec3{v[0], v[1], v[2]});
        m->set_u_px(static_cast<float>(v[3]));
        m->set_v_px(static_cast<float>(v[4]));
        return absl::OkStatus();
      });
}

}  // namespace

absl::StatusOr<FlightDirectory> ReadFlightDirectory(const std::string& dir) {
  const fs::path root(dir);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) {
    return absl::NotFoundError(absl::StrCat(dir, ": no such directory"));
  }
  FlightDirectory flight;
  flight.root = dir;
  GEOLOC_ASSIGN_OR_RETURN(flight.camera, ReadCameraYaml((root / "camera.yaml").string()));
  GEOLOC_ASSIGN_OR_RETURN(flight.frames, ReadVo((root / "vo.csv").string()));
  GEOLOC_ASSIGN_OR_RETURN(std::vector<std::string> images, ListJpegs(root / "frames"));
  if (images.size() != flight.frames.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        (root / "frames").string(), " has ", images.size(), " JPEG files but ",
        (root / "vo.csv").string(), " has ", flight.frames.size(), " poses"));
  }
  std::vector<double> times;
  for (size_t i = 0; i < images.size(); ++i) {
    flight.frames[i].image_path = images[i];
    times.push_back(flight.frames[i].keyframe.timestamp_s());
  }
  GEOLOC_RETURN_IF_ERROR(ReadGnss(root, times, &flight));
  GEOLOC_RETURN_IF_ERROR(ReadAttitude(root, times, &flight));
  GEOLOC_RETURN_IF_ERROR(ReadDetections(root, times, &flight));
  GEOLOC_RETURN_IF_ERROR(ReadMapPoints(root, times, &flight));
  return flight;
}

absl::StatusOr<v1::Keyframe> LoadKeyframe(const FlightFrame& frame) {
  GEOLOC_ASSIGN_OR_RETURN(std::string bytes, ReadFileBytes(frame.image_path));
  if (bytes.empty()) return absl::InvalidArgumentError(frame.image_path + ": empty file");
  v1::Keyframe kf = frame.keyframe;
  kf.set_jpeg(std::move(bytes));
  return kf;
}

}  // namespace geoloc
