// geoloc-photos streetview: a folder of geotagged street-level JPEGs (issue 11 item 1b) becomes
// the street-view CSV that `geoloc-map import-streetview` reads (db/importers/
// streetview_importer.h): image (relative to the CSV), lat, lon, h (WGS84 ellipsoidal:
// EXIF GPSAltitude above mean sea level + the EGM96 undulation, or the DJI XMP absolute
// altitude likewise), heading_deg (EXIF GPSImgDirection, true north; else the DJI gimbal yaw),
// pitch_deg / roll_deg (the DJI gimbal's, else 0: a level camera), and fx,fy,cx,cy when the
// EXIF gives the focal length with the sensor size or the 35 mm equivalent (else the importer's
// --hfov-deg). A photo without GPS position, altitude or heading is left out with the reason
// (a street view needs its full pose); a magnetic GPSImgDirection (ref M) is used only with
// `accept_magnetic_heading`.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

struct StreetViewPhotoOptions {
  bool accept_magnetic_heading = false;
  double default_height_m = 0;  // > 0: used as ellipsoidal height for photos without altitude
};

struct StreetViewPhotoReport {
  int photos = 0, written = 0;
  std::vector<std::string> skipped;  // "<file>: <reason>"
};

// Writes `csv_path` (its folder must hold, or reach by relative path, the photos). Errors:
// INVALID_ARGUMENT when the folder has no JPEG or no photo has a full pose, NOT_FOUND when the
// geoid grid is missing, INTERNAL on I/O.
absl::StatusOr<StreetViewPhotoReport> WriteStreetViewCsvFromPhotos(
    const std::string& photo_dir, const std::string& csv_path,
    const StreetViewPhotoOptions& options);

}  // namespace geoloc
