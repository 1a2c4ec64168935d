// Test-only in-process fake of the geoloc server (Localization + MapService) on
// 127.0.0.1:<ephemeral>, speaking the Fly protocol: SessionAccepted, then per keyframe a
// KeyframeAck and a KeyframePose, a TrajectoryUpdate every 3rd keyframe, an ObjectUpdate per
// detection. Behaviour switches on SessionStart.drone_id: "refuse", "hang", "noack",
// "fail-at-3". Not linked into the client library.
#pragma once

#include <memory>
#include <string>
#include <thread>

#include "geoloc/v1/localization.grpc.pb.h"
#include "geoloc/v1/map.grpc.pb.h"
#include "grpcpp/grpcpp.h"

namespace geoloc::testing {

class FakeGeolocService final : public v1::Localization::Service, public v1::MapService::Service {
 public:
  static v1::KeyframePose PoseFor(uint64_t seq, v1::PoseStatus status) {
    v1::KeyframePose p;
    p.set_seq(seq);
    p.set_status(status);
    p.mutable_position()->set_latitude_deg(47.0 + 1e-5 * seq);
    p.mutable_position()->set_longitude_deg(8.0);
    p.mutable_position()->set_height_m(500);
    p.mutable_enu_from_cam()->set_w(1);
    for (double v : {4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0}) {
      p.mutable_position_covariance_enu()->add_values(v);
    }
    p.set_metric_scale(2.0);
    p.set_last_fix_source(v1::FIX_SOURCE_ORTHO);
    p.set_fix_count(seq);
    return p;
  }

  grpc::Status Fly(grpc::ServerContext* context,
                   grpc::ServerReaderWriter<v1::FlightUpdate, v1::FlightMessage>* stream) override {
    v1::FlightMessage m;
    if (!stream->Read(&m) || !m.has_start()) {
      return {grpc::StatusCode::INVALID_ARGUMENT, "first message must be SessionStart"};
    }
    const std::string mode = m.start().drone_id();
    if (mode == "refuse") return {grpc::StatusCode::PERMISSION_DENIED, "drone not allowed"};
    if (mode == "hang") {
      while (!context->IsCancelled()) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      return grpc::Status::CANCELLED;
    }
    v1::FlightUpdate u;
    u.mutable_accepted()->set_session_id("fake-" + mode);
    u.mutable_accepted()->mutable_map()->set_map_id("fake-map");
    stream->Write(u);
    v1::TrajectoryUpdate history;
    while (stream->Read(&m)) {
      if (m.has_end()) return grpc::Status::OK;
      if (!m.has_keyframe()) return {grpc::StatusCode::INVALID_ARGUMENT, "expected Keyframe"};
      const v1::Keyframe& kf = m.keyframe();
      if (mode == "noack") continue;
      if (mode == "fail-at-3" && kf.seq() == 3) {
        return {grpc::StatusCode::FAILED_PRECONDITION, "boom at seq 3"};
      }
      u.Clear();
      u.mutable_ack()->set_seq(kf.seq());
      u.mutable_ack()->set_persisted(true);
      stream->Write(u);
      const v1::KeyframePose pose =
          PoseFor(kf.seq(), kf.seq() % 2 == 1 ? v1::POSE_STATUS_LOCALIZED : v1::POSE_STATUS_PREDICTED);
      u.Clear();
      *u.mutable_pose() = pose;
      stream->Write(u);
      *history.add_poses() = PoseFor(kf.seq(), v1::POSE_STATUS_LOCALIZED);
      if (kf.seq() % 3 == 0) {
        u.Clear();
        *u.mutable_trajectory() = history;
        stream->Write(u);
      }
      for (const v1::Detection& d : kf.detections()) {
        u.Clear();
        v1::ObjectUpdate* o = u.mutable_object();
        o->set_track_id(d.track_id());
        o->set_class_name(d.class_name());
        *o->mutable_position() = pose.position();
        o->set_sigma_m(3);
        o->set_observation_count(static_cast<uint32_t>(kf.seq()));
        stream->Write(u);
      }
    }
    return {grpc::StatusCode::INVALID_ARGUMENT, "stream closed without SessionEnd"};
  }

  grpc::Status LocalizeFrame(grpc::ServerContext*, const v1::LocalizeFrameRequest* request,
                             v1::LocalizeFrameResponse* response) override {
    if (request->jpeg().empty()) return {grpc::StatusCode::INVALID_ARGUMENT, "empty jpeg"};
    *response->mutable_pose() = PoseFor(0, v1::POSE_STATUS_LOCALIZED);
    response->set_inliers(static_cast<uint32_t>(request->jpeg().size()));
    response->set_reference_id(request->has_prior() ? 42 : 7);
    return grpc::Status::OK;
  }

  grpc::Status GetMapInfo(grpc::ServerContext*, const v1::GetMapInfoRequest*,
                          v1::MapInfo* info) override {
    info->set_map_id("fake-map");
    info->set_ortho_tiles(12);
    info->set_crs("EPSG:32632");
    return grpc::Status::OK;
  }
};

// Starts the fake on an ephemeral loopback port; address() is "127.0.0.1:<port>".
class FakeServer {
 public:
  FakeServer() {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port_);
    builder.RegisterService(static_cast<v1::Localization::Service*>(&service_));
    builder.RegisterService(static_cast<v1::MapService::Service*>(&service_));
    server_ = builder.BuildAndStart();
  }
  ~FakeServer() { server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2)); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  bool ok() const { return server_ != nullptr && port_ > 0; }

 private:
  FakeGeolocService service_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
};

}  // namespace geoloc::testing
