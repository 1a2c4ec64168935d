// Flight directory reader: camera.yaml, frames/, vo.csv and the optional per-keyframe CSVs.
#include "client/flight_directory.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "client/camera_yaml.h"
#include "client/pose_math.h"
#include "client/text_table.h"
#include "common/util/csv.h"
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
    const std::string where = CsvWhere(path, row.line);
    double v[8];
    for (int i = 0; i < 8; ++i) {
      GEOLOC_ASSIGN_OR_RETURN(v[i], ParseCsvDouble(row.fields[i], kColumns[i], where));
    }
    uint64_t segment = 0;
    if (row.fields.size() == 9) {
      GEOLOC_ASSIGN_OR_RETURN(segment, ParseCsvUint64(row.fields[8], "segment", where));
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

// Reads optional `name` (if present): its header must name every column of `columns` (any
// order; other columns are ignored). Calls parse(table, row, frame index, |dt|) per row, matched
// or not, so malformed input is always reported; counts the unmatched rows.
template <typename ParseRow>
absl::Status ReadOptional(const fs::path& root, const std::string& name,
                          const std::vector<std::string>& columns, const std::vector<double>& times,
                          FlightDirectory* flight, ParseRow parse) {
  const std::string path = (root / name).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return absl::OkStatus();
  CsvReadOptions options;
  options.comments = true;
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable table, CsvTable::Read(path, options));
  for (const std::string& column : columns) {
    if (!table.HasColumn(column)) {
      return Invalid(
          CsvWhere(path, table.header_line()),
          absl::StrCat("expected header '", absl::StrJoin(columns, ","), "', got '",
                       absl::StrJoin(table.header(), ","), "' (no column '", column, "')"));
    }
  }
  for (size_t r = 0; r < table.num_rows(); ++r) {
    GEOLOC_ASSIGN_OR_RETURN(const double t, table.Double(r, "t"));
    const std::optional<size_t> index = Match(times, t);
    GEOLOC_RETURN_IF_ERROR(parse(table, r, index, index ? std::abs(times[*index] - t) : 0.0));
    if (!index) ++flight->unmatched_rows[name];
  }
  return absl::OkStatus();
}

// The named cells of a row as finite doubles (errors name file, line and column).
template <size_t N>
absl::StatusOr<std::array<double, N>> Doubles(const CsvTable& table, size_t row,
                                              const char* const (&columns)[N]) {
  std::array<double, N> v;
  for (size_t i = 0; i < N; ++i) {
    GEOLOC_ASSIGN_OR_RETURN(v[i], table.Double(row, columns[i]));
  }
  return v;
}

absl::Status ReadGnss(const fs::path& root, const std::vector<double>& times,
                      FlightDirectory* flight) {
  std::vector<double> best_dt(times.size(), 1e9);
  static const char* const kCols[] = {"latitude_deg", "longitude_deg", "height_m",
                                      "horizontal_sigma_m", "vertical_sigma_m"};
  return ReadOptional(
      root, "gnss.csv",
      {"t", "latitude_deg", "longitude_deg", "height_m", "horizontal_sigma_m", "vertical_sigma_m"},
      times, flight,
      [&](const CsvTable& table, size_t r, std::optional<size_t> index, double dt) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const auto v, Doubles(table, r, kCols));
        const std::string where = table.Where(r);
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
  static const char* const kCols[] = {"roll_deg", "pitch_deg", "yaw_deg", "sigma_deg"};
  return ReadOptional(
      root, "attitude.csv", {"t", "roll_deg", "pitch_deg", "yaw_deg", "sigma_deg"}, times, flight,
      [&](const CsvTable& table, size_t r, std::optional<size_t> index, double dt) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const auto v, Doubles(table, r, kCols));
        const std::string where = table.Where(r);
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

absl::Status ReadCameraAttitude(const fs::path& root, const std::vector<double>& times,
                                FlightDirectory* flight) {
  std::vector<double> best_dt(times.size(), 1e9);
  static const char* const kCols[] = {"roll_deg", "pitch_deg", "yaw_deg", "tilt_sigma_deg",
                                      "yaw_sigma_deg"};
  return ReadOptional(
      root, "camera_attitude.csv",
      {"t", "roll_deg", "pitch_deg", "yaw_deg", "tilt_sigma_deg", "yaw_sigma_deg"}, times, flight,
      [&](const CsvTable& table, size_t r, std::optional<size_t> index, double dt) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const auto v, Doubles(table, r, kCols));
        const std::string where = table.Where(r);
        if (v[1] < -90 || v[1] > 90) return Invalid(where, "pitch_deg outside [-90, 90]");
        if (!(v[3] > 0) || !(v[4] > 0)) return Invalid(where, "sigmas must be > 0");
        if (!index || dt >= best_dt[*index]) return absl::OkStatus();
        best_dt[*index] = dt;
        double yaw = std::fmod(v[2], 360.0);
        if (yaw < 0) yaw += 360.0;
        if (yaw >= 360.0) yaw = 0;
        v1::CameraAttitude* a = flight->frames[*index].keyframe.mutable_camera_attitude();
        a->set_roll_deg(v[0]);
        a->set_pitch_deg(v[1]);
        a->set_yaw_deg(yaw);
        a->set_tilt_sigma_deg(v[3]);
        a->set_yaw_sigma_deg(v[4]);
        return absl::OkStatus();
      });
}

// camera_mount.csv: one row `qw,qx,qy,qz` = body_from_cam (normalised; |q| within 1e-2 of 1).
absl::Status ReadCameraMount(const fs::path& root, FlightDirectory* flight) {
  const std::string path = (root / "camera_mount.csv").string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return absl::OkStatus();
  CsvReadOptions options;
  options.comments = true;
  GEOLOC_ASSIGN_OR_RETURN(const CsvTable table, CsvTable::Read(path, options));
  static const char* const kCols[] = {"qw", "qx", "qy", "qz"};
  for (const char* column : kCols) {
    if (!table.HasColumn(column)) {
      return Invalid(CsvWhere(path, table.header_line()),
                     absl::StrCat("expected header 'qw,qx,qy,qz' (no column '", column, "')"));
    }
  }
  if (table.num_rows() != 1) {
    return Invalid(CsvWhere(path, table.header_line()),
                   absl::StrCat("expected exactly one data row, got ", table.num_rows()));
  }
  GEOLOC_ASSIGN_OR_RETURN(const auto q, Doubles(table, 0, kCols));
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(norm - 1) > 1e-2) {
    return Invalid(table.Where(0), absl::StrCat("quaternion norm ", norm, " is not 1"));
  }
  v1::Quaternion mount;
  mount.set_w(q[0] / norm);
  mount.set_x(q[1] / norm);
  mount.set_y(q[2] / norm);
  mount.set_z(q[3] / norm);
  flight->body_from_cam = mount;
  return absl::OkStatus();
}

absl::Status ReadDetections(const fs::path& root, const std::vector<double>& times,
                            FlightDirectory* flight) {
  static const char* const kCols[] = {"x_min", "y_min", "x_max", "y_max", "score"};
  return ReadOptional(
      root, "detections.csv",
      {"t", "track_id", "class_name", "x_min", "y_min", "x_max", "y_max", "score"}, times, flight,
      [&](const CsvTable& table, size_t r, std::optional<size_t> index, double) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const uint64_t track, table.Uint64(r, "track_id"));
        const std::string where = table.Where(r);
        const std::string& class_name = table.Cell(r, "class_name");
        if (class_name.empty()) return Invalid(where, "column class_name: empty value");
        GEOLOC_ASSIGN_OR_RETURN(const auto v, Doubles(table, r, kCols));
        if (v[0] > v[2] || v[1] > v[3]) return Invalid(where, "box has min > max");
        if (v[4] < 0 || v[4] > 1) return Invalid(where, "score outside [0, 1]");
        if (!index) return absl::OkStatus();
        v1::Detection* d = flight->frames[*index].keyframe.add_detections();
        d->set_track_id(track);
        d->set_class_name(class_name);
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
  static const char* const kCols[] = {"x", "y", "z", "u", "v"};
  return ReadOptional(
      root, "map_points.csv", {"t", "point_id", "x", "y", "z", "u", "v"}, times, flight,
      [&](const CsvTable& table, size_t r, std::optional<size_t> index, double) -> absl::Status {
        GEOLOC_ASSIGN_OR_RETURN(const uint64_t id, table.Uint64(r, "point_id"));
        GEOLOC_ASSIGN_OR_RETURN(const auto v, Doubles(table, r, kCols));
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
  GEOLOC_RETURN_IF_ERROR(ReadCameraAttitude(root, times, &flight));
  GEOLOC_RETURN_IF_ERROR(ReadCameraMount(root, &flight));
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
