// PoseTracker and PredictPose: session bookkeeping and VO extrapolation of global poses.
#include "client/pose_tracker.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

bool HasGlobalPose(const v1::KeyframePose& pose) {
  return (pose.status() == v1::POSE_STATUS_LOCALIZED ||
          pose.status() == v1::POSE_STATUS_PREDICTED) &&
         pose.has_position();
}

}  // namespace

absl::StatusOr<PredictedPose> PredictPose(const v1::KeyframePose& base,
                                          const Rigid3& vo_from_cam_k,
                                          const Rigid3& vo_from_cam_now) {
  if (!HasGlobalPose(base)) {
    return absl::NotFoundError(
        absl::StrCat("keyframe ", base.seq(), " has no global pose (status ",
                     v1::PoseStatus_Name(base.status()), ")"));
  }
  if (!(base.metric_scale() > 0) || !std::isfinite(base.metric_scale())) {
    return absl::FailedPreconditionError(
        absl::StrCat("metric scale unknown at keyframe ", base.seq()));
  }
  const v1::Quaternion& q = base.enu_from_cam();
  if (!base.has_enu_from_cam() ||
      std::abs(std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z()) - 1) >
          1e-3) {
    return absl::FailedPreconditionError(
        absl::StrCat("keyframe ", base.seq(), " has no valid enu_from_cam orientation"));
  }
  // cam_k_from_cam_now in VO units; scale its translation to metres.
  const Rigid3 cam_k_from_now = Compose(Inverse(vo_from_cam_k), vo_from_cam_now);
  const Quat enu_from_cam_k = QuatFromProto(base.enu_from_cam());
  PredictedPose out;
  out.base_seq = base.seq();
  out.base_status = base.status();
  out.metric_scale = base.metric_scale();
  out.enu_from_cam = Normalized(Multiply(enu_from_cam_k, cam_k_from_now.rotation));
  out.offset_enu_m =
      Scale(base.metric_scale(), Rotate(enu_from_cam_k, cam_k_from_now.translation));
  const Wgs84Position origin{base.position().latitude_deg(), base.position().longitude_deg(),
                             base.position().height_m()};
  out.position = OffsetWgs84(origin, out.offset_enu_m);
  return out;
}

absl::Status PoseTracker::RecordSent(const v1::Keyframe& keyframe, Clock::time_point sent_at) {
  if (any_sent_ && keyframe.seq() <= last_sent_seq_) {
    return absl::InvalidArgumentError(absl::StrCat("keyframe seq ", keyframe.seq(),
                                                   " not above the previous seq ",
                                                   last_sent_seq_));
  }
  Sent sent;
  sent.vo_from_cam = Rigid3FromProto(keyframe.vo_from_cam());
  sent.vo_segment = keyframe.vo_segment();
  sent.sent_at = sent_at;
  sent_[keyframe.seq()] = sent;
  last_sent_seq_ = keyframe.seq();
  any_sent_ = true;
  return absl::OkStatus();
}

void PoseTracker::OnUpdate(const v1::FlightUpdate& update, Clock::time_point received_at) {
  switch (update.msg_case()) {
    case v1::FlightUpdate::kAck:
      OnAck(update.ack());
      break;
    case v1::FlightUpdate::kPose:
      OnPose(update.pose(), /*live=*/true, received_at);
      break;
    case v1::FlightUpdate::kTrajectory:
      for (const v1::KeyframePose& pose : update.trajectory().poses()) {
        OnPose(pose, /*live=*/false, received_at);
      }
      break;
    default:
      break;
  }
}

void PoseTracker::OnAck(const v1::KeyframeAck& ack) {
  const auto it = sent_.find(ack.seq());
  if (it == sent_.end()) {
    auto [unsent, inserted] = acks_unsent_.emplace(ack.seq(), false);
    if (inserted) ++acked_;
    if (ack.persisted() && !unsent->second) {
      unsent->second = true;
      ++persisted_;
    }
    return;
  }
  if (!it->second.acked) {
    it->second.acked = true;
    ++acked_;
    ++acked_sent_;
  }
  if (ack.persisted() && !it->second.persisted) {
    it->second.persisted = true;
    ++persisted_;
  }
}

void PoseTracker::OnPose(const v1::KeyframePose& pose, bool live, Clock::time_point received_at) {
  if (live && !latency_.Get(pose.seq()).has_value()) {
    const auto it = sent_.find(pose.seq());
    if (it != sent_.end()) {
      latency_.Add(pose.seq(), std::chrono::duration<double, std::milli>(
                                   received_at - it->second.sent_at).count());
    }
  }
  poses_[pose.seq()] = pose;
}

absl::StatusOr<PredictedPose> PoseTracker::CurrentPose(const Rigid3& latest_vo_from_cam) const {
  for (auto it = poses_.rbegin(); it != poses_.rend(); ++it) {
    const v1::KeyframePose& base = it->second;
    if (!HasGlobalPose(base)) continue;
    const auto sent = sent_.find(base.seq());
    if (sent == sent_.end()) {
      return absl::FailedPreconditionError(absl::StrCat(
          "newest global pose is for keyframe ", base.seq(), ", not sent in this session"));
    }
    const auto last = sent_.find(last_sent_seq_);
    if (last != sent_.end() && last->second.vo_segment != sent->second.vo_segment) {
      return absl::FailedPreconditionError(absl::StrCat(
          "VO segment changed (", sent->second.vo_segment, " -> ", last->second.vo_segment,
          ") since keyframe ", base.seq(), " had its global pose"));
    }
    return PredictPose(base, sent->second.vo_from_cam, latest_vo_from_cam);
  }
  return absl::NotFoundError("no LOCALIZED or PREDICTED pose received yet");
}

}  // namespace geoloc
