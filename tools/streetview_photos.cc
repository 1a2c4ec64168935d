// WriteStreetViewCsvFromPhotos (tools/streetview_photos.h).
#include "tools/streetview_photos.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>

#include <exiv2/exiv2.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "tools/geoid.h"
#include "tools/photo_import.h"

namespace geoloc {
namespace fs = std::filesystem;
namespace {

struct Heading {
  double deg = 0;
  bool magnetic = false;
};

// EXIF GPSImgDirection (degrees, 0..360) and its reference (T true, M magnetic).
std::optional<Heading> ImgDirection(const std::string& path) {
  try {
    auto image = Exiv2::ImageFactory::open(path);
    image->readMetadata();
    const Exiv2::ExifData& exif = image->exifData();
    auto it = exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSImgDirection"));
    if (it == exif.end() || it->count() < 1) return std::nullopt;
    const Exiv2::Rational r = it->toRational(0);
    if (r.second == 0) return std::nullopt;
    Heading h;
    h.deg = static_cast<double>(r.first) / r.second;
    auto ref = exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSImgDirectionRef"));
    h.magnetic = ref != exif.end() && absl::AsciiStrToUpper(ref->toString()) == "M";
    if (!std::isfinite(h.deg)) return std::nullopt;
    return h;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace

absl::StatusOr<StreetViewPhotoReport> WriteStreetViewCsvFromPhotos(
    const std::string& photo_dir, const std::string& csv_path,
    const StreetViewPhotoOptions& options) {
  std::error_code ec;
  if (!fs::is_directory(photo_dir, ec)) {
    return absl::InvalidArgumentError(absl::StrCat(photo_dir, " is not a folder"));
  }
  std::vector<fs::path> photos;
  for (const auto& e : fs::directory_iterator(photo_dir, ec)) {
    std::string ext = absl::AsciiStrToLower(e.path().extension().string());
    if (e.is_regular_file() && (ext == ".jpg" || ext == ".jpeg")) photos.push_back(e.path());
  }
  std::sort(photos.begin(), photos.end());
  if (photos.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("no .jpg / .jpeg photo in ", photo_dir));
  }
  StreetViewPhotoReport report;
  report.photos = static_cast<int>(photos.size());
  std::unique_ptr<Geoid> geoid;
  const fs::path csv_dir = fs::absolute(fs::path(csv_path)).parent_path();
  std::string csv = "image,lat,lon,h,heading_deg,pitch_deg,roll_deg,fx,fy,cx,cy\n";
  for (const fs::path& p : photos) {
    const std::string file = p.filename().string();
    absl::StatusOr<PhotoMetadata> m = ReadPhotoMetadata(p.string());
    if (!m.ok()) {
      report.skipped.push_back(absl::StrCat(file, ": ", m.status().message()));
      continue;
    }
    if (!std::isfinite(m->latitude_deg) || !std::isfinite(m->longitude_deg)) {
      report.skipped.push_back(file + ": no GPS position");
      continue;
    }
    // Height: MSL altitude (EXIF GPSAltitude, else DJI absolute altitude) + EGM96.
    double msl = m->gps_altitude_m;
    if (!std::isfinite(msl) && m->absolute_altitude_m) msl = *m->absolute_altitude_m;
    double height = NAN;
    if (std::isfinite(msl)) {
      if (!geoid) {
        absl::StatusOr<std::unique_ptr<Geoid>> g = Geoid::Load();
        if (!g.ok()) return g.status();
        geoid = std::move(*g);
      }
      height = msl + geoid->UndulationM(m->latitude_deg, m->longitude_deg);
    } else if (options.default_height_m > 0) {
      height = options.default_height_m;
    } else {
      report.skipped.push_back(file + ": no GPS altitude");
      continue;
    }
    std::optional<double> heading;
    if (std::optional<Heading> h = ImgDirection(p.string())) {
      if (h->magnetic && !options.accept_magnetic_heading) {
        report.skipped.push_back(file + ": GPSImgDirection is magnetic (ref M)");
        continue;
      }
      heading = h->deg;
    } else if (m->gimbal_yaw_deg) {
      heading = *m->gimbal_yaw_deg;
    }
    if (!heading) {
      report.skipped.push_back(file + ": no heading (EXIF GPSImgDirection or DJI gimbal yaw)");
      continue;
    }
    const double pitch = m->gimbal_pitch_deg.value_or(0.0);
    const double roll = m->gimbal_roll_deg.value_or(0.0);
    // Intrinsics from the EXIF camera when it says enough.
    std::string intrinsics = ",,,";
    const double longest = std::max(m->width, m->height);
    double fx = NAN, fy = NAN;
    if (m->focal_mm > 0 && m->sensor_width_mm > 0 && m->sensor_height_mm > 0) {
      fx = m->focal_mm * m->width / m->sensor_width_mm;
      fy = m->focal_mm * m->height / m->sensor_height_mm;
    } else if (m->focal_35mm > 0 && longest > 0) {
      fx = fy = m->focal_35mm / 36.0 * longest;
    }
    if (std::isfinite(fx) && std::isfinite(fy) && m->width > 0 && m->height > 0) {
      intrinsics = absl::StrFormat("%.3f,%.3f,%.3f,%.3f", fx, fy, (m->width - 1) / 2.0,
                                   (m->height - 1) / 2.0);
    }
    const std::string rel = fs::relative(fs::absolute(p), csv_dir, ec).string();
    absl::StrAppendFormat(&csv, "%s,%.9f,%.9f,%.3f,%.3f,%.3f,%.3f,%s\n",
                          ec || rel.empty() ? fs::absolute(p).string() : rel, m->latitude_deg,
                          m->longitude_deg, height, std::fmod(*heading + 360.0, 360.0), pitch,
                          roll, intrinsics);
    ++report.written;
  }
  if (report.written == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "no photo in ", photo_dir, " has a full pose (GPS position, altitude, heading); first: ",
        report.skipped.empty() ? "" : report.skipped.front()));
  }
  std::ofstream out(csv_path);
  out << csv;
  if (!out.good()) return absl::InternalError(absl::StrCat("cannot write ", csv_path));
  return report;
}

}  // namespace geoloc
