// Reader of a recorded flight directory, the input of `geoloc-client fly DIR`.
// Every error is INVALID_ARGUMENT (NOT_FOUND for a missing required file) naming file:line.
//
// Flight directory format
// -----------------------
//   camera.yaml      required. See camera_yaml.h: width, height, fx, fy, cx, cy (pixels),
//                    optional `distortion: [k1, k2, p1, p2, k3]` (0, 4, 5 or 8 values, OpenCV
//                    order), optional `model: pinhole`; or a ROS camera_info YAML.
//   frames/*.jpg     required. One JPEG per keyframe (.jpg/.jpeg, any case), sorted by file
//                    name; the i-th file (0-based) is the i-th data line of vo.csv, seq = i+1.
//                    The number of images must equal the number of vo.csv lines.
//   vo.csv           required. TUM trajectory, whitespace separated, '#' comment lines:
//                    `t tx ty tz qx qy qz qw [segment]` = capture time (s, strictly
//                    increasing), camera pose vo_from_cam (VO units, Hamilton quaternion,
//                    normalised on read; |q| must be within 1e-2 of 1), optional VO segment
//                    id (non-negative integer, default 0; increments when the VO resets).
//   gnss.csv         optional. Header `t,latitude_deg,longitude_deg,height_m,
//                    horizontal_sigma_m,vertical_sigma_m` (WGS84, height above the ellipsoid,
//                    1-sigma metres > 0).
//   attitude.csv     optional. Header `t,roll_deg,pitch_deg,yaw_deg,sigma_deg` (body in ENU,
//                    ZYX; yaw clockwise from north, wrapped into [0, 360); sigma > 0).
//   camera_attitude.csv optional. Header `t,roll_deg,pitch_deg,yaw_deg,tilt_sigma_deg,
//                    yaw_sigma_deg`: the camera's own (gimbal) attitude, as v1::CameraAttitude
//                    (yaw of the optical axis clockwise from north, pitch -90 = nadir; sigmas
//                    > 0, yaw_sigma >= 180 = heading unknown). geoloc-photos import writes it.
//   camera_mount.csv optional. Header `qw,qx,qy,qz`, one row: body_from_cam (camera axes to
//                    body FRD axes), sent as SessionStart.body_from_cam.
//   detections.csv   optional. Header `t,track_id,class_name,x_min,y_min,x_max,y_max,score`
//                    (box in pixels, min <= max; score in [0, 1]).
//   map_points.csv   optional. Header `t,point_id,x,y,z,u,v` (point in the VO frame, VO
//                    units; u, v its pixel observation in the keyframe).
// The optional files are RFC 4180 CSV (common/util/csv.h): quoted fields, '#' comment lines;
// the header must name the columns above, in any order (other columns are ignored).
// Rows of the optional files attach to the keyframe whose t is within 1 ms of theirs (the
// nearest row wins for gnss/attitude); rows matching no keyframe are ignored and counted.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

struct FlightFrame {
  std::string image_path;   // frames/<name>.jpg
  v1::Keyframe keyframe;    // everything except the JPEG bytes (see LoadKeyframe)
};

struct FlightDirectory {
  std::string root;
  v1::CameraIntrinsics camera;
  std::optional<v1::Quaternion> body_from_cam;  // camera_mount.csv, when present
  std::vector<FlightFrame> frames;
  // File name -> rows whose t matched no keyframe (ignored); absent when all matched.
  std::map<std::string, int> unmatched_rows;
};

// Timestamps closer than this attach an optional row to a keyframe, seconds.
inline constexpr double kAttachToleranceS = 1e-3;

// Reads and validates the whole directory (not the JPEG bytes).
absl::StatusOr<FlightDirectory> ReadFlightDirectory(const std::string& dir);

// The frame's keyframe with its JPEG bytes loaded. INVALID_ARGUMENT for an empty file.
absl::StatusOr<v1::Keyframe> LoadKeyframe(const FlightFrame& frame);

}  // namespace geoloc
