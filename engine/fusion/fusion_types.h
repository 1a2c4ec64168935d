// Inputs and outputs of the session fusion engine (SessionFusion): VO keyframes with optional
// GNSS / IMU attitude, absolute fixes from the registrars, and the fused global pose per keyframe.
// Frames: ENU is the session's local East-North-Up frame (common/geo LocalFrame), VO is the
// arbitrary frame of one VO segment (unknown scale), cam is the camera (OpenCV axes).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "common/geometry/rigid3.h"

namespace geoloc {

enum class FixSource { kNone, kOrtho, kStreetView, kLandmark, kMarker, kGnss };
enum class PoseState { kNotInitialized, kPredicted, kLocalized };

const char* FixSourceName(FixSource source);
const char* PoseStateName(PoseState state);

// A GNSS position for one keyframe, in the session ENU frame.
struct GnssObservation {
  Eigen::Vector3d position_in_enu = Eigen::Vector3d::Zero();  // m
  double horizontal_sigma_m = 5;                              // 1-sigma, > 0
  double vertical_sigma_m = 10;                               // 1-sigma, > 0
};

// IMU attitude of the camera for one keyframe (the server composes body attitude with the
// body-to-camera extrinsics). Tilt (roll/pitch, i.e. the gravity direction) is used with
// `tilt_sigma_rad`; yaw only when `yaw_sigma_rad` > 0 (magnetometer heading is often unusable).
struct AttitudeObservation {
  Eigen::Quaterniond enu_from_cam = Eigen::Quaterniond::Identity();
  double tilt_sigma_rad = 0.01;  // > 0
  double yaw_sigma_rad = 0;      // <= 0: yaw not observed
};

// Height of the camera for one keyframe from a barometer or a rangefinder, as the ENU up
// coordinate of the session frame: the server converts a barometric (WGS84 ellipsoidal) height,
// or AGL + the map's DEM height under the current estimate, into the session's up axis.
struct HeightObservation {
  double up_m = 0;     // camera centre's ENU up, m
  double sigma_m = 1;  // 1-sigma, > 0 (include the barometer's offset / the DEM's error)
};

struct KeyframeInput {
  uint64_t seq = 0;         // strictly increasing within a session
  double timestamp_s = 0;   // capture time, non-decreasing
  Rigid3d vo_from_cam;      // camera pose in its VO segment's frame (VO units)
  uint32_t vo_segment = 0;  // changes when the VO resets: a new, unrelated VO frame
  std::optional<GnssObservation> gnss;
  std::optional<AttitudeObservation> attitude;
  std::optional<HeightObservation> height;
};

// An absolute fix for an already-added keyframe (from the ortho / street-view / landmark /
// marker registrars): the camera centre in ENU with its covariance, optionally the orientation.
struct Fix {
  uint64_t seq = 0;
  Eigen::Vector3d position_in_enu = Eigen::Vector3d::Zero();  // camera centre, m
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();   // m^2, symmetric PD
  std::optional<Eigen::Quaterniond> enu_from_cam;             // orientation, if measured
  double rotation_sigma_rad = 0.02;                           // > 0 when enu_from_cam set
  FixSource source = FixSource::kOrtho;
};

struct FusedPose {
  uint64_t seq = 0;
  PoseState state = PoseState::kNotInitialized;
  Rigid3d enu_from_cam;  // unset (identity) if kNotInitialized
  Eigen::Matrix3d position_covariance = Eigen::Matrix3d::Zero();  // m^2, ENU
  double heading_sigma_deg = 0;  // 1-sigma of the rotation about ENU up
  double metric_scale = 0;       // metres per VO unit at this keyframe, 0 if unknown
  FixSource last_fix_source = FixSource::kNone;  // newest fix used in this session
  uint64_t fix_count = 0;                        // fixes used (inliers) so far in this session
  std::string reason;  // why kNotInitialized / kPredicted, empty if localized
};

// OK when the pose is a valid rotation + finite translation and the optional observations have
// finite values and positive sigmas.
absl::Status ValidateKeyframeInput(const KeyframeInput& keyframe);
// OK when position is finite, covariance symmetric positive definite with sigmas in
// (1e-4 m, 1e5 m), and the optional rotation valid with a positive sigma.
absl::Status ValidateFix(const Fix& fix);

}  // namespace geoloc
