// Glue between the wire protocol / session state and the localization engines (engine/core):
// camera models, priors (position, camera attitude, AGL) and detections in; the engines run on
// one shared KeyframeInput; fixes for fusion and single-photo poses out.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "common/geo/geodetic.h"
#include "engine/core/engine.h"
#include "engine/fusion/fusion_types.h"
#include "geoloc/v1/localization.pb.h"
#include "server/map_context.h"

namespace geoloc {

CameraModel ToCameraModel(const v1::CameraIntrinsics& camera);
std::vector<DetectionBox> ToDetectionBoxes(const v1::Keyframe& keyframe);
// The keyframe's VO map-point observations (validated: finite) for the engines.
std::vector<engine::MapPointObservation> ToMapPointObservations(const v1::Keyframe& keyframe);

// The camera mount of a (validated) SessionStart; nullopt when unset.
std::optional<Eigen::Quaterniond> BodyFromCam(const v1::SessionStart& start);

// The camera attitude the aircraft's sensors report, in the map's ENU frame: `camera` (gimbal
// angles) when given, else `body` (aerospace ZYX body attitude) composed with `body_from_cam`
// when both are given; nullopt otherwise. Wire attitudes are relative to north and up at the
// aircraft (`at`); the map's ENU axes differ from those by the meridian convergence between
// `at` and the map origin, which is applied here. Body attitude has one sigma for all axes.
std::optional<engine::CameraAttitudePrior> SensorCameraAttitude(
    const MapContext& map, const v1::CameraAttitude* camera, const v1::AttitudePrior* body,
    const std::optional<Eigen::Quaterniond>& body_from_cam, const GeodeticPoint& at);

// Fusion's view of the same attitude (heading unobserved when its sigma is >= 180 deg).
AttitudeObservation ToAttitudeObservation(const engine::CameraAttitudePrior& attitude);

// The priors of a keyframe: position = the fused pose when placed and tighter than the GNSS
// prior, else the GNSS prior, else none (no global search in this build). Attitude = the
// sensors' (`sensor`) when given, else the fused rotation when the fused pose is the position
// prior (tilt and heading sigma = max(1 deg, fused heading sigma)). AGL from the rangefinder.
// The fused metric scale (metres per VO unit) when the fused pose has one.
void SetKeyframePriors(const MapContext& map, const v1::Keyframe& keyframe, const FusedPose& fused,
                       const std::optional<engine::CameraAttitudePrior>& sensor,
                       engine::KeyframeInput* input);
// The priors of a single-photo request: GNSS prior, its CameraAttitude (at the GNSS position,
// else at the map origin), AGL. A body AttitudePrior cannot be used: a request has no mount.
void SetRequestPriors(const MapContext& map, const v1::LocalizeFrameRequest& request,
                      engine::KeyframeInput* input);

FixSource ToFixSource(ReferenceKind kind);
// A fusion fix from a candidate (camera centre, 3x3 covariance, orientation).
Fix ToFix(uint64_t seq, const engine::FixCandidate& fix);
// The wire pose of one fix on its own (LocalizeFrame, no session): LOCALIZED from its source.
v1::KeyframePose FixToWirePose(const MapContext& map, const engine::FixCandidate& fix);

// What the map's engines made of one input.
struct EnginesOutcome {
  struct Found {
    const engine::Engine* engine = nullptr;
    engine::FixCandidate fix;
  };
  std::vector<Found> fixes;             // in engine order, each engine's best first
  std::vector<std::string> notes;       // "<engine>: <why no fix>", one per engine without one
  int engines_run = 0;                  // engines that had data near the priors and ran
  std::vector<engine::MarkerSighting> markers;  // fiducial markers the engines saw
  absl::Status first_error;             // the first engine / decode error (also in notes)
};

// Runs every engine of `map` that has data near `input`'s priors on `input`, decoding `encoded`
// into input->image first when any will run and the image is not decoded yet. Engines run one
// after another on the calling thread: callers are already tasks on the server's bounded pool
// (one per session), so waiting there for sub-tasks on the same pool could deadlock once every
// worker did the same, and the sessions already keep the cores busy.
EnginesOutcome RunEngines(const MapContext& map, const std::string& encoded,
                          engine::KeyframeInput* input);

// The fix with the smallest horizontal position variance; nullptr when there is none.
const EnginesOutcome::Found* BestFix(const EnginesOutcome& outcome);

}  // namespace geoloc
