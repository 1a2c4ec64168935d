#include "tools/photo_import.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <exiv2/exiv2.hpp>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/testing/data_dir.h"
#include "tools/geoid.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

// A JPEG with DJI-style EXIF + XMP written by exiv2, so the expected values are exact.
void WriteDjiPhoto(const std::string& path, const std::string& time, double alt,
                   double gimbal_yaw) {
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(90, 120, 60));
  cv::imwrite(path, image);
  Exiv2::XmpProperties::registerNs("http://www.dji.com/drone-dji/1.0/", "drone-dji");
  auto img = Exiv2::ImageFactory::open(path);
  img->readMetadata();
  Exiv2::ExifData& exif = img->exifData();
  exif["Exif.Image.Make"] = "DJI";
  exif["Exif.Image.Model"] = "FC7303";
  exif["Exif.Photo.DateTimeOriginal"] = time;
  exif["Exif.GPSInfo.GPSLatitudeRef"] = "S";
  exif["Exif.GPSInfo.GPSLatitude"] = "33/1 40/1 1800/100";
  exif["Exif.GPSInfo.GPSLongitudeRef"] = "E";
  exif["Exif.GPSInfo.GPSLongitude"] = "24/1 24/1 0/1";
  Exiv2::URationalValue altitude;
  altitude.value_.push_back({static_cast<uint32_t>(alt * 100), 100});
  exif.add(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitude"), &altitude);
  exif["Exif.Photo.FocalLengthIn35mmFilm"] = uint16_t(24);
  Exiv2::XmpData& xmp = img->xmpData();
  xmp["Xmp.drone-dji.GimbalRollDegree"] = "+0.00";
  xmp["Xmp.drone-dji.GimbalPitchDegree"] = "-89.90";
  xmp["Xmp.drone-dji.GimbalYawDegree"] = std::to_string(gimbal_yaw);
  xmp["Xmp.drone-dji.RelativeAltitude"] = "+40.10";
  xmp["Xmp.drone-dji.AbsoluteAltitude"] = "+180.20";
  img->writeMetadata();
}

std::vector<std::string> Lines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(PhotoImport, DjiPhotosBecomeAFlightDirectory) {
  const fs::path dir = fs::temp_directory_path() / ("geoloc_import_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "in");
  // Written out of capture order: the import sorts by time.
  WriteDjiPhoto((dir / "in/b.jpg").string(), "2024:05:01 10:00:02", 150.5, -170.0);
  WriteDjiPhoto((dir / "in/a.jpg").string(), "2024:05:01 10:00:00", 150.0, 10.0);
  auto report = ImportPhotoSet((dir / "in").string(), (dir / "out").string(), {});
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->photos, 2);
  EXPECT_EQ(report->with_gps, 2);
  EXPECT_EQ(report->with_gimbal, 2);
  const PhotoMetadata& m = report->metadata[0];
  EXPECT_EQ(fs::path(m.path).filename(), "a.jpg");
  EXPECT_NEAR(m.latitude_deg, -(33 + 40 / 60.0 + 18 / 3600.0), 1e-9);
  EXPECT_NEAR(m.longitude_deg, 24.4, 1e-9);
  EXPECT_NEAR(m.gps_altitude_m, 150.0, 1e-9);
  EXPECT_NEAR(*m.gimbal_pitch_deg, -89.9, 1e-9);
  EXPECT_NEAR(*m.relative_altitude_m, 40.1, 1e-9);
  EXPECT_TRUE(fs::exists(dir / "out/frames/000001_a.jpg"));
  EXPECT_TRUE(fs::exists(dir / "out/frames/000002_b.jpg"));
  // gnss.csv: ellipsoidal = MSL + EGM96 undulation (+28.2 m here).
  auto geoid = Geoid::Load();
  ASSERT_TRUE(geoid.ok()) << geoid.status();
  const double n = (*geoid)->UndulationM(m.latitude_deg, m.longitude_deg);
  EXPECT_GT(n, 20);
  const auto gnss = Lines(dir / "out/gnss.csv");
  ASSERT_EQ(gnss.size(), 3u);
  double t, lat, lon, h, hs, vs;
  ASSERT_EQ(std::sscanf(gnss[1].c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &t, &lat, &lon, &h, &hs, &vs), 6);
  EXPECT_NEAR(h, 150.0 + n, 1e-3);
  EXPECT_NEAR(lat, m.latitude_deg, 1e-9);
  const auto att = Lines(dir / "out/camera_attitude.csv");
  ASSERT_EQ(att.size(), 3u);
  EXPECT_EQ(att[0], "t,roll_deg,pitch_deg,yaw_deg,tilt_sigma_deg,yaw_sigma_deg");
  double r, p, y, ts, ys, t2;
  ASSERT_EQ(std::sscanf(att[2].c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &t2, &r, &p, &y, &ts, &ys), 6);
  EXPECT_NEAR(y, 190.0, 1e-6);  // -170 wrapped into [0, 360)
  EXPECT_NEAR(t2 - t, 2.0, 1e-6);
  const auto vo = Lines(dir / "out/vo.csv");
  EXPECT_EQ(vo.size(), 3u);  // comment + one line per photo
  const auto camera = Lines(dir / "out/camera.yaml");
  bool fx_ok = false;
  for (const std::string& line : camera) {
    if (line.rfind("fx: ", 0) == 0) fx_ok = std::abs(std::stod(line.substr(4)) - 24 / 36.0 * 160) < 1e-3;
  }
  EXPECT_TRUE(fx_ok);
  // A second import into the same directory is refused.
  EXPECT_FALSE(ImportPhotoSet((dir / "in").string(), (dir / "out").string(), {}).ok());
  fs::remove_all(dir);
}

// The 5 real Caliterra photos against the exiftool dump taken when they were collected.
TEST(PhotoImport, CaliterraMatchesExiftool) {
  auto set = testing::RealDataDir("caliterra_uav_cc0");
  if (!set) GTEST_SKIP() << testing::RealDataMissing("caliterra_uav_cc0");
  std::ifstream csv(*set / "images_exif.csv");
  std::string line;
  std::getline(csv, line);
  int rows = 0;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    ASSERT_GE(f.size(), 12u);
    auto m = ReadPhotoMetadata((*set / f[0]).string());
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_EQ(m->width, std::stoi(f[2]));
    EXPECT_EQ(m->height, std::stoi(f[3]));
    EXPECT_NEAR(m->latitude_deg, std::stod(f[7]), 1e-7) << f[1];
    EXPECT_NEAR(m->longitude_deg, std::stod(f[8]), 1e-7) << f[1];
    EXPECT_NEAR(m->gps_altitude_m, std::stod(f[9]), 0.05) << f[1];
    EXPECT_NEAR(m->focal_mm, std::stod(f[10]), 1e-6) << f[1];
    EXPECT_FALSE(m->gimbal_pitch_deg.has_value());  // a Canon: no DJI XMP
    ++rows;
  }
  EXPECT_EQ(rows, 5);
  const fs::path out = fs::temp_directory_path() / ("geoloc_caliterra_" + std::to_string(::getpid()));
  fs::remove_all(out);
  auto report = ImportPhotoSet((*set / "images").string(), out.string(), {});
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->photos, 5);
  EXPECT_EQ(report->with_gps, 5);
  EXPECT_EQ(report->with_gimbal, 0);
  EXPECT_FALSE(fs::exists(out / "camera_attitude.csv"));
  fs::remove_all(out);
}

}  // namespace
}  // namespace geoloc
