// A folder of geotagged street photos -> the street-view CSV of geoloc-map import-streetview:
// EXIF GPS + GPSImgDirection (true), a DJI photo with gimbal yaw / pitch, a photo without
// heading and one with a magnetic heading (left out with their reasons); the CSV is read back
// by the importer's reader: positions, ellipsoidal heights (MSL + EGM96) and the optical axis
// along the heading.
#include "tools/streetview_photos.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>

#include <exiv2/exiv2.hpp>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "db/importers/streetview_importer.h"
#include "tools/geoid.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

// `heading_ref` empty: no GPSImgDirection.
void WritePhoto(const std::string& path, double alt, const std::string& heading_ref,
                double heading_deg, bool dji = false) {
  cv::Mat image(120, 160, CV_8UC3, cv::Scalar(90, 120, 60));
  cv::imwrite(path, image);
  Exiv2::XmpProperties::registerNs("http://www.dji.com/drone-dji/1.0/", "drone-dji");
  auto img = Exiv2::ImageFactory::open(path);
  img->readMetadata();
  Exiv2::ExifData& exif = img->exifData();
  exif["Exif.Image.Make"] = "Phone";
  exif["Exif.GPSInfo.GPSLatitudeRef"] = "N";
  exif["Exif.GPSInfo.GPSLatitude"] = "55/1 42/1 3000/100";  // 55.7083333
  exif["Exif.GPSInfo.GPSLongitudeRef"] = "E";
  exif["Exif.GPSInfo.GPSLongitude"] = "13/1 11/1 2400/100";  // 13.19
  Exiv2::URationalValue altitude;
  altitude.value_.push_back({static_cast<uint32_t>(alt * 100), 100});
  exif.add(Exiv2::ExifKey("Exif.GPSInfo.GPSAltitude"), &altitude);
  exif["Exif.Photo.FocalLengthIn35mmFilm"] = uint16_t(28);
  if (!heading_ref.empty()) {
    exif["Exif.GPSInfo.GPSImgDirectionRef"] = heading_ref;
    Exiv2::URationalValue dir;
    dir.value_.push_back({static_cast<uint32_t>(heading_deg * 100), 100});
    exif.add(Exiv2::ExifKey("Exif.GPSInfo.GPSImgDirection"), &dir);
  }
  if (dji) {
    Exiv2::XmpData& xmp = img->xmpData();
    xmp["Xmp.drone-dji.GimbalRollDegree"] = "+0.00";
    xmp["Xmp.drone-dji.GimbalPitchDegree"] = "-10.00";
    xmp["Xmp.drone-dji.GimbalYawDegree"] = std::to_string(heading_deg);
  }
  img->writeMetadata();
}

TEST(StreetViewPhotos, GeotaggedPhotosBecomeAStreetViewCsv) {
  absl::StatusOr<std::unique_ptr<Geoid>> geoid = Geoid::Load();
  if (!geoid.ok()) GTEST_SKIP() << "no EGM96 grid: " << geoid.status();
  const fs::path dir = fs::temp_directory_path() / ("geoloc_svphotos_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "photos");
  WritePhoto((dir / "photos/a.jpg").string(), 12.5, "T", 90.0);         // looking east
  WritePhoto((dir / "photos/b.jpg").string(), 14.0, "", 200.0, true);   // DJI gimbal yaw 200
  WritePhoto((dir / "photos/c.jpg").string(), 13.0, "", 0.0);           // no heading
  WritePhoto((dir / "photos/d.JPG").string(), 13.0, "M", 45.0);         // magnetic
  const std::string csv = (dir / "street.csv").string();
  auto report = WriteStreetViewCsvFromPhotos((dir / "photos").string(), csv, {});
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->photos, 4);
  EXPECT_EQ(report->written, 2);
  ASSERT_EQ(report->skipped.size(), 2u);
  EXPECT_NE(report->skipped[0].find("c.jpg: no heading"), std::string::npos) << report->skipped[0];
  EXPECT_NE(report->skipped[1].find("magnetic"), std::string::npos) << report->skipped[1];
  auto rows = ReadStreetViewCsv(csv);
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 2u);
  const double n = (*geoid)->UndulationM(55.7083333, 13.19);
  EXPECT_NEAR((*rows)[0].position.latitude_deg, 55.0 + 42.0 / 60 + 30.0 / 3600, 1e-8);
  EXPECT_NEAR((*rows)[0].position.longitude_deg, 13.19, 1e-8);
  EXPECT_NEAR((*rows)[0].position.height_m, 12.5 + n, 1e-3);
  EXPECT_NEAR((*rows)[1].position.height_m, 14.0 + n, 1e-3);
  // Optical axis (camera z) in ENU: east for a; heading 200 deg, 10 deg down for b.
  const Eigen::Vector3d za = (*rows)[0].enu_from_cam * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(za.x(), 1.0, 1e-6);
  const Eigen::Vector3d zb = (*rows)[1].enu_from_cam * Eigen::Vector3d::UnitZ();
  const double a = 200.0 * M_PI / 180, p = -10.0 * M_PI / 180;
  EXPECT_NEAR(zb.x(), std::sin(a) * std::cos(p), 1e-6);
  EXPECT_NEAR(zb.y(), std::cos(a) * std::cos(p), 1e-6);
  EXPECT_NEAR(zb.z(), std::sin(p), 1e-6);
  // 35 mm equivalent 28 mm over the 160 px side.
  ASSERT_TRUE((*rows)[0].fx_px.has_value());
  EXPECT_NEAR(*(*rows)[0].fx_px, 28.0 / 36.0 * 160, 1e-3);
  // The magnetic heading when allowed.
  StreetViewPhotoOptions magnetic;
  magnetic.accept_magnetic_heading = true;
  auto with_magnetic = WriteStreetViewCsvFromPhotos((dir / "photos").string(), csv, magnetic);
  ASSERT_TRUE(with_magnetic.ok());
  EXPECT_EQ(with_magnetic->written, 3);
  // No usable photo: an error naming the reason.
  fs::create_directories(dir / "bad");
  WritePhoto((dir / "bad/x.jpg").string(), 13.0, "", 0.0);
  auto none = WriteStreetViewCsvFromPhotos((dir / "bad").string(), csv, {});
  EXPECT_EQ(none.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteStreetViewCsvFromPhotos((dir / "missing").string(), csv, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace geoloc
