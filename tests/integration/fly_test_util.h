// Test helper: builds valid Fly messages and drives one Fly stream with the synchronous gRPC
// API, collecting every update and the final status.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "geoloc/v1/localization.grpc.pb.h"

namespace geoloc::testing {

v1::CameraIntrinsics TestCamera(int width = 64, int height = 48);
v1::SessionStart TestSessionStart(const std::string& drone_id = "uav-test");
// A valid keyframe for TestCamera(width, height): JPEG of that size, identity-ish VO pose.
v1::Keyframe TestKeyframe(uint64_t seq, int width = 64, int height = 48);

v1::FlightMessage Wrap(const v1::SessionStart& start);
v1::FlightMessage Wrap(const v1::Keyframe& keyframe);
v1::FlightMessage WrapEnd();

struct FlyResult {
  grpc::Status status;
  std::vector<v1::FlightUpdate> updates;
  int count(v1::FlightUpdate::MsgCase kind) const;
};

// Sends `messages` in order (stopping early if the server closes), half-closes, reads all.
FlyResult RunFly(v1::Localization::Stub* stub, const std::vector<v1::FlightMessage>& messages,
                 int timeout_s = 30);

std::shared_ptr<grpc::Channel> TestChannel(const std::string& address,
                                           int max_message_bytes = 64 << 20);

// grpc.health.v1 check of the whole server: true when SERVING.
bool IsServing(const std::shared_ptr<grpc::Channel>& channel);

}  // namespace geoloc::testing
