// Client-side bookkeeping of one Fly session: what was sent (VO pose, send time per seq),
// which keyframes were acked / persisted, the newest global pose per seq after trajectory
// corrections, latency, and CurrentPose(): the newest global pose carried forward by VO.
// Thread-compatible; GeolocClient serialises access with its mutex.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/latency_stats.h"
#include "client/pose_math.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

// A global camera pose extrapolated from the newest LOCALIZED/PREDICTED keyframe pose.
struct PredictedPose {
  uint64_t base_seq = 0;                  // keyframe whose global pose was carried forward
  v1::PoseStatus base_status = v1::POSE_STATUS_UNSPECIFIED;
  Wgs84Position position;                 // WGS84, ellipsoidal height
  Quat enu_from_cam;                      // orientation in the ENU tangent frame at the base fix
  Vec3 offset_enu_m;                      // camera displacement since the base keyframe, ENU m
  double metric_scale = 0;                // metres per VO unit used
};

// world_from_cam_now = world_from_cam_k * inverse(vo_from_cam_k) * vo_from_cam_now, with the
// VO translation scaled by base.metric_scale (i.e. the Sim(3) enu_from_vo fixed by keyframe k)
// and the ENU offset turned into WGS84 by OffsetWgs84 (see its error bound; the ENU axes at
// the new position differ from those at the fix by meridian convergence, ~dlon*sin(lat),
// 0.01 deg per km at mid latitudes, not applied). NOT_FOUND if `base` has no global position,
// FAILED_PRECONDITION if its metric_scale is not > 0 or its enu_from_cam is unset/not unit.
absl::StatusOr<PredictedPose> PredictPose(const v1::KeyframePose& base,
                                          const Rigid3& vo_from_cam_k,
                                          const Rigid3& vo_from_cam_now);

class PoseTracker {
 public:
  using Clock = std::chrono::steady_clock;

  // Records a keyframe about to be written. INVALID_ARGUMENT unless seq > every earlier seq.
  absl::Status RecordSent(const v1::Keyframe& keyframe, Clock::time_point sent_at);
  // Updates the tracker from one server message (acks, poses, trajectory corrections).
  void OnUpdate(const v1::FlightUpdate& update, Clock::time_point received_at);

  // Newest LOCALIZED/PREDICTED pose composed with the VO motion since its keyframe, assuming
  // `latest_vo_from_cam` is in the VO segment of the last keyframe sent. NOT_FOUND when no
  // global pose yet; FAILED_PRECONDITION when its scale is unknown, the VO segment changed
  // since that keyframe, or its VO pose was not sent in this session.
  absl::StatusOr<PredictedPose> CurrentPose(const Rigid3& latest_vo_from_cam) const;

  uint64_t sent_count() const { return sent_.size(); }
  uint64_t acked_count() const { return acked_; }
  uint64_t persisted_count() const { return persisted_; }
  // Keyframes sent but not yet acked.
  uint64_t unacked_count() const { return sent_.size() - acked_sent_; }
  uint64_t last_sent_seq() const { return last_sent_seq_; }
  const LatencyStats& latency() const { return latency_; }
  // Final pose per seq (live pose, overwritten by later corrections).
  const std::map<uint64_t, v1::KeyframePose>& poses() const { return poses_; }

 private:
  struct Sent {
    Rigid3 vo_from_cam;
    uint32_t vo_segment = 0;
    Clock::time_point sent_at;
    bool acked = false;
    bool persisted = false;
  };
  void OnAck(const v1::KeyframeAck& ack);
  void OnPose(const v1::KeyframePose& pose, bool live, Clock::time_point received_at);

  std::map<uint64_t, Sent> sent_;
  std::map<uint64_t, v1::KeyframePose> poses_;
  LatencyStats latency_;
  uint64_t last_sent_seq_ = 0;
  bool any_sent_ = false;
  uint64_t acked_ = 0;       // distinct seqs acked (sent or not)
  uint64_t acked_sent_ = 0;  // distinct sent seqs acked
  uint64_t persisted_ = 0;   // distinct seqs acked with persisted = true
  std::map<uint64_t, bool> acks_unsent_;  // acks for seqs not sent here (resume): persisted
};

}  // namespace geoloc
