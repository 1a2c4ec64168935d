// Session: SessionStart handling, keyframe validation + persistence, pose answers.
#include "server/session.h"

#include <algorithm>
#include <any>
#include <chrono>
#include <cmath>
#include <random>
#include <set>

#include <Eigen/Eigenvalues>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/logging.h"
#include "server/engine_adapter.h"
#include "server/pose_convert.h"
#include "server/validation.h"

namespace geoloc {
namespace {

double NowUnixSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

v1::FlightUpdate ErrorUpdate(uint64_t seq, const absl::Status& status) {
  v1::FlightUpdate update;
  update.mutable_error()->set_seq(seq);
  update.mutable_error()->set_code(absl::StatusCodeToString(status.code()));
  update.mutable_error()->set_message(std::string(status.message()));
  return update;
}

KeyframeRecord ToRecord(int64_t session_id, const v1::Keyframe& k, bool keep_image) {
  KeyframeRecord r;
  r.session_id = session_id;
  r.seq = k.seq();
  r.timestamp_s = k.timestamp_s();
  r.received_unix_s = NowUnixSeconds();
  const auto& q = k.vo_from_cam().rotation();
  const auto& t = k.vo_from_cam().translation();
  r.vo_from_cam_q[0] = q.w();
  r.vo_from_cam_q[1] = q.x();
  r.vo_from_cam_q[2] = q.y();
  r.vo_from_cam_q[3] = q.z();
  r.vo_from_cam_t[0] = t.x();
  r.vo_from_cam_t[1] = t.y();
  r.vo_from_cam_t[2] = t.z();
  r.vo_segment = k.vo_segment();
  if (k.has_gnss()) {
    r.has_gnss = true;
    r.gnss_latitude_deg = k.gnss().position().latitude_deg();
    r.gnss_longitude_deg = k.gnss().position().longitude_deg();
    r.gnss_height_m = k.gnss().position().height_m();
    r.gnss_horizontal_sigma_m = k.gnss().horizontal_sigma_m();
    r.gnss_vertical_sigma_m = k.gnss().vertical_sigma_m();
  }
  r.image_bytes = k.has_jpeg() ? static_cast<uint32_t>(k.jpeg().size()) : 0;
  r.detection_count = k.detections_size();
  r.map_point_count = k.map_points_size();
  if (keep_image && k.has_jpeg()) r.jpeg = k.jpeg();
  return r;
}

PoseRecord ToRecord(int64_t session_id, const v1::KeyframePose& p) {
  PoseRecord r;
  r.session_id = session_id;
  r.seq = p.seq();
  r.status = p.status();
  r.latitude_deg = p.position().latitude_deg();
  r.longitude_deg = p.position().longitude_deg();
  r.height_m = p.position().height_m();
  r.enu_from_cam_q[0] = p.enu_from_cam().w();
  r.enu_from_cam_q[1] = p.enu_from_cam().x();
  r.enu_from_cam_q[2] = p.enu_from_cam().y();
  r.enu_from_cam_q[3] = p.enu_from_cam().z();
  for (int i = 0; i < 9 && i < p.position_covariance_enu().values_size(); ++i) {
    r.covariance_enu[i] = p.position_covariance_enu().values(i);
  }
  r.heading_sigma_deg = p.heading_sigma_deg();
  r.metric_scale = p.metric_scale();
  r.fix_source = p.last_fix_source();
  r.fix_count = p.fix_count();
  r.reason = p.reason();
  return r;
}

FusionInputsRecord ToFusionInputsRecord(int64_t session_id, const KeyframeInput& input) {
  FusionInputsRecord f;
  f.session_id = session_id;
  f.seq = input.seq;
  if (input.gnss) {
    f.has_gnss = true;
    for (int i = 0; i < 3; ++i) f.gnss_position_enu[i] = input.gnss->position_in_enu[i];
    f.gnss_horizontal_sigma_m = input.gnss->horizontal_sigma_m;
    f.gnss_vertical_sigma_m = input.gnss->vertical_sigma_m;
  }
  if (input.attitude) {
    f.has_attitude = true;
    const Eigen::Quaterniond& q = input.attitude->enu_from_cam;
    f.attitude_enu_from_cam_q[0] = q.w();
    f.attitude_enu_from_cam_q[1] = q.x();
    f.attitude_enu_from_cam_q[2] = q.y();
    f.attitude_enu_from_cam_q[3] = q.z();
    f.attitude_tilt_sigma_rad = input.attitude->tilt_sigma_rad;
    f.attitude_yaw_sigma_rad = input.attitude->yaw_sigma_rad;
  }
  if (input.height) {
    f.has_height = true;
    f.height_up_m = input.height->up_m;
    f.height_sigma_m = input.height->sigma_m;
  }
  return f;
}

// Restores the observations of `f` into `input` (whose VO pose and GNSS come from the keyframe
// record: the stored ones replace them as fusion took them).
void ApplyFusionInputs(const FusionInputsRecord& f, KeyframeInput* input) {
  input->gnss.reset();
  if (f.has_gnss) {
    GnssObservation g;
    g.position_in_enu = Eigen::Vector3d(f.gnss_position_enu[0], f.gnss_position_enu[1],
                                        f.gnss_position_enu[2]);
    g.horizontal_sigma_m = f.gnss_horizontal_sigma_m;
    g.vertical_sigma_m = f.gnss_vertical_sigma_m;
    input->gnss = g;
  }
  input->attitude.reset();
  if (f.has_attitude) {
    AttitudeObservation a;
    a.enu_from_cam = Eigen::Quaterniond(f.attitude_enu_from_cam_q[0], f.attitude_enu_from_cam_q[1],
                                        f.attitude_enu_from_cam_q[2], f.attitude_enu_from_cam_q[3]);
    a.tilt_sigma_rad = f.attitude_tilt_sigma_rad;
    a.yaw_sigma_rad = f.attitude_yaw_sigma_rad;
    input->attitude = a;
  }
  input->height.reset();
  if (f.has_height) input->height = HeightObservation{f.height_up_m, f.height_sigma_m};
}

FusionFixRecord ToFixRecord(const Fix& fix) {
  FusionFixRecord r;
  r.source = static_cast<int>(fix.source);
  for (int i = 0; i < 3; ++i) r.position_enu[i] = fix.position_in_enu[i];
  for (int i = 0; i < 9; ++i) r.covariance_enu[i] = fix.covariance(i / 3, i % 3);
  if (fix.enu_from_cam) {
    r.has_rotation = true;
    r.enu_from_cam_q[0] = fix.enu_from_cam->w();
    r.enu_from_cam_q[1] = fix.enu_from_cam->x();
    r.enu_from_cam_q[2] = fix.enu_from_cam->y();
    r.enu_from_cam_q[3] = fix.enu_from_cam->z();
  }
  r.rotation_sigma_rad = fix.rotation_sigma_rad;
  return r;
}

Fix FromFixRecord(uint64_t seq, const FusionFixRecord& r) {
  Fix fix;
  fix.seq = seq;
  fix.position_in_enu = Eigen::Vector3d(r.position_enu[0], r.position_enu[1], r.position_enu[2]);
  for (int i = 0; i < 9; ++i) fix.covariance(i / 3, i % 3) = r.covariance_enu[i];
  if (r.has_rotation) {
    fix.enu_from_cam = Eigen::Quaterniond(r.enu_from_cam_q[0], r.enu_from_cam_q[1],
                                          r.enu_from_cam_q[2], r.enu_from_cam_q[3]);
  }
  fix.rotation_sigma_rad = r.rotation_sigma_rad;
  fix.source = static_cast<FixSource>(r.source);
  return fix;
}

}  // namespace

uint64_t MarkerTrackId(const std::string& dictionary, int marker_id) {
  uint32_t hash = 2166136261u;
  for (unsigned char c : dictionary) hash = (hash ^ c) * 16777619u;
  const uint64_t folded = (hash >> 16) ^ (hash & 0xffffu);
  return (uint64_t{1} << 62) | (folded << 16) | (static_cast<uint64_t>(marker_id) & 0xffffu);
}

std::string RandomHexId() {
  std::random_device device;
  std::string out;
  for (int i = 0; i < 4; ++i) out += absl::StrFormat("%08x", device());
  return out;
}

Session::Session(const MapContext* map, SessionOptions options)
    : map_(map), options_(std::move(options)),
      fusion_(std::make_unique<SessionFusion>(options_.fusion)) {}

Session::~Session() {
  if (claimed_) {
    map_->db->ReleaseSessionWriter(record_.id);  // the results store's cluster-wide claim
    options_.serving->live_sessions.Release(record_.id);
  }
}

void Session::Record(const char* stage, std::chrono::steady_clock::time_point since) const {
  if (options_.serving != nullptr) options_.serving->metrics.Record(stage, MillisecondsSince(since));
}

absl::StatusOr<v1::SessionAccepted> Session::Start(const v1::SessionStart& start) {
  if (absl::Status s = ValidateSessionStart(start, options_.limits); !s.ok()) return s;
  v1::SessionAccepted accepted;
  if (!start.resume_token().empty()) {
    auto found = map_->db->FindSessionByResumeToken(start.resume_token());
    if (!found.ok()) {
      if (absl::IsNotFound(found.status())) {
        return absl::NotFoundError("resume_token does not name a session on this server");
      }
      return found.status();
    }
    if (found->drone_id != start.drone_id()) {
      return absl::PermissionDeniedError("resume_token belongs to another drone_id");
    }
    if (found->ended_unix_s != 0) {
      return absl::FailedPreconditionError(absl::StrCat(
          "session ", found->public_id, " has ended (SessionEnd was received); an ended "
          "session cannot be resumed: start a new one"));
    }
    auto keyframes = map_->db->ListKeyframes(found->id);
    if (!keyframes.ok()) return keyframes.status();
    double last_activity = found->started_unix_s;
    for (const KeyframeRecord& k : *keyframes) last_activity = std::max(last_activity, k.received_unix_s);
    if (NowUnixSeconds() - last_activity > options_.resume_ttl_s) {
      return absl::PermissionDeniedError(absl::StrFormat(
          "resume_token expired: session %s has had no keyframe for %.0f s (admission."
          "resume_ttl_s is %.0f s); start a new session",
          found->public_id, NowUnixSeconds() - last_activity, options_.resume_ttl_s));
    }
    if (options_.serving != nullptr) {
      // One second for a stream that is ending (cancelled, its last tasks finishing) to let go.
      if (!options_.serving->live_sessions.TryClaim(found->id, std::chrono::seconds(1))) {
        return absl::AbortedError(absl::StrCat(
            "session ", found->public_id, " is live on another stream; a resume takes over only "
            "once that stream is gone (closed, or timed out after admission.idle_timeout_s)"));
      }
      // Cluster-wide too (a results store shared by replicas: ABORTED while another replica
      // writes the session), then read again: the previous writer may have committed
      // keyframes after the reads above and before it let go.
      absl::Status cluster = map_->db->ClaimSessionWriter(found->id, 1.0);
      if (cluster.ok()) {
        if (auto current = map_->db->GetSession(found->id); !current.ok()) {
          cluster = current.status();
        } else if (current->ended_unix_s != 0) {
          cluster = absl::FailedPreconditionError(absl::StrCat(
              "session ", found->public_id, " has ended (SessionEnd was received); start a new one"));
        } else if (current->last_seq != found->last_seq) {
          current->resume_token = found->resume_token;  // the store returns only its hash
          found = std::move(current);
          keyframes = map_->db->ListKeyframes(found->id);
          if (!keyframes.ok()) cluster = keyframes.status();
        }
        if (!cluster.ok()) map_->db->ReleaseSessionWriter(found->id);
      }
      if (!cluster.ok()) {
        options_.serving->live_sessions.Release(found->id);
        return cluster;
      }
      claimed_ = true;
    }
    record_ = *found;
    accepted.set_resumed(true);
    // Read after the claim (and the keyframes' re-read): the previous writer logged the inputs
    // of every keyframe it answered before it let go.
    auto inputs = map_->db->ListFusionInputs(found->id);
    if (!inputs.ok()) return inputs.status();  // the destructor releases the claims
    ReplayPersistedKeyframes(*keyframes, *inputs);
  } else {
    SessionRecord fresh;
    fresh.public_id = RandomHexId();
    fresh.resume_token = RandomHexId();
    fresh.drone_id = start.drone_id();
    fresh.camera = start.camera().SerializeAsString();
    fresh.started_unix_s = NowUnixSeconds();
    auto created = map_->db->CreateSession(fresh);
    if (!created.ok()) return created.status();
    record_ = *created;
    if (options_.serving != nullptr) claimed_ = options_.serving->live_sessions.TryClaim(record_.id);
    if (claimed_) {
      if (absl::Status s = map_->db->ClaimSessionWriter(record_.id, 0); !s.ok()) {
        options_.serving->live_sessions.Release(record_.id);
        claimed_ = false;
        return s;
      }
    }
  }
  camera_ = start.camera();
  camera_model_ = ToCameraModel(camera_);
  body_from_cam_ = BodyFromCam(start);
  store_images_ = options_.allow_store_images && start.store_images();
  accepted.set_session_id(record_.public_id);
  accepted.set_resume_token(record_.resume_token);
  accepted.set_last_persisted_seq(record_.last_seq);
  auto info = BuildMapInfo(*map_);
  if (!info.ok()) return info.status();
  *accepted.mutable_map() = *info;
  LOG(INFO) << "session start: drone \"" << record_.drone_id << "\" session " << record_.public_id
            << (accepted.resumed() ? " resumed after seq " : " new, seq ") << record_.last_seq
            << (body_from_cam_ ? ", camera mount given" : "");
  return accepted;
}

std::vector<v1::FlightUpdate> Session::ProcessKeyframe(const v1::Keyframe& keyframe,
                                                       const KeyframeTurn& turn) {
  IngestResult ingest = IngestKeyframe(keyframe);
  std::vector<v1::FlightUpdate> updates;
  for (v1::FlightUpdate& update : ingest.updates) {
    if (update.has_ack() && turn.send_ack_now) {
      turn.send_ack_now(std::move(update));
    } else {
      updates.push_back(std::move(update));
    }
  }
  if (!ingest.stored) return updates;
  std::vector<v1::FlightUpdate> answer = AnswerKeyframe(keyframe, turn);
  for (v1::FlightUpdate& update : answer) updates.push_back(std::move(update));
  return updates;
}

Session::IngestResult Session::IngestKeyframe(const v1::Keyframe& keyframe) {
  IngestResult result;
  const auto begin = std::chrono::steady_clock::now();
  ServerMetrics* metrics = options_.serving != nullptr ? &options_.serving->metrics : nullptr;
  if (absl::Status s = ValidateKeyframe(keyframe, camera_, record_.last_seq, options_.limits);
      !s.ok()) {
    if (metrics != nullptr) ++metrics->keyframes_rejected;
    result.updates.push_back(ErrorUpdate(keyframe.seq(), s));
    return result;
  }
  Record("validate", begin);
  const auto store_begin = std::chrono::steady_clock::now();
  const absl::Status stored =
      map_->db->AppendKeyframe(ToRecord(record_.id, keyframe, store_images_));
  Record("store", store_begin);
  v1::FlightUpdate& ack = result.updates.emplace_back();
  ack.mutable_ack()->set_seq(keyframe.seq());
  ack.mutable_ack()->set_persisted(stored.ok());
  if (!stored.ok()) {
    // Not persisted: the client keeps the keyframe and may resend it with the same seq.
    result.updates.push_back(ErrorUpdate(keyframe.seq(),
                                         absl::UnavailableError(absl::StrCat(
                                             "keyframe not persisted: ", stored.message()))));
    return result;
  }
  record_.last_seq = keyframe.seq();
  result.stored = true;
  return result;
}

std::vector<v1::FlightUpdate> Session::AnswerKeyframe(const v1::Keyframe& keyframe,
                                                      const KeyframeTurn& turn) {
  std::vector<v1::FlightUpdate> updates;
  const auto begin = std::chrono::steady_clock::now();
  ServerMetrics* metrics = options_.serving != nullptr ? &options_.serving->metrics : nullptr;
  if (metrics != nullptr) metrics->Record("queue_wait", turn.queue_wait_ms);
  v1::FlightUpdate pose;
  *pose.mutable_pose() = EstimatePose(keyframe, turn);
  if (metrics != nullptr) {
    ++metrics->keyframes_processed;
    if (turn.degrade) ++metrics->keyframes_degraded;
  }
  // The pose and what fusion consumed for it (fixes, observations) in one transaction, before
  // the answer is sent: a crash before that commit leaves the keyframe persisted without either
  // (never answered), which a resume replays from the keyframe record alone.
  if (absl::Status s = map_->db->UpsertFusionInputsAndPose(answer_inputs_,
                                                           ToRecord(record_.id, pose.pose()));
      !s.ok()) {
    updates.push_back(ErrorUpdate(
        keyframe.seq(), absl::UnavailableError(absl::StrCat(
                            "pose and fusion inputs not logged (a resume would replay this "
                            "keyframe without its fixes): ", s.message()))));
  }
  updates.push_back(pose);
  for (auto& object : object_updates_) updates.push_back(std::move(object));
  object_updates_.clear();
  Record("keyframe_total", begin);
  return updates;
}

v1::KeyframePose Session::EstimatePose(const v1::Keyframe& keyframe, const KeyframeTurn& turn) {
  const std::optional<engine::CameraAttitudePrior> attitude = SensorAttitude(keyframe);
  KeyframeInput input =
      ToKeyframeInput(*map_, keyframe, options_.fusion.altitude, fusion_->LatestPose());
  if (attitude) input.attitude = ToAttitudeObservation(*attitude);
  answer_inputs_ = ToFusionInputsRecord(record_.id, input);
  const auto fusion_begin = std::chrono::steady_clock::now();
  auto fused = fusion_->AddKeyframe(input);
  Record("fusion", fusion_begin);
  if (!fused.ok()) {
    v1::KeyframePose pose;
    pose.set_seq(keyframe.seq());
    pose.set_status(v1::POSE_STATUS_NOT_INITIALIZED);
    pose.set_reason(absl::StrCat("fusion refused the keyframe: ", fused.status().message()));
    return pose;
  }
  std::string note;
  FusedPose answer = *fused;
  if (turn.degrade) {
    // Overloaded: answer from VO + the fixes so far, now, rather than late with a fix. The
    // keyframe is stored, so the next full optimization still uses it.
    note = absl::StrCat(
        "server overloaded (",
        turn.degrade_reason.empty()
            ? absl::StrFormat("this keyframe waited %.0f ms for a worker", turn.queue_wait_ms)
            : turn.degrade_reason,
        "): map engines skipped, fusion-only answer");
  } else {
    const auto engines_begin = std::chrono::steady_clock::now();
    std::vector<engine::MarkerSighting> markers;
    answer = AddEngineFixes(keyframe, *fused, attitude, &note, &markers);
    Record("engines", engines_begin);
    if (options_.geolocate_markers && !markers.empty()) GeolocateMarkers(keyframe, markers, answer);
  }
  if (options_.markers.client_tracks.enabled && keyframe.detections_size() > 0) {
    GeolocateTracksByRays(keyframe, answer);
  }
  v1::KeyframePose pose = ToWirePose(*map_, answer);
  pose.set_degraded(turn.degrade);
  if (pose.has_position()) {
    last_position_ = GeodeticPoint{pose.position().latitude_deg(), pose.position().longitude_deg(),
                                   pose.position().height_m()};
    answer_inputs_.has_answer_position = true;
    answer_inputs_.answer_latitude_deg = last_position_->latitude_deg;
    answer_inputs_.answer_longitude_deg = last_position_->longitude_deg;
    answer_inputs_.answer_height_m = last_position_->height_m;
  }
  if (!note.empty() && (pose.status() != v1::POSE_STATUS_LOCALIZED || turn.degrade)) {
    pose.set_reason(pose.reason().empty() ? note : absl::StrCat(pose.reason(), "; ", note));
  }
  return pose;
}

std::optional<engine::CameraAttitudePrior> Session::SensorAttitude(const v1::Keyframe& k) const {
  // Where the wire's north and up are taken: the GNSS fix, else the latest answer (meridian
  // convergence changes by ~1e-5 deg per metre, so the previous keyframe's place is plenty).
  GeodeticPoint at = last_position_.value_or(map_->frame.origin());
  if (k.has_gnss()) {
    at = {k.gnss().position().latitude_deg(), k.gnss().position().longitude_deg(),
          k.gnss().position().height_m()};
  }
  return SensorCameraAttitude(*map_, k.has_camera_attitude() ? &k.camera_attitude() : nullptr,
                              k.has_attitude() ? &k.attitude() : nullptr, body_from_cam_, at);
}

FusedPose Session::AddEngineFixes(const v1::Keyframe& keyframe, const FusedPose& fused,
                                  const std::optional<engine::CameraAttitudePrior>& attitude,
                                  std::string* note,
                                  std::vector<engine::MarkerSighting>* markers) {
  if (map_->engines.empty() || !keyframe.has_jpeg()) return fused;
  engine::KeyframeInput input;
  input.seq = keyframe.seq();
  input.timestamp_s = keyframe.timestamp_s();
  input.camera = camera_model_;
  input.detections = ToDetectionBoxes(keyframe);
  input.map_points = ToMapPointObservations(keyframe);
  SetKeyframePriors(*map_, keyframe, fused, attitude, &input);
  EnginesOutcome outcome = RunEngines(*map_, keyframe.jpeg(), &input);
  *markers = std::move(outcome.markers);
  std::vector<std::string> notes = std::move(outcome.notes);
  const EnginesOutcome::Found* best = nullptr;
  const OrthoRegistration* ortho = nullptr;  // of the best accepted ortho fix
  double best_var = 0, ortho_var = 0;
  for (const EnginesOutcome::Found& found : outcome.fixes) {
    const Fix fix = ToFix(keyframe.seq(), found.fix);
    if (absl::Status s = fusion_->AddFix(fix); !s.ok()) {
      notes.push_back(absl::StrCat(found.engine->name(), " fix refused by fusion: ", s.message()));
      continue;
    }
    answer_inputs_.fixes.push_back(ToFixRecord(fix));
    const double var = found.fix.covariance(0, 0) + found.fix.covariance(1, 1);
    if (best == nullptr || var < best_var) {
      best = &found;
      best_var = var;
    }
    const auto* registration = std::any_cast<OrthoRegistration>(&found.fix.detail);
    if (registration != nullptr && (ortho == nullptr || var < ortho_var)) {
      ortho = registration;
      ortho_var = var;
    }
  }
  for (const std::string& n : notes) {
    GEOLOC_LOG_DEBUG << "session " << record_.public_id << " seq " << keyframe.seq()
                     << ": no fix from " << n;
  }
  *note = absl::StrJoin(notes, "; ");
  if (best == nullptr) return fused;
  // Objects through one registration per keyframe, so a track is not counted twice.
  if (ortho != nullptr) GeolocateObjects(keyframe, *ortho);
  auto refreshed = fusion_->RefreshPose(keyframe.seq());
  if (refreshed.ok() && refreshed->state != PoseState::kNotInitialized) return *refreshed;
  // Fusion cannot place the VO track yet, but this keyframe has an absolute pose of its own.
  FusedPose single = refreshed.ok() ? *refreshed : fused;
  single.state = PoseState::kLocalized;
  single.enu_from_cam = best->fix.enu_from_cam;
  single.position_covariance = best->fix.covariance.topLeftCorner<3, 3>();
  single.heading_sigma_deg =
      std::sqrt(std::max(best->fix.covariance(5, 5), 0.0)) * 180.0 / M_PI;
  single.last_fix_source = ToFixSource(best->fix.source);
  single.fix_count = std::max<uint64_t>(single.fix_count, 1);
  single.reason = absl::StrCat("this keyframe's ", best->engine->name(), " fix alone (fusion: ",
                               single.reason, ")");
  return single;
}

void Session::GeolocateObjects(const v1::Keyframe& keyframe, const OrthoRegistration& reg) {
  ortho_objects_seq_ = keyframe.seq();  // this keyframe's tracks take the ortho path
  const std::vector<DetectionBox> boxes = ToDetectionBoxes(keyframe);
  if (boxes.empty() || objects_.AddDetections(reg, camera_model_, boxes, nullptr) == 0) return;
  for (const DetectionBox& box : boxes) {
    const std::optional<ObjectEstimate> estimate = objects_.TakeIfChanged(box.track_id);
    if (!estimate) continue;
    QueueObjectUpdate(keyframe.seq(), estimate->track_id, estimate->class_name,
                      estimate->position_enu, estimate->sigma_m, estimate->observations);
  }
}

void Session::QueueObjectUpdate(uint64_t seq, uint64_t track_id, const std::string& class_name,
                                const Eigen::Vector3d& enu, double sigma_m, int observations) {
  const GeodeticPoint g = map_->frame.ToGeodetic(enu);
  v1::FlightUpdate update;
  v1::ObjectUpdate* o = update.mutable_object();
  o->set_track_id(track_id);
  o->set_class_name(class_name);
  o->mutable_position()->set_latitude_deg(g.latitude_deg);
  o->mutable_position()->set_longitude_deg(g.longitude_deg);
  o->mutable_position()->set_height_m(g.height_m);
  o->set_sigma_m(sigma_m);
  o->set_observation_count(observations);
  ObjectRecord record;
  record.session_id = record_.id;
  record.track_id = track_id;
  record.class_name = class_name;
  record.latitude_deg = g.latitude_deg;
  record.longitude_deg = g.longitude_deg;
  record.height_m = g.height_m;
  record.sigma_m = sigma_m;
  record.observation_count = observations;
  if (absl::Status s = map_->db->UpsertObject(record); !s.ok()) {
    object_updates_.push_back(ErrorUpdate(
        seq, absl::UnavailableError(absl::StrCat("object not logged: ", s.message()))));
  }
  object_updates_.push_back(std::move(update));
}

namespace {

// The answered pose's 6x6 covariance ([east, north, up, rotation]): position as fused,
// rotation from the heading sigma (the tilt is observed at least as well as the heading by VO +
// fixes).
Eigen::Matrix<double, 6, 6> AnsweredPoseCovariance(const FusedPose& pose) {
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  covariance.topLeftCorner<3, 3>() = pose.position_covariance;
  const double rot_sigma = std::max(pose.heading_sigma_deg, 0.05) * M_PI / 180;
  covariance.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity() * rot_sigma * rot_sigma;
  return covariance;
}

}  // namespace

void Session::GeolocateTracksByRays(const v1::Keyframe& keyframe, const FusedPose& pose) {
  if (pose.state == PoseState::kNotInitialized) return;  // no camera pose to cast rays from
  if (ortho_objects_seq_ == keyframe.seq()) return;      // projected through its registration
  if (!track_rays_) {
    auto created = TrackRayAccumulator::Create(options_.markers.client_tracks);
    if (!created.ok()) {
      LOG(WARNING) << "session " << record_.public_id << ": track ray accumulator: "
                   << created.status().message();
      return;
    }
    track_rays_.emplace(*std::move(created));
  }
  const std::vector<DetectionBox> boxes = ToDetectionBoxes(keyframe);
  auto added = track_rays_->AddKeyframe(pose.enu_from_cam, AnsweredPoseCovariance(pose),
                                        camera_model_, boxes);
  if (!added.ok()) {
    GEOLOC_LOG_DEBUG << "session " << record_.public_id << " seq " << keyframe.seq()
                     << ": tracks not accumulated: " << added.status().message();
    return;
  }
  const std::vector<uint64_t> ortho_ids = objects_.TrackIds();
  const std::set<uint64_t> ortho_tracks(ortho_ids.begin(), ortho_ids.end());
  std::set<uint64_t> done;
  for (const DetectionBox& box : boxes) {
    if (!done.insert(box.track_id).second || ortho_tracks.count(box.track_id)) continue;
    absl::Status why;
    const std::optional<TrackRayEstimate> e = track_rays_->TakeIfChanged(box.track_id, &why);
    if (!e) {
      if (!why.ok() && !absl::IsNotFound(why)) {
        GEOLOC_LOG_DEBUG << "session " << record_.public_id << " seq " << keyframe.seq()
                         << ": track " << box.track_id << " not geolocated: " << why.message();
      }
      continue;
    }
    LOG(INFO) << absl::StrFormat(
        "session %s seq %d: track %d (%s) geolocated by rays from %d of %d keyframes (baseline "
        "%.1f deg), sigma %.3f m", record_.public_id, keyframe.seq(), e->track_id, e->class_name,
        e->keyframes, e->observations, e->baseline_deg, e->sigma_m);
    QueueObjectUpdate(keyframe.seq(), e->track_id, e->class_name, e->enu, e->sigma_m, e->keyframes);
  }
}

void Session::GeolocateMarkers(const v1::Keyframe& keyframe,
                               const std::vector<engine::MarkerSighting>& sightings,
                               const FusedPose& pose) {
  if (pose.state == PoseState::kNotInitialized) return;  // no camera pose to place them from
  const Eigen::Matrix<double, 6, 6> covariance = AnsweredPoseCovariance(pose);
  std::map<std::string, std::vector<MarkerDetection>> unknown;
  for (const engine::MarkerSighting& m : sightings) {
    if (m.surveyed) continue;  // a fix already
    MarkerDetection d;
    d.marker_id = m.marker_id;
    for (int c = 0; c < 4; ++c) d.corners_px[c] = cv::Point2d(m.corners_px[c].x(), m.corners_px[c].y());
    d.size_m = m.size_m;
    d.has_pose = m.has_pose;
    d.pose.cam_from_marker = m.cam_from_marker;
    d.pose.covariance = m.covariance;
    unknown[m.dictionary].push_back(d);
  }
  for (const auto& [dictionary, detections] : unknown) {
    auto it = marker_accumulators_.find(dictionary);
    if (it == marker_accumulators_.end()) {
      auto created = MarkerSessionAccumulator::Create(options_.markers);
      if (!created.ok()) {
        LOG(WARNING) << "session " << record_.public_id << ": marker accumulator: "
                     << created.status().message();
        return;
      }
      it = marker_accumulators_.emplace(dictionary, *std::move(created)).first;
    }
    if (absl::Status s = it->second.AddKeyframe(pose.enu_from_cam, covariance, camera_model_,
                                                detections);
        !s.ok()) {
      GEOLOC_LOG_DEBUG << "session " << record_.public_id << " seq " << keyframe.seq()
                       << ": markers not accumulated: " << s.message();
      continue;
    }
    std::map<int, absl::Status> refused;
    std::set<int> seen;  // only the markers this keyframe saw can have moved
    for (const MarkerDetection& d : detections) seen.insert(d.marker_id);
    for (const GeolocatedMarker& g : it->second.Geolocate(&refused, &seen)) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> horizontal(g.covariance.topLeftCorner<2, 2>());
      const double sigma = std::sqrt(std::max(horizontal.eigenvalues().maxCoeff(), 0.0));
      auto sent = markers_sent_.find({dictionary, g.marker_id});
      if (sent != markers_sent_.end()) {
        const GeolocatedMarker& last = sent->second;
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> last_h(last.covariance.topLeftCorner<2, 2>());
        const double last_sigma = std::sqrt(std::max(last_h.eigenvalues().maxCoeff(), 0.0));
        if ((g.enu - last.enu).head<2>().norm() <= 0.5 * last_sigma && sigma >= 0.8 * last_sigma &&
            g.keyframes < 2 * last.keyframes) {
          continue;
        }
      } else {
        LOG(INFO) << absl::StrFormat(
            "session %s seq %d: unknown marker %s #%d geolocated from %d keyframes (%s, baseline "
            "%.1f deg), sigma %.3f m", record_.public_id, keyframe.seq(), dictionary, g.marker_id,
            g.keyframes, g.metric ? "PnP depth" : "rays", g.baseline_deg, sigma);
      }
      markers_sent_[{dictionary, g.marker_id}] = g;
      QueueObjectUpdate(keyframe.seq(), MarkerTrackId(dictionary, g.marker_id),
                        absl::StrCat("marker:", dictionary, ":", g.marker_id), g.enu, sigma,
                        g.keyframes);
    }
    for (const auto& [id, why] : refused) {
      GEOLOC_LOG_DEBUG << "session " << record_.public_id << " seq " << keyframe.seq()
                       << ": marker " << dictionary << " #" << id << " not geolocated: "
                       << why.message();
    }
  }
}

void Session::ReplayPersistedKeyframes(const std::vector<KeyframeRecord>& keyframes,
                                       const std::vector<FusionInputsRecord>& inputs) {
  std::map<uint64_t, const FusionInputsRecord*> inputs_of;
  for (const FusionInputsRecord& f : inputs) inputs_of[f.seq] = &f;
  size_t with_inputs = 0, fixes = 0, fixes_refused = 0;
  std::map<uint64_t, FusedPose> corrections;
  const auto begin = std::chrono::steady_clock::now();
  for (const KeyframeRecord& r : keyframes) {
    v1::Keyframe k;
    k.set_seq(r.seq);
    k.set_timestamp_s(r.timestamp_s);
    auto* q = k.mutable_vo_from_cam()->mutable_rotation();
    q->set_w(r.vo_from_cam_q[0]);
    q->set_x(r.vo_from_cam_q[1]);
    q->set_y(r.vo_from_cam_q[2]);
    q->set_z(r.vo_from_cam_q[3]);
    auto* t = k.mutable_vo_from_cam()->mutable_translation();
    t->set_x(r.vo_from_cam_t[0]);
    t->set_y(r.vo_from_cam_t[1]);
    t->set_z(r.vo_from_cam_t[2]);
    k.set_vo_segment(r.vo_segment);
    if (r.has_gnss) {
      k.mutable_gnss()->mutable_position()->set_latitude_deg(r.gnss_latitude_deg);
      k.mutable_gnss()->mutable_position()->set_longitude_deg(r.gnss_longitude_deg);
      k.mutable_gnss()->mutable_position()->set_height_m(r.gnss_height_m);
      k.mutable_gnss()->set_horizontal_sigma_m(r.gnss_horizontal_sigma_m);
      k.mutable_gnss()->set_vertical_sigma_m(r.gnss_vertical_sigma_m);
    }
    KeyframeInput input = ToKeyframeInput(*map_, k);
    const auto found = inputs_of.find(r.seq);
    if (found == inputs_of.end()) {
      fusion_->AddKeyframe(input).IgnoreError();
      continue;
    }
    // The same calls, in the same order, as EstimatePose / AddEngineFixes made for it.
    const FusionInputsRecord& f = *found->second;
    ++with_inputs;
    ApplyFusionInputs(f, &input);
    fusion_->AddKeyframe(input).IgnoreError();  // refused again if it was refused then
    bool any_fix = false;
    for (const FusionFixRecord& fix : f.fixes) {
      if (fusion_->AddFix(FromFixRecord(r.seq, fix)).ok()) {
        any_fix = true;
        ++fixes;
      } else {
        ++fixes_refused;
      }
    }
    if (any_fix) fusion_->RefreshPose(r.seq).IgnoreError();
    // The full optimizations the Fly reactor ran after the answer (it runs one whenever fusion
    // has one due), so the smoothed state and what fusion counts as reported are the ones the
    // session had; their corrected poses are kept and resent once, with the first Optimize()
    // after the resume (the previous server may have died before sending the last ones).
    if (fusion_->NeedsOptimize()) {
      for (FusedPose& pose : fusion_->Optimize()) {
        const uint64_t seq = pose.seq;
        corrections[seq] = std::move(pose);
      }
    }
    if (f.has_answer_position) {
      last_position_ =
          GeodeticPoint{f.answer_latitude_deg, f.answer_longitude_deg, f.answer_height_m};
    }
  }
  LOG(INFO) << absl::StrFormat(
      "session %s: replayed %d persisted keyframes, %d with their fusion inputs (%d fixes%s), "
      "%d from the keyframe record alone (no inputs logged: never answered); %d corrected "
      "poses to resend; %.1f ms",
      record_.public_id, keyframes.size(), with_inputs, fixes,
      fixes_refused == 0 ? "" : absl::StrFormat(", %d refused", fixes_refused),
      keyframes.size() - with_inputs, corrections.size(), MillisecondsSince(begin));
  std::lock_guard<std::mutex> lock(replayed_mu_);
  replayed_corrections_ = std::move(corrections);
}

bool Session::NeedsOptimize() const {
  {
    std::lock_guard<std::mutex> lock(replayed_mu_);
    if (!replayed_corrections_.empty()) return true;
  }
  return fusion_->NeedsOptimize();
}

std::vector<v1::FlightUpdate> Session::Optimize() {
  std::vector<v1::FlightUpdate> out;
  const auto start = std::chrono::steady_clock::now();
  std::vector<FusedPose> changed = fusion_->Optimize();
  std::map<uint64_t, FusedPose> resend;
  {
    std::lock_guard<std::mutex> lock(replayed_mu_);
    resend.swap(replayed_corrections_);
  }
  if (!resend.empty()) {
    for (FusedPose& pose : changed) {
      const uint64_t seq = pose.seq;
      resend[seq] = std::move(pose);  // this solve's estimate is newer
    }
    changed.clear();
    for (auto& [seq, pose] : resend) changed.push_back(std::move(pose));
  }
  LOG(INFO) << absl::StrFormat(
      "session %s: full optimization in %.1f ms, %d poses corrected", record_.public_id,
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(),
      changed.size());
  if (changed.empty()) return out;
  v1::FlightUpdate update;
  absl::Status logged = absl::OkStatus();
  for (const FusedPose& pose : changed) {
    v1::KeyframePose wire = ToWirePose(*map_, pose);
    if (absl::Status s = map_->db->UpsertPose(ToRecord(record_.id, wire)); !s.ok()) logged = s;
    *update.mutable_trajectory()->add_poses() = std::move(wire);
  }
  out.push_back(std::move(update));
  if (!logged.ok()) {
    out.push_back(ErrorUpdate(0, absl::UnavailableError(absl::StrCat(
                                     "corrected poses not all logged: ", logged.message()))));
  }
  return out;
}

absl::Status Session::End() {
  if (!started()) return absl::OkStatus();
  const absl::Status ended = map_->db->EndSession(record_.id, NowUnixSeconds());
  LOG(INFO) << "session end: drone \"" << record_.drone_id << "\" session " << record_.public_id
            << " last seq " << record_.last_seq
            << (ended.ok() ? ""
                           : absl::StrCat(", not marked ended in the store: ", ended.message()));
  return ended;
}

}  // namespace geoloc
