// The real geoloc-server process fed bad input over loopback: every case gets a clear status
// or Error message, nothing rejected is persisted, and the server keeps serving afterwards.
#include <grpcpp/generic/generic_stub.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "db/database.h"
#include "geoloc/v1/map.grpc.pb.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

class BadInputTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/bad_input_" + std::to_string(getpid()));
    std::filesystem::create_directories(*dir_);
    map_ = new std::string(*dir_ + "/map.sqlite");
    auto init = RunCommand({BinaryPath("geoloc-map"), "init", *map_, "--origin",
                            "47.3769,8.5417,450"});
    ASSERT_EQ(init.exit_code, 0) << init.output;
    server_ = new ServerProcess();
    ASSERT_TRUE(server_->Start(*map_, {"--max-message-mib", "1"})) << server_->log();
  }
  static void TearDownTestSuite() {
    EXPECT_EQ(server_->Stop(), 0) << server_->log();
    delete server_;
  }
  void SetUp() override {
    ASSERT_TRUE(server_->running()) << server_->log();
    channel_ = TestChannel(server_->address());
    stub_ = v1::Localization::NewStub(channel_);
  }
  void TearDown() override {
    // After every bad case: still SERVING, and a valid session still works end to end.
    EXPECT_TRUE(IsServing(channel_));
    FlyResult ok = RunFly(stub_.get(), {Wrap(TestSessionStart("after")), Wrap(TestKeyframe(1)),
                                        WrapEnd()});
    EXPECT_TRUE(ok.status.ok()) << ok.status.error_message();
    EXPECT_EQ(ok.count(v1::FlightUpdate::kAck), 1);
  }

  static std::string ErrorMessages(const FlyResult& r) {
    std::string out;
    for (const auto& u : r.updates)
      if (u.has_error()) out += u.error().code() + ": " + u.error().message() + "\n";
    return out;
  }

  static std::string* dir_;
  static std::string* map_;
  static ServerProcess* server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Localization::Stub> stub_;
};
std::string* BadInputTest::dir_ = nullptr;
std::string* BadInputTest::map_ = nullptr;
ServerProcess* BadInputTest::server_ = nullptr;

TEST_F(BadInputTest, KeyframeBeforeSessionStartIsFailedPrecondition) {
  FlyResult r = RunFly(stub_.get(), {Wrap(TestKeyframe(1)), WrapEnd()});
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(r.status.error_message().find("SessionStart"), std::string::npos);
  EXPECT_EQ(r.count(v1::FlightUpdate::kAck), 0);
}

TEST_F(BadInputTest, EmptyFlightMessageIsInvalidArgument) {
  FlyResult r = RunFly(stub_.get(), {Wrap(TestSessionStart()), v1::FlightMessage()});
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(BadInputTest, SecondSessionStartIsFailedPrecondition) {
  FlyResult r = RunFly(stub_.get(), {Wrap(TestSessionStart()), Wrap(TestSessionStart())});
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

TEST_F(BadInputTest, ZeroAndAbsurdIntrinsicsAreInvalidArgument) {
  for (int variant = 0; variant < 4; ++variant) {
    v1::SessionStart start = TestSessionStart();
    if (variant == 0) start.mutable_camera()->set_fx_px(0);
    if (variant == 1) start.mutable_camera()->set_width_px(0);
    if (variant == 2) start.mutable_camera()->set_fy_px(1e9);
    if (variant == 3) start.mutable_camera()->set_cx_px(NAN);
    FlyResult r = RunFly(stub_.get(), {Wrap(start), Wrap(TestKeyframe(1)), WrapEnd()});
    EXPECT_EQ(r.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << variant;
    EXPECT_NE(r.status.error_message().find("camera"), std::string::npos)
        << r.status.error_message();
    EXPECT_EQ(r.count(v1::FlightUpdate::kAck), 0);
  }
}

TEST_F(BadInputTest, BadKeyframesGetErrorsAndAreNotAckedWhileGoodOnesAre) {
  v1::Keyframe nan_pose = TestKeyframe(2);
  nan_pose.mutable_vo_from_cam()->mutable_translation()->set_x(NAN);
  v1::Keyframe inf_pose = TestKeyframe(2);
  inf_pose.mutable_vo_from_cam()->mutable_rotation()->set_x(INFINITY);
  v1::Keyframe not_jpeg = TestKeyframe(2);
  not_jpeg.set_jpeg("\x89PNG\r\n\x1a\nnot a jpeg at all");
  v1::Keyframe wrong_size = TestKeyframe(2, 32, 32);
  FlyResult r = RunFly(stub_.get(),
                       {Wrap(TestSessionStart("bad-keyframes")), Wrap(TestKeyframe(1)),
                        Wrap(TestKeyframe(1)) /* repeated seq */, Wrap(nan_pose), Wrap(inf_pose),
                        Wrap(not_jpeg), Wrap(wrong_size), Wrap(TestKeyframe(2)), WrapEnd()});
  ASSERT_TRUE(r.status.ok()) << r.status.error_message();
  EXPECT_EQ(r.count(v1::FlightUpdate::kAccepted), 1);
  EXPECT_EQ(r.count(v1::FlightUpdate::kAck), 2);  // seq 1 and the good seq 2
  EXPECT_EQ(r.count(v1::FlightUpdate::kPose), 2);
  ASSERT_EQ(r.count(v1::FlightUpdate::kError), 5) << ErrorMessages(r);
  const std::string errors = ErrorMessages(r);
  EXPECT_NE(errors.find("seq must increase"), std::string::npos) << errors;
  EXPECT_NE(errors.find("NaN or infinite"), std::string::npos) << errors;
  EXPECT_NE(errors.find("not a JPEG"), std::string::npos) << errors;
  EXPECT_NE(errors.find("32x32"), std::string::npos) << errors;
  for (const auto& u : r.updates) {
    if (u.has_error()) {
      EXPECT_EQ(u.error().code(), "INVALID_ARGUMENT");
    }
  }
}

TEST_F(BadInputTest, OversizeMessageIsRefusedWithResourceExhausted) {
  v1::Keyframe big = TestKeyframe(1);
  big.mutable_jpeg()->append(std::string(2 << 20, '\0'));  // 2 MiB > the server's 1 MiB limit
  FlyResult r = RunFly(stub_.get(), {Wrap(TestSessionStart("big")), Wrap(big), WrapEnd()});
  EXPECT_EQ(r.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << r.status.error_message();
  EXPECT_EQ(r.count(v1::FlightUpdate::kAck), 0);
}

TEST_F(BadInputTest, MalformedProtobufBytesEndTheStreamWithAnError) {
  grpc::GenericStub generic(channel_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::CompletionQueue cq;
  auto call = generic.PrepareCall(&context, "/geoloc.v1.Localization/Fly", &cq);
  void* tag;
  bool ok;
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  // Field 2 (keyframe), wire type 2, length 100 but only 3 bytes follow: unparseable.
  const char garbage[] = {0x12, 0x64, 0x01, 0x02, 0x03};
  grpc::Slice slice(garbage, sizeof(garbage));
  grpc::ByteBuffer buffer(&slice, 1);
  call->Write(buffer, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  call->WritesDone(reinterpret_cast<void*>(3));
  cq.Next(&tag, &ok);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(4));
  while (cq.Next(&tag, &ok) && tag != reinterpret_cast<void*>(4)) {
  }
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("does not parse"), std::string::npos)
      << status.error_message();
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

TEST_F(BadInputTest, MapServiceRejectsBadRegionsAndLocalizeFrameSaysNotFound) {
  auto map_stub = v1::MapService::NewStub(channel_);
  grpc::ClientContext c1;
  v1::ListReferencesRequest request;
  request.mutable_region()->set_min_latitude_deg(48);
  request.mutable_region()->set_max_latitude_deg(47);
  v1::ListReferencesResponse refs;
  grpc::Status s = map_stub->ListReferences(&c1, request, &refs);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("inverted"), std::string::npos);

  // The map has no reference data: LocalizeFrame answers NOT_FOUND, not a made-up pose.
  grpc::ClientContext c2;
  v1::LocalizeFrameRequest frame;
  *frame.mutable_camera() = TestCamera();
  frame.set_jpeg(TestKeyframe(1).jpeg());
  frame.mutable_prior()->mutable_position()->set_latitude_deg(47.3769);
  frame.mutable_prior()->mutable_position()->set_longitude_deg(8.5417);
  frame.mutable_prior()->set_horizontal_sigma_m(10);
  frame.mutable_prior()->set_vertical_sigma_m(10);
  v1::LocalizeFrameResponse answer;
  s = stub_->LocalizeFrame(&c2, frame, &answer);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();
  EXPECT_NE(s.error_message().find("no reference data"), std::string::npos);

  grpc::ClientContext c3;
  frame.set_jpeg("nope");
  s = stub_->LocalizeFrame(&c3, frame, &answer);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  grpc::ClientContext c4;
  v1::MapInfo info;
  s = map_stub->GetMapInfo(&c4, v1::GetMapInfoRequest(), &info);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_NEAR(info.enu_origin().latitude_deg(), 47.3769, 1e-9);
  EXPECT_EQ(info.ortho_tiles(), 0u);
  EXPECT_EQ(info.schema_version(), static_cast<uint32_t>(kSchemaVersion));
}

TEST_F(BadInputTest, ClientVanishingMidStreamLosesNothingAcknowledged) {
  // Open a stream, send keyframes, read their acks, then cancel without SessionEnd.
  grpc::ClientContext context;
  auto stream = stub_->Fly(&context);
  ASSERT_TRUE(stream->Write(Wrap(TestSessionStart("vanishing"))));
  v1::FlightUpdate update;
  ASSERT_TRUE(stream->Read(&update));
  ASSERT_TRUE(update.has_accepted());
  const std::string token = update.accepted().resume_token();
  int acked = 0;
  for (uint64_t seq = 1; seq <= 5; ++seq) ASSERT_TRUE(stream->Write(Wrap(TestKeyframe(seq))));
  while (acked < 5 && stream->Read(&update)) acked += update.has_ack() && update.ack().persisted();
  ASSERT_EQ(acked, 5);
  context.TryCancel();
  stream->Finish().IgnoreError();
  // A resumed session sees every acknowledged keyframe persisted.
  FlyResult resumed = RunFly(stub_.get(), [&] {
    v1::SessionStart start = TestSessionStart("vanishing");
    start.set_resume_token(token);
    return std::vector<v1::FlightMessage>{Wrap(start), WrapEnd()};
  }());
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_GE(resumed.updates.size(), 1u);
  ASSERT_TRUE(resumed.updates[0].has_accepted());
  EXPECT_TRUE(resumed.updates[0].accepted().resumed());
  EXPECT_EQ(resumed.updates[0].accepted().last_persisted_seq(), 5u);
}

}  // namespace
}  // namespace geoloc::testing
