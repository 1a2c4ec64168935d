// geoloc-photos import: a folder of geotagged photos (EXIF GPS; DJI XMP gimbal attitude and
// altitudes when present, read with exiv2) becomes a flight directory (client/flight_directory.h):
//   frames/NNNNNN_<name>.jpg  the photos in capture order (copied, not re-encoded)
//   camera.yaml               from --camera, else EXIF focal length + sensor size (focal plane
//                             resolution) or the 35 mm equivalent (36 mm = the longer side)
//   vo.csv                    one VO segment per photo (a photo set has no odometry; identity
//                             pose, segment = index, so fusion gets no relative constraint)
//   gnss.csv                  EXIF GPS; height = GPSAltitude (above mean sea level by the EXIF
//                             standard) + EGM96 undulation = WGS84 ellipsoidal
//   camera_attitude.csv       DJI gimbal roll/pitch/yaw (geoloc.v1.CameraAttitude convention)
//   import.json               per photo: what was read, which altitude, the geoid undulation
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

// What one photo's metadata says (NaN / nullopt where absent).
struct PhotoMetadata {
  std::string path;
  int width = 0, height = 0;  // pixels of the stored image
  int orientation = 1;        // EXIF orientation (only 1 is supported for registration)
  std::string make, model;
  double capture_time_s = NAN;  // DateTimeOriginal (+ SubSecTimeOriginal), seconds, as UTC
  double latitude_deg = NAN, longitude_deg = NAN;
  double gps_altitude_m = NAN;  // EXIF GPSAltitude (signed by GPSAltitudeRef)
  double focal_mm = NAN, focal_35mm = NAN;
  double sensor_width_mm = NAN, sensor_height_mm = NAN;  // from the focal plane resolution
  // DJI XMP (drone-dji namespace).
  std::optional<double> gimbal_roll_deg, gimbal_pitch_deg, gimbal_yaw_deg, flight_yaw_deg;
  std::optional<double> relative_altitude_m, absolute_altitude_m;
};

// Reads EXIF/XMP of one photo. INVALID_ARGUMENT naming the file when exiv2 cannot read it.
absl::StatusOr<PhotoMetadata> ReadPhotoMetadata(const std::string& path);

struct PhotoImportOptions {
  std::string camera_yaml;         // used instead of the EXIF camera when given
  double horizontal_sigma_m = 5;   // consumer GNSS
  double vertical_sigma_m = 10;
  double tilt_sigma_deg = 2;       // gimbal pitch / roll
  double yaw_sigma_deg = 30;       // gimbal yaw (often wrong; see CameraAttitude)
  bool geoid = true;               // convert MSL altitudes with EGM96 (else refuse)
};

struct PhotoImportReport {
  int photos = 0, with_gps = 0, with_gimbal = 0;
  std::string camera_source;  // "--camera FILE", "EXIF focal + sensor", "EXIF 35 mm equivalent"
  std::vector<PhotoMetadata> metadata;
};

// Imports every *.jpg / *.jpeg in `photo_dir` (sorted by capture time, then name) into
// `out_dir` (created; existing frames/ there is an error). Photos without GPS are imported
// without a gnss row. INVALID_ARGUMENT for mixed image sizes, no camera information, or no
// usable geoid when altitudes need one.
absl::StatusOr<PhotoImportReport> ImportPhotoSet(const std::string& photo_dir,
                                                 const std::string& out_dir,
                                                 const PhotoImportOptions& options);

}  // namespace geoloc
