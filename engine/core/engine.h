// The one shape of a localization engine (ortho today; street view, landmarks, markers later):
// a cheap "does the map hold my data near this prior" check, and Localize, which turns a
// KeyframeInput into zero or more absolute camera-pose candidates with covariance, or a reason
// why there is none. Engines read the map only through common/map's ReferenceStore, know
// nothing of gRPC, sessions or fusion, and are shared by all sessions (thread-safe).
#pragma once

#include <any>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "common/map/reference_store.h"
#include "engine/core/keyframe_input.h"

namespace geoloc::engine {

// One absolute camera pose an engine found.
struct FixCandidate {
  ReferenceKind source = ReferenceKind::kUnspecified;  // the kind of map data it came from
  int64_t reference_id = 0;  // the map reference it matched, 0 for a mosaic of references
  Rigid3d enu_from_cam;      // camera pose in the map's ENU frame
  // Covariance of [east, north, up, rot_east, rot_north, rot_up] (metres, radians; rotation as
  // a small left perturbation of enu_from_cam in ENU).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e6;
  int inliers = 0;      // correspondences supporting the pose
  double score = 0;     // engine-specific quality in [0, 1], higher is better
  std::string summary;  // human-readable, e.g. the registration's summary
  // Engine-specific result for consumers that know the engine (OrthoEngine: OrthoRegistration,
  // which object geolocation needs); empty when there is nothing more.
  std::any detail;
};

// One fiducial marker an engine saw in the keyframe (MarkerEngine), surveyed (its detection is
// also a fix) or not (the session geolocates it from several keyframes).
struct MarkerSighting {
  std::string dictionary;       // e.g. "DICT_4X4_50"
  int marker_id = 0;
  bool surveyed = false;        // in the map
  std::array<Eigen::Vector2d, 4> corners_px = {};  // raw pixels, marker TL, TR, BR, BL
  double size_m = 0;            // printed side length used for the pose; 0 when unknown
  bool has_pose = false;
  Rigid3d cam_from_marker;      // valid when has_pose
  // [t_x, t_y, t_z, w_x, w_y, w_z] of cam_from_marker in the camera frame (m, rad).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
};

struct EngineResult {
  std::vector<FixCandidate> fixes;  // best first; empty when the engine could not localize
  std::string reason;               // why there is no fix (set whenever `fixes` is empty)
  double elapsed_ms = 0;            // wall time of Localize
  std::vector<MarkerSighting> markers;  // fiducial markers seen (marker engine), else empty
};

class Engine {
 public:
  virtual ~Engine() = default;

  // Short stable name ("ortho"): prefixes reasons and log lines.
  virtual const char* name() const = 0;
  // The kind of map data this engine uses.
  virtual ReferenceKind kind() const = 0;
  // Cheap (one index lookup, no image work): whether the map holds this engine's data where
  // `input`'s priors say the camera may see. False when the engine needs a prior it lacks.
  virtual absl::StatusOr<bool> HasDataNear(const KeyframeInput& input) const = 0;
  // "Could not localize" is OK with no fixes and the reason; errors are INVALID_ARGUMENT (bad
  // input) or store failures. Thread-safe.
  virtual absl::StatusOr<EngineResult> Localize(const KeyframeInput& input) const = 0;
};

}  // namespace geoloc::engine
