// Command-line front end of geoloc-client (CLI11, common/util/cli.h): the fly / info / localize
// subcommands. Exit codes: 0 success, 1 failure (message on stderr), 2 usage error.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "client/pose_math.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

// Gimbal-style angles of a camera orientation (proto CameraAttitude's convention): yaw = heading
// of the optical axis clockwise from north in [0, 360), pitch = its elevation (-90 nadir), roll
// about it (clockwise seen from behind the camera). Degrees.
struct GimbalAngles {
  double roll_deg = 0;
  double pitch_deg = 0;
  double yaw_deg = 0;
};

// The gimbal angles of `enu_from_cam` (OpenCV camera axes). Written here rather than taken from
// common/geo/attitude.h because the client may not link Eigen; the same ZYX decomposition.
GimbalAngles GimbalAnglesOf(const Quat& enu_from_cam);

// "ROLL,PITCH,YAW,TILT_SIGMA[,YAW_SIGMA]" (degrees; YAW_SIGMA defaults to 180 = heading unknown).
// INVALID_ARGUMENT naming the problem: not numbers, pitch outside [-90, 90], sigmas <= 0.
absl::StatusOr<v1::CameraAttitude> ParseCameraAttitude(absl::string_view text);

// "LAT,LON,H,SIGMA" (degrees, WGS84 ellipsoidal metres, 1-sigma metres for both axes).
absl::StatusOr<v1::GnssPrior> ParseGnssPrior(absl::string_view text);

// Runs `geoloc-client <args>` (args exclude the program name); returns the exit code.
int RunClientCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace geoloc
