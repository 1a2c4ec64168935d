#include "tools/photo_import.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <exiv2/exiv2.hpp>
#include <nlohmann/json.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"
#include "tools/geoid.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

void InitExiv2() {
  static std::once_flag once;
  std::call_once(once, [] {
    Exiv2::XmpParser::initialize();
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);
    try {
      Exiv2::XmpProperties::registerNs("http://www.dji.com/drone-dji/1.0/", "drone-dji");
    } catch (const Exiv2::Error&) {
      // Already registered (another caller); the prefix is what matters.
    }
  });
}

std::optional<double> Rational(const Exiv2::ExifData& exif, const char* key, long i = 0) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end() || it->count() <= i) return std::nullopt;
  const Exiv2::Rational r = it->toRational(i);
  if (r.second == 0) return std::nullopt;
  return static_cast<double>(r.first) / r.second;
}

std::optional<std::string> Text(const Exiv2::ExifData& exif, const char* key) {
  auto it = exif.findKey(Exiv2::ExifKey(key));
  if (it == exif.end()) return std::nullopt;
  return std::string(absl::StripAsciiWhitespace(it->toString()));
}

std::optional<double> XmpNumber(const Exiv2::XmpData& xmp, const char* key) {
  auto it = xmp.findKey(Exiv2::XmpKey(key));
  if (it == xmp.end()) return std::nullopt;
  std::string s(absl::StripAsciiWhitespace(it->toString()));
  if (!s.empty() && s[0] == '+') s = s.substr(1);
  double v = 0;
  if (!absl::SimpleAtod(s, &v) || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<double> Dms(const Exiv2::ExifData& exif, const char* key, const char* ref_key) {
  auto d = Rational(exif, key, 0), m = Rational(exif, key, 1), s = Rational(exif, key, 2);
  if (!d || !m || !s) return std::nullopt;
  double v = *d + *m / 60 + *s / 3600;
  const auto ref = Text(exif, ref_key);
  if (ref && (*ref == "S" || *ref == "W")) v = -v;
  return v;
}

double ParseExifTime(const std::string& s) {
  std::tm tm{};
  if (std::sscanf(s.c_str(), "%d:%d:%d %d:%d:%d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                  &tm.tm_hour, &tm.tm_min, &tm.tm_sec) != 6) {
    return NAN;
  }
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<double>(timegm(&tm));
}

}  // namespace

absl::StatusOr<PhotoMetadata> ReadPhotoMetadata(const std::string& path) {
  InitExiv2();
  PhotoMetadata m;
  m.path = path;
  try {
    Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(path);
    if (!image.get()) return absl::InvalidArgumentError(absl::StrCat(path, ": not an image"));
    image->readMetadata();
    m.width = image->pixelWidth();
    m.height = image->pixelHeight();
    const Exiv2::ExifData& exif = image->exifData();
    const Exiv2::XmpData& xmp = image->xmpData();
    m.make = Text(exif, "Exif.Image.Make").value_or("");
    m.model = Text(exif, "Exif.Image.Model").value_or("");
    if (auto o = Text(exif, "Exif.Image.Orientation")) m.orientation = std::atoi(o->c_str());
    if (auto t = Text(exif, "Exif.Photo.DateTimeOriginal")) {
      m.capture_time_s = ParseExifTime(*t);
      if (auto sub = Text(exif, "Exif.Photo.SubSecTimeOriginal"); sub && !sub->empty()) {
        double frac = 0;
        if (absl::SimpleAtod(absl::StrCat("0.", *sub), &frac)) m.capture_time_s += frac;
      }
    }
    if (auto lat = Dms(exif, "Exif.GPSInfo.GPSLatitude", "Exif.GPSInfo.GPSLatitudeRef")) {
      m.latitude_deg = *lat;
    }
    if (auto lon = Dms(exif, "Exif.GPSInfo.GPSLongitude", "Exif.GPSInfo.GPSLongitudeRef")) {
      m.longitude_deg = *lon;
    }
    if (auto alt = Rational(exif, "Exif.GPSInfo.GPSAltitude")) {
      const auto ref = exif.findKey(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitudeRef"));
      const bool below = ref != exif.end() && ref->toLong() == 1;
      m.gps_altitude_m = below ? -*alt : *alt;
    }
    m.focal_mm = Rational(exif, "Exif.Photo.FocalLength").value_or(NAN);
    if (auto it = exif.findKey(Exiv2::ExifKey("Exif.Photo.FocalLengthIn35mmFilm"));
        it != exif.end() && it->toLong() > 0) {
      m.focal_35mm = static_cast<double>(it->toLong());
    }
    auto xres = Rational(exif, "Exif.Photo.FocalPlaneXResolution");
    auto yres = Rational(exif, "Exif.Photo.FocalPlaneYResolution");
    if (xres && yres && *xres > 0 && *yres > 0) {
      double unit_mm = 25.4;  // default unit: inch
      if (auto u = exif.findKey(Exiv2::ExifKey("Exif.Photo.FocalPlaneResolutionUnit"));
          u != exif.end()) {
        const long code = u->toLong();
        unit_mm = code == 3 ? 10.0 : code == 4 ? 1.0 : code == 5 ? 0.001 : 25.4;
      }
      double px_w = m.width, px_h = m.height;
      if (auto it = exif.findKey(Exiv2::ExifKey("Exif.Photo.PixelXDimension")); it != exif.end()) {
        px_w = static_cast<double>(it->toLong());
      }
      if (auto it = exif.findKey(Exiv2::ExifKey("Exif.Photo.PixelYDimension")); it != exif.end()) {
        px_h = static_cast<double>(it->toLong());
      }
      m.sensor_width_mm = px_w / *xres * unit_mm;
      m.sensor_height_mm = px_h / *yres * unit_mm;
    }
    m.gimbal_roll_deg = XmpNumber(xmp, "Xmp.drone-dji.GimbalRollDegree");
    m.gimbal_pitch_deg = XmpNumber(xmp, "Xmp.drone-dji.GimbalPitchDegree");
    m.gimbal_yaw_deg = XmpNumber(xmp, "Xmp.drone-dji.GimbalYawDegree");
    m.flight_yaw_deg = XmpNumber(xmp, "Xmp.drone-dji.FlightYawDegree");
    m.relative_altitude_m = XmpNumber(xmp, "Xmp.drone-dji.RelativeAltitude");
    m.absolute_altitude_m = XmpNumber(xmp, "Xmp.drone-dji.AbsoluteAltitude");
  } catch (const Exiv2::AnyError& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot read metadata: ", e.what()));
  }
  return m;
}

absl::StatusOr<PhotoImportReport> ImportPhotoSet(const std::string& photo_dir,
                                                 const std::string& out_dir,
                                                 const PhotoImportOptions& options) {
  if (!fs::is_directory(photo_dir)) {
    return absl::NotFoundError(absl::StrCat("no such directory: ", photo_dir));
  }
  std::vector<std::string> paths;
  for (const auto& e : fs::directory_iterator(photo_dir)) {
    const std::string ext = absl::AsciiStrToLower(e.path().extension().string());
    if (e.is_regular_file() && (ext == ".jpg" || ext == ".jpeg")) paths.push_back(e.path());
  }
  if (paths.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(photo_dir, " has no .jpg / .jpeg photo"));
  }
  PhotoImportReport report;
  for (const std::string& p : paths) {
    GEOLOC_ASSIGN_OR_RETURN(PhotoMetadata m, ReadPhotoMetadata(p));
    report.metadata.push_back(std::move(m));
  }
  std::sort(report.metadata.begin(), report.metadata.end(),
            [](const PhotoMetadata& a, const PhotoMetadata& b) {
              const double ta = std::isfinite(a.capture_time_s) ? a.capture_time_s : 1e300;
              const double tb = std::isfinite(b.capture_time_s) ? b.capture_time_s : 1e300;
              return ta != tb ? ta < tb : a.path < b.path;
            });
  const PhotoMetadata& first = report.metadata.front();
  for (const PhotoMetadata& m : report.metadata) {
    if (m.width != first.width || m.height != first.height) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s is %dx%d, %s is %dx%d: one camera per flight directory", m.path, m.width, m.height,
          first.path, first.height, first.width));
    }
  }
  // Camera.
  std::string camera_text;
  if (!options.camera_yaml.empty()) {
    std::ifstream in(options.camera_yaml);
    if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", options.camera_yaml));
    camera_text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    report.camera_source = absl::StrCat("--camera ", options.camera_yaml);
  } else {
    double fx = NAN, fy = NAN;
    const double longest = std::max(first.width, first.height);
    if (first.focal_mm > 0 && first.sensor_width_mm > 0 && first.sensor_height_mm > 0) {
      fx = first.focal_mm * first.width / first.sensor_width_mm;
      fy = first.focal_mm * first.height / first.sensor_height_mm;
      report.camera_source = absl::StrFormat("EXIF focal %.2f mm + sensor %.3f x %.3f mm",
                                             first.focal_mm, first.sensor_width_mm,
                                             first.sensor_height_mm);
    } else if (first.focal_35mm > 0) {
      fx = fy = first.focal_35mm / 36.0 * longest;
      report.camera_source =
          absl::StrFormat("EXIF 35 mm equivalent %.0f mm (36 mm = longer side)", first.focal_35mm);
    } else {
      return absl::InvalidArgumentError(absl::StrCat(
          first.path, ": no focal length + sensor size or 35 mm equivalent in EXIF; give "
                      "--camera camera.yaml"));
    }
    camera_text = absl::StrFormat(
        "# from %s (%s %s); pinhole, no distortion known\nwidth: %d\nheight: %d\nfx: %.3f\n"
        "fy: %.3f\ncx: %.3f\ncy: %.3f\n",
        report.camera_source, first.make, first.model, first.width, first.height, fx, fy,
        (first.width - 1) / 2.0, (first.height - 1) / 2.0);
  }
  std::unique_ptr<Geoid> geoid;
  std::string geoid_note = "none";
  bool any_gps = false;
  for (const PhotoMetadata& m : report.metadata) {
    any_gps |= std::isfinite(m.latitude_deg) && std::isfinite(m.longitude_deg);
  }
  if (any_gps) {
    if (!options.geoid) {
      return absl::InvalidArgumentError(
          "GPS altitudes are above mean sea level; converting them needs the geoid (do not "
          "disable it)");
    }
    GEOLOC_ASSIGN_OR_RETURN(geoid, Geoid::Load());
    geoid_note = geoid->path();
  }

  const fs::path out(out_dir);
  if (fs::exists(out / "frames")) {
    return absl::AlreadyExistsError(absl::StrCat(out_dir, "/frames exists; choose a new --out"));
  }
  std::error_code ec;
  fs::create_directories(out / "frames", ec);
  if (ec) return absl::InvalidArgumentError(absl::StrCat("cannot create ", out_dir, ": ", ec.message()));
  std::ofstream(out / "camera.yaml") << camera_text;
  std::ofstream vo(out / "vo.csv"), gnss(out / "gnss.csv"), att(out / "camera_attitude.csv");
  vo << "# t tx ty tz qx qy qz qw segment: a photo set has no odometry; one segment per photo\n";
  gnss << "t,latitude_deg,longitude_deg,height_m,horizontal_sigma_m,vertical_sigma_m\n";
  att << "t,roll_deg,pitch_deg,yaw_deg,tilt_sigma_deg,yaw_sigma_deg\n";
  nlohmann::json photos = nlohmann::json::array();
  double last_t = -1e300;
  for (size_t i = 0; i < report.metadata.size(); ++i) {
    const PhotoMetadata& m = report.metadata[i];
    double t = std::isfinite(m.capture_time_s) ? m.capture_time_s : static_cast<double>(i);
    if (t <= last_t) t = last_t + 0.001;  // same-second captures: strictly increasing
    last_t = t;
    const std::string name = fs::path(m.path).filename().string();
    const std::string frame_name = absl::StrFormat("%06d_%s", static_cast<int>(i + 1), name);
    fs::copy_file(m.path, out / "frames" / frame_name, ec);
    if (ec) return absl::InternalError(absl::StrCat("cannot copy ", m.path, ": ", ec.message()));
    vo << absl::StrFormat("%.3f 0 0 0 0 0 0 1 %d\n", t, static_cast<int>(i));
    nlohmann::json j = {{"frame", frame_name}, {"source", m.path}, {"t", t},
                        {"orientation", m.orientation}};
    ++report.photos;
    if (std::isfinite(m.latitude_deg) && std::isfinite(m.longitude_deg)) {
      // DJI's AbsoluteAltitude and EXIF GPSAltitude are both above mean sea level; EXIF is
      // the standard one and present on every camera.
      const double msl = std::isfinite(m.gps_altitude_m) ? m.gps_altitude_m
                                                          : m.absolute_altitude_m.value_or(NAN);
      const double n = geoid->UndulationM(m.latitude_deg, m.longitude_deg);
      if (std::isfinite(msl)) {
        gnss << absl::StrFormat("%.3f,%.9f,%.9f,%.3f,%.2f,%.2f\n", t, m.latitude_deg,
                                m.longitude_deg, msl + n, options.horizontal_sigma_m,
                                options.vertical_sigma_m);
        ++report.with_gps;
      }
      j["latitude_deg"] = m.latitude_deg;
      j["longitude_deg"] = m.longitude_deg;
      j["altitude_msl_m"] = std::isfinite(msl) ? nlohmann::json(msl) : nlohmann::json();
      j["geoid_undulation_m"] = n;
      j["height_ellipsoidal_m"] = std::isfinite(msl) ? nlohmann::json(msl + n) : nlohmann::json();
    }
    if (m.gimbal_pitch_deg && m.gimbal_roll_deg && m.gimbal_yaw_deg) {
      double yaw = std::fmod(*m.gimbal_yaw_deg, 360.0);
      if (yaw < 0) yaw += 360;
      att << absl::StrFormat("%.3f,%.3f,%.3f,%.3f,%.2f,%.2f\n", t, *m.gimbal_roll_deg,
                             *m.gimbal_pitch_deg, yaw, options.tilt_sigma_deg,
                             options.yaw_sigma_deg);
      ++report.with_gimbal;
      j["gimbal_rpy_deg"] = {*m.gimbal_roll_deg, *m.gimbal_pitch_deg, *m.gimbal_yaw_deg};
    }
    if (m.flight_yaw_deg) j["flight_yaw_deg"] = *m.flight_yaw_deg;
    if (m.relative_altitude_m) j["relative_altitude_m"] = *m.relative_altitude_m;
    if (m.absolute_altitude_m) j["absolute_altitude_m"] = *m.absolute_altitude_m;
    photos.push_back(j);
  }
  att.close();
  if (report.with_gimbal == 0) fs::remove(out / "camera_attitude.csv", ec);
  nlohmann::json summary = {{"photos", report.photos},
                            {"with_gps", report.with_gps},
                            {"with_gimbal", report.with_gimbal},
                            {"camera", report.camera_source},
                            {"heights", "gnss.csv height_m = EXIF GPSAltitude (mean sea level) + "
                                        "EGM96 undulation = WGS84 ellipsoidal"},
                            {"geoid_grid", geoid_note},
                            {"frames", photos}};
  std::ofstream(out / "import.json") << summary.dump(2) << "\n";
  if (!vo || !gnss) return absl::InternalError(absl::StrCat("cannot write into ", out_dir));
  return report;
}

}  // namespace geoloc
