// Fly stream helpers for integration tests.
#include "tests/integration/fly_test_util.h"

#include <grpcpp/generic/generic_stub.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include <opencv2/imgcodecs.hpp>

namespace geoloc::testing {

v1::CameraIntrinsics TestCamera(int width, int height) {
  v1::CameraIntrinsics c;
  c.set_width_px(width);
  c.set_height_px(height);
  c.set_fx_px(0.8 * width);
  c.set_fy_px(0.8 * width);
  c.set_cx_px(width / 2.0);
  c.set_cy_px(height / 2.0);
  return c;
}

v1::SessionStart TestSessionStart(const std::string& drone_id) {
  v1::SessionStart s;
  s.set_drone_id(drone_id);
  *s.mutable_camera() = TestCamera();
  return s;
}

v1::Keyframe TestKeyframe(uint64_t seq, int width, int height) {
  std::vector<uchar> buf;
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::imencode(".jpg", image, buf);
  v1::Keyframe k;
  k.set_seq(seq);
  k.set_timestamp_s(0.25 * seq);
  k.set_jpeg(std::string(buf.begin(), buf.end()));
  k.mutable_vo_from_cam()->mutable_rotation()->set_w(1);
  k.mutable_vo_from_cam()->mutable_translation()->set_y(0.1 * seq);
  return k;
}

v1::FlightMessage Wrap(const v1::SessionStart& start) {
  v1::FlightMessage m;
  *m.mutable_start() = start;
  return m;
}
v1::FlightMessage Wrap(const v1::Keyframe& keyframe) {
  v1::FlightMessage m;
  *m.mutable_keyframe() = keyframe;
  return m;
}
v1::FlightMessage WrapEnd() {
  v1::FlightMessage m;
  m.mutable_end();
  return m;
}

int FlyResult::count(v1::FlightUpdate::MsgCase kind) const {
  int n = 0;
  for (const auto& u : updates) n += u.msg_case() == kind;
  return n;
}

FlyResult RunFly(v1::Localization::Stub* stub, const std::vector<v1::FlightMessage>& messages,
                 int timeout_s) {
  FlyResult result;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(timeout_s));
  auto stream = stub->Fly(&context);
  std::thread reader([&] {
    v1::FlightUpdate update;
    while (stream->Read(&update)) result.updates.push_back(update);
  });
  for (const auto& m : messages) {
    if (!stream->Write(m)) break;
  }
  stream->WritesDone();
  reader.join();
  result.status = stream->Finish();
  return result;
}

std::shared_ptr<grpc::Channel> TestChannel(const std::string& address, int max_message_bytes) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(max_message_bytes);
  args.SetMaxReceiveMessageSize(max_message_bytes);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

bool IsServing(const std::shared_ptr<grpc::Channel>& channel) {
  // grpc.health.v1.Health/Check with an empty HealthCheckRequest (service ""), via the generic
  // stub so the test needs no health proto. Response field 1 = status, SERVING = 1.
  grpc::GenericStub stub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::Slice empty_message("", 0);  // HealthCheckRequest{service: ""} encodes to 0 bytes
  grpc::ByteBuffer request(&empty_message, 1);
  grpc::ByteBuffer response;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  grpc::Status status;
  stub.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request,
                 &response, [&](grpc::Status s) {
                   std::lock_guard<std::mutex> lock(mu);
                   status = s;
                   done = true;
                   cv.notify_one();
                 });
  std::unique_lock<std::mutex> lock(mu);
  cv.wait(lock, [&] { return done; });
  if (!status.ok()) return false;
  std::vector<grpc::Slice> slices;
  if (!response.Dump(&slices).ok()) return false;
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return bytes.size() == 2 && bytes[0] == 0x08 && bytes[1] == 0x01;
}

}  // namespace geoloc::testing
