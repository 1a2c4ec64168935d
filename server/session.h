// One drone's session, independent of gRPC: validates and persists keyframes in order and
// produces the updates to stream back. The Fly reactor runs Start and IngestKeyframe on one
// SerialQueue and AnswerKeyframe / End on another (see IngestKeyframe for what may overlap).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <utility>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "engine/core/engine.h"
#include "engine/fusion/session_fusion.h"
#include "engine/localization/markers/marker_session.h"
#include "engine/localization/object_geolocator.h"
#include "engine/localization/ortho_types.h"
#include "geoloc/v1/localization.pb.h"
#include "server/map_context.h"
#include "server/serving_state.h"
#include "server/validation.h"

namespace geoloc {

struct SessionOptions {
  bool allow_store_images = false;  // server policy: keep keyframe JPEGs when the client asks
  FusionOptions fusion;             // per-session VO + fixes fusion (common/fusion)
  InputLimits limits;               // per-message cost bounds
  double resume_ttl_s = 24 * 3600;  // a token expires this long after the last keyframe
  // Server-wide registry of sessions with a live writer and the metrics; null in unit tests
  // that run one Session alone (then nothing is claimed or recorded).
  ServingState* serving = nullptr;
  // Markers that are not in the map, seen by the marker engine over several keyframes, are
  // geolocated from the session's fused camera poses (MarkerSessionAccumulator) and answered as
  // ObjectUpdates (track_id MarkerTrackId, class "marker:<dictionary>:<id>").
  bool geolocate_markers = true;
  MarkerSessionOptions markers;
};

// How one keyframe's turn came: how long it waited for a worker, and whether the server is
// overloaded enough that the engines must be skipped (answered fusion-only, marked degraded).
struct KeyframeTurn {
  double queue_wait_ms = 0;
  bool degrade = false;
  std::string degrade_reason;  // why degrade is set (the answer's reason), e.g. its lateness
  // When set, the KeyframeAck is handed here as soon as the store committed the keyframe
  // (before the engines run), instead of being returned with the pose: a client learns that
  // its keyframe is safe in milliseconds even when the answer takes a second.
  std::function<void(v1::FlightUpdate)> send_ack_now;
};

class Session {
 public:
  // `options` must be valid (ServerOptions::Validate checks them).
  Session(const MapContext* map, SessionOptions options);
  ~Session();  // releases the session's writer claim

  // Creates (or, with a known resume token of the same drone, resumes) the persisted session
  // and claims it as this stream's (one writer per session). INVALID_ARGUMENT for a bad
  // SessionStart; NOT_FOUND / PERMISSION_DENIED for an unknown, foreign or expired token;
  // FAILED_PRECONDITION for an ended session; ABORTED while another stream writes the session
  // (retry once that stream is gone: the server closes silent streams after its idle timeout).
  absl::StatusOr<v1::SessionAccepted> Start(const v1::SessionStart& start);

  // Validates, persists and answers one keyframe. Returns the updates to send, in order:
  // KeyframeAck (persisted = true only after the store committed it) then KeyframePose; or a
  // single Error when the keyframe is rejected (nothing persisted, session continues).
  // IngestKeyframe then AnswerKeyframe.
  std::vector<v1::FlightUpdate> ProcessKeyframe(const v1::Keyframe& keyframe,
                                                const KeyframeTurn& turn = {});

  // The two stages of ProcessKeyframe, which the Fly reactor runs on separate queues so that a
  // keyframe is acknowledged within milliseconds of arriving, ahead of the engines' turns.
  // Stage 1 validates and persists: `updates` is the KeyframeAck (and an Error when not
  // persisted), or a single Error for a rejected keyframe; `stored` when the store committed
  // it, and then AnswerKeyframe must follow for it, in seq order. Stage 1 of one keyframe may
  // run while stage 2 of an earlier one runs on another thread (they share no mutable state:
  // stage 1 owns last_seq), but never two stage-1 or two stage-2 calls at once.
  struct IngestResult {
    std::vector<v1::FlightUpdate> updates;
    bool stored = false;
  };
  IngestResult IngestKeyframe(const v1::Keyframe& keyframe);
  // Stage 2: fusion, the engines (unless turn.degrade), the pose logged; returns the
  // KeyframePose and any ObjectUpdates.
  std::vector<v1::FlightUpdate> AnswerKeyframe(const v1::Keyframe& keyframe,
                                               const KeyframeTurn& turn = {});

  // Marks the session ended in the store.
  absl::Status End();

  // True when fixes arrived since the last full optimization, or when a resumed session has the
  // corrections of its replay to resend.
  bool NeedsOptimize() const;
  // Full re-optimization (may run on another thread than ProcessKeyframe: SessionFusion is
  // thread-safe). Logs the corrected poses and returns one TrajectoryUpdate, or nothing when
  // no pose moved.
  std::vector<v1::FlightUpdate> Optimize();

  bool started() const { return record_.id != 0; }
  uint64_t last_seq() const { return record_.last_seq; }
  const std::string& public_id() const { return record_.public_id; }
  const std::string& drone_id() const { return record_.drone_id; }

 private:
  v1::KeyframePose EstimatePose(const v1::Keyframe& keyframe, const KeyframeTurn& turn);
  void Record(const char* stage, std::chrono::steady_clock::time_point since) const;
  // The camera attitude the keyframe's sensors report (its CameraAttitude, else its body
  // attitude through the session's camera mount), in the map's ENU frame; nullopt when neither.
  std::optional<engine::CameraAttitudePrior> SensorAttitude(const v1::Keyframe& keyframe) const;
  // Runs the map's engines that have data near the keyframe's priors and hands their fixes to
  // fusion; returns the fused pose refreshed with them, or `fused` and a note saying why there
  // is no fix.
  FusedPose AddEngineFixes(const v1::Keyframe& keyframe, const FusedPose& fused,
                           const std::optional<engine::CameraAttitudePrior>& attitude,
                           std::string* note, std::vector<engine::MarkerSighting>* markers);
  // Geolocates the keyframe's detections through a successful registration; queues an
  // ObjectUpdate (and logs the object) for every track whose estimate moved beyond its sigma.
  void GeolocateObjects(const v1::Keyframe& keyframe, const OrthoRegistration& registration);
  // Adds the keyframe's marker sightings with its answered pose to the session's accumulators
  // and queues an ObjectUpdate (and logs the object) for every unknown marker that is newly
  // geolocated, whose estimate moved beyond half its sigma, tightened by a fifth or rests on
  // twice the keyframes of the one last answered.
  void GeolocateMarkers(const v1::Keyframe& keyframe,
                        const std::vector<engine::MarkerSighting>& sightings, const FusedPose& pose);
  // The client's detection tracks of a keyframe without an ortho registration (the ray path,
  // options_.markers.client_tracks): adds their box-centre rays from the answered pose to the
  // session's TrackRayAccumulator and queues an ObjectUpdate (and logs the object) for every
  // track newly geolocated, moved beyond its sigma or tightened (TakeIfChanged). Tracks the
  // ortho path geolocates are answered by it alone.
  void GeolocateTracksByRays(const v1::Keyframe& keyframe, const FusedPose& pose);
  // Queues the ObjectUpdate of one object and logs it in the results store (an Error update
  // too when the store refuses it).
  void QueueObjectUpdate(uint64_t seq, uint64_t track_id, const std::string& class_name,
                         const Eigen::Vector3d& enu, double sigma_m, int observations);
  // Feeds the keyframes already persisted for a resumed session back into fusion, in seq order,
  // each with what fusion consumed for it (`inputs`: observations as fusion took them, the
  // engines' fixes, then the window re-solve that followed them), so the resumed fusion state is
  // the one the session had; a keyframe without inputs (persisted but never answered, e.g. the
  // server died between its ack and its answer) is replayed from its record alone (VO + GNSS).
  void ReplayPersistedKeyframes(const std::vector<KeyframeRecord>& keyframes,
                                const std::vector<FusionInputsRecord>& inputs);

  const MapContext* map_;
  SessionOptions options_;
  SessionRecord record_;
  bool claimed_ = false;  // record_.id is claimed in options_.serving->live_sessions
  v1::CameraIntrinsics camera_;
  CameraModel camera_model_;
  std::optional<Eigen::Quaterniond> body_from_cam_;  // camera mount, when the client sent it
  std::optional<GeodeticPoint> last_position_;       // of the latest placed answer
  bool store_images_ = false;
  std::unique_ptr<SessionFusion> fusion_;
  // What fusion consumed for the keyframe being answered (stage 2 only), logged with its pose.
  FusionInputsRecord answer_inputs_;
  // The corrections the replay's full optimizations produced (newest per seq): the client had
  // them from the previous server unless that died before sending the last ones, so the first
  // Optimize() after a resume sends (and logs) them again with its own.
  mutable std::mutex replayed_mu_;
  std::map<uint64_t, FusedPose> replayed_corrections_;
  ObjectGeolocator objects_;                   // per-track ground points through ortho fixes
  uint64_t ortho_objects_seq_ = 0;  // the last keyframe whose tracks went through a registration
  // Client tracks by ray convergence (created on first use; like the markers' sightings, a
  // resumed session starts them afresh).
  std::optional<TrackRayAccumulator> track_rays_;
  std::vector<v1::FlightUpdate> object_updates_;  // produced while answering a keyframe
  // Unknown markers, per dictionary (the sightings of a resumed session's earlier keyframes
  // are not persisted: a resumed session starts them afresh), and what was last answered.
  std::map<std::string, MarkerSessionAccumulator> marker_accumulators_;
  std::map<std::pair<std::string, int>, GeolocatedMarker> markers_sent_;
};

// The ObjectUpdate track id of an unknown marker: bit 62 set, a 16-bit FNV-1a hash of the
// dictionary name, the marker id in the low 16 bits (client track ids should stay below 2^62).
uint64_t MarkerTrackId(const std::string& dictionary, int marker_id);

// 128 random bits as 32 hex characters (std::random_device).
std::string RandomHexId();

}  // namespace geoloc
