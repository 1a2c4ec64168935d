// Admission and fairness against the real geoloc-server on loopback (issue 15): silent streams
// are closed by the start / idle timeouts, per-peer limits refuse with a retry hint, one session
// has one writer, sessions take turns on the pool, unary floods have their own budget, and
// reflection is off unless enabled. Each server runs with small limits so the cases are quick.
#include <grpcpp/generic/generic_stub.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <mutex>
#include <thread>

#include "geoloc/v1/map.grpc.pb.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

using Clock = std::chrono::steady_clock;
using Stream = grpc::ClientReaderWriter<v1::FlightMessage, v1::FlightUpdate>;

std::string MakeMap(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/admission_" + name + "_" +
                          std::to_string(getpid());
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  std::filesystem::remove(map);
  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"});
  EXPECT_EQ(init.exit_code, 0) << init.output;
  return map;
}

// One open Fly stream driven by hand (the synchronous API), reading on its own thread.
class OpenStream {
 public:
  explicit OpenStream(v1::Localization::Stub* stub, int deadline_s = 60) {
    context_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(deadline_s));
    stream_ = stub->Fly(&context_);
    reader_ = std::thread([this] {
      v1::FlightUpdate update;
      while (stream_->Read(&update)) {
        std::lock_guard<std::mutex> lock(mutex_);
        updates_.push_back(update);
        if (update.has_ack()) acked_at_[update.ack().seq()] = Clock::now();
        if (update.has_pose()) posed_at_[update.pose().seq()] = Clock::now();
        cv_.notify_all();
      }
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = true;
      cv_.notify_all();
    });
  }
  ~OpenStream() {
    if (!finished_) {
      context_.TryCancel();
      Finish();
    }
  }
  bool Write(const v1::FlightMessage& m) { return stream_->Write(m); }
  // Half-closes and returns the final status.
  grpc::Status Finish() {
    if (!finished_) {
      stream_->WritesDone();
      reader_.join();
      status_ = stream_->Finish();
      finished_ = true;
    }
    return status_;
  }
  // Waits until the server ends the stream (reads stop) or `timeout`; true when it ended.
  bool WaitDone(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [this] { return done_; });
  }
  // Waits for the SessionAccepted (or the end); returns it when it came.
  std::optional<v1::SessionAccepted> WaitAccepted(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [this] { return done_ || Accepted().has_value(); });
    return Accepted();
  }
  bool WaitAck(uint64_t seq, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return done_ || acked_at_.count(seq) > 0; }) &&
           acked_at_.count(seq) > 0;
  }
  bool WaitPose(uint64_t seq, std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return done_ || posed_at_.count(seq) > 0; }) &&
           posed_at_.count(seq) > 0;
  }
  size_t AckCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return acked_at_.size();
  }
  size_t PoseCount() {
    std::lock_guard<std::mutex> lock(mutex_);
    return posed_at_.size();
  }
  bool Persisted(uint64_t seq) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& u : updates_) {
      if (u.has_ack() && u.ack().seq() == seq) return u.ack().persisted();
    }
    return false;
  }
  std::multimap<grpc::string_ref, grpc::string_ref> Trailers() const {
    return context_.GetServerTrailingMetadata();
  }

 private:
  std::optional<v1::SessionAccepted> Accepted() const {
    for (const auto& u : updates_) {
      if (u.has_accepted()) return u.accepted();
    }
    return std::nullopt;
  }
  grpc::ClientContext context_;
  std::unique_ptr<Stream> stream_;
  std::thread reader_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<v1::FlightUpdate> updates_;
  std::map<uint64_t, Clock::time_point> acked_at_;
  std::map<uint64_t, Clock::time_point> posed_at_;
  bool done_ = false;
  bool finished_ = false;
  grpc::Status status_;
};

std::string TrailerValue(const std::multimap<grpc::string_ref, grpc::string_ref>& trailers,
                         const std::string& key) {
  auto it = trailers.find(key);
  return it == trailers.end() ? "" : std::string(it->second.data(), it->second.size());
}

TEST(Admission, SilentStreamsAreClosedAndIdleSessionsStayResumable) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(MakeMap("timeouts"), {"--admission-start-timeout-s", "1",
                                                 "--admission-idle-timeout-s", "1.5"}))
      << server.log();
  auto stub = v1::Localization::NewStub(TestChannel(server.address()));

  // Headers only, no SessionStart: closed after the start timeout.
  const auto opened = Clock::now();
  OpenStream silent(stub.get());
  ASSERT_TRUE(silent.WaitDone(std::chrono::seconds(10)));
  const double waited_s = std::chrono::duration<double>(Clock::now() - opened).count();
  const grpc::Status silent_status = silent.Finish();
  EXPECT_EQ(silent_status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_NE(silent_status.error_message().find("no SessionStart"), std::string::npos)
      << silent_status.error_message();
  EXPECT_GE(waited_s, 0.9);

  // A session that stops talking: closed after the idle timeout, its keyframe kept, and the
  // session resumable with its token.
  OpenStream idle(stub.get());
  ASSERT_TRUE(idle.Write(Wrap(TestSessionStart("uav-idle"))));
  auto accepted = idle.WaitAccepted(std::chrono::seconds(10));
  ASSERT_TRUE(accepted.has_value());
  ASSERT_TRUE(idle.Write(Wrap(TestKeyframe(1))));
  ASSERT_TRUE(idle.WaitAck(1, std::chrono::seconds(10)));
  ASSERT_TRUE(idle.WaitDone(std::chrono::seconds(10)));
  const grpc::Status idle_status = idle.Finish();
  EXPECT_EQ(idle_status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_NE(idle_status.error_message().find("idle_timeout_s"), std::string::npos);
  EXPECT_TRUE(idle.Persisted(1));

  auto start = TestSessionStart("uav-idle");
  start.set_resume_token(accepted->resume_token());
  FlyResult resumed = RunFly(stub.get(), {Wrap(start), Wrap(TestKeyframe(2)), WrapEnd()});
  ASSERT_TRUE(resumed.status.ok()) << resumed.status.error_message();
  ASSERT_FALSE(resumed.updates.empty());
  EXPECT_TRUE(resumed.updates[0].accepted().resumed());
  EXPECT_EQ(resumed.updates[0].accepted().last_persisted_seq(), 1u);
  // Ended now: the token cannot reopen it.
  FlyResult again = RunFly(stub.get(), {Wrap(start), WrapEnd()});
  EXPECT_EQ(again.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

TEST(Admission, PerPeerLimitRefusesWithRetryHintAndOneSessionHasOneWriter) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(MakeMap("peer"), {"--admission-max-streams-per-peer", "2"}))
      << server.log();
  auto stub = v1::Localization::NewStub(TestChannel(server.address()));

  OpenStream owner(stub.get());
  ASSERT_TRUE(owner.Write(Wrap(TestSessionStart("uav-owner"))));
  auto accepted = owner.WaitAccepted(std::chrono::seconds(10));
  ASSERT_TRUE(accepted.has_value());
  ASSERT_TRUE(owner.Write(Wrap(TestKeyframe(1))));
  ASSERT_TRUE(owner.WaitAck(1, std::chrono::seconds(10)));

  // A second stream of the same drone with the owner's token: refused while the owner streams.
  auto intruder_start = TestSessionStart("uav-owner");
  intruder_start.set_resume_token(accepted->resume_token());
  FlyResult intruder = RunFly(stub.get(), {Wrap(intruder_start), Wrap(TestKeyframe(2)), WrapEnd()});
  EXPECT_EQ(intruder.status.error_code(), grpc::StatusCode::ABORTED)
      << intruder.status.error_message();
  EXPECT_EQ(intruder.count(v1::FlightUpdate::kAck), 0);

  // The owner keeps writing its session; its seq 2 is its own, not the intruder's.
  ASSERT_TRUE(owner.Write(Wrap(TestKeyframe(2))));
  ASSERT_TRUE(owner.WaitAck(2, std::chrono::seconds(10)));
  EXPECT_TRUE(owner.Persisted(2));

  // Two streams from 127.0.0.1 are open (owner + this one); the third is refused.
  OpenStream second(stub.get());
  ASSERT_TRUE(second.Write(Wrap(TestSessionStart("uav-second"))));
  ASSERT_TRUE(second.WaitAccepted(std::chrono::seconds(10)).has_value());
  OpenStream third(stub.get());
  ASSERT_TRUE(third.WaitDone(std::chrono::seconds(10)));
  const grpc::Status refused = third.Finish();
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("max_streams_per_peer"), std::string::npos)
      << refused.error_message();
  EXPECT_EQ(TrailerValue(third.Trailers(), "retry-after-ms"), "5000");

  ASSERT_TRUE(owner.Write(WrapEnd()));
  EXPECT_TRUE(owner.Finish().ok());
  ASSERT_TRUE(second.Write(WrapEnd()));
  EXPECT_TRUE(second.Finish().ok());
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

// One worker; a greedy session keeps max_inflight keyframes queued all the time while an
// honest one sends a keyframe, waits for its ack, and repeats. Sessions take turns, so while
// the honest keyframe waits the greedy session gets at most ~one turn per worker. (The old pool
// let a session keep its worker while its queue was non-empty: the honest one starved.)
TEST(Admission, BusySessionsTakeTurns) {
  ServerProcess server;
  // No answer thread: one worker for every turn (with one, the greedy session's fusion-only
  // turns may also run beside an engine turn, which is not what this test counts).
  ASSERT_TRUE(server.Start(MakeMap("fair"), {"--threads", "1", "--max-inflight", "8",
                                             "--admission-answer-threads", "0"}))
      << server.log();
  auto stub = v1::Localization::NewStub(TestChannel(server.address()));

  OpenStream greedy(stub.get(), 120);
  ASSERT_TRUE(greedy.Write(Wrap(TestSessionStart("uav-greedy"))));
  ASSERT_TRUE(greedy.WaitAccepted(std::chrono::seconds(10)).has_value());
  std::atomic<bool> stop{false};
  std::thread flood([&] {
    // Write blocks once the server pauses reads (backpressure), so the queue stays full.
    for (uint64_t seq = 1; !stop.load() && seq < 100000; ++seq) {
      if (!greedy.Write(Wrap(TestKeyframe(seq)))) break;
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // greedy's queue is full now

  OpenStream honest(stub.get());
  ASSERT_TRUE(honest.Write(Wrap(TestSessionStart("uav-honest"))));
  ASSERT_TRUE(honest.WaitAccepted(std::chrono::seconds(10)).has_value());
  constexpr int kRounds = 20;
  size_t worst_greedy_turns = 0, greedy_during_waits = 0;
  for (uint64_t seq = 1; seq <= kRounds; ++seq) {
    const size_t greedy_before = greedy.PoseCount();
    ASSERT_TRUE(honest.Write(Wrap(TestKeyframe(seq))));
    ASSERT_TRUE(honest.WaitAck(seq, std::chrono::seconds(20))) << "honest seq " << seq;
    ASSERT_TRUE(honest.WaitPose(seq, std::chrono::seconds(20))) << "honest seq " << seq;
    const size_t during = greedy.PoseCount() - greedy_before;
    worst_greedy_turns = std::max(worst_greedy_turns, during);
    greedy_during_waits += during;
  }
  stop = true;
  const size_t greedy_total = greedy.PoseCount();
  const double mean_greedy_turns = static_cast<double>(greedy_during_waits) / kRounds;
  std::cout << "greedy keyframes answered while one honest keyframe waited: mean "
            << mean_greedy_turns << ", worst " << worst_greedy_turns << " (greedy answered "
            << greedy_total << " in all)\n";
  // One turn (answer) per session with one worker: about one greedy answer per honest wait.
  // Counted where the client receives them, so a greedy answer delivered late lands in a later
  // wait (bursts of up to 8 seen on a loaded machine): the mean is the robust figure, the worst
  // bound only catches a session keeping the worker (then the greedy one answers its whole
  // queue of 8, refilled, before the honest keyframe, every time).
  EXPECT_LE(mean_greedy_turns, 3.0);  // measured 1.4-1.85
  EXPECT_LE(worst_greedy_turns, 10u);
  EXPECT_GT(greedy_total, static_cast<size_t>(kRounds));  // the greedy one was served too
  greedy.Finish();
  flood.join();
  ASSERT_TRUE(honest.Write(WrapEnd()));
  EXPECT_TRUE(honest.Finish().ok());
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

// Unary calls beyond their budget are refused with a retry hint while a Fly session is still
// admitted; GetServerStats counts what happened; reflection is off by default.
TEST(Admission, UnaryFloodHasItsOwnBudgetStatsAndNoReflection) {
  // A surveyed marker at the origin makes every LocalizeFrame near it decode its 1280x960 JPEG
  // and search it for ArUco markers (tens of ms), so 40 concurrent calls overlap.
  const std::string map = MakeMap("unary");
  {
    std::ofstream csv(std::filesystem::path(map).parent_path() / "markers.csv");
    csv << "dictionary,marker_id,size_m,lat,lon,h\nDICT_4X4_50,7,0.4,47.3769,8.5417,450\n";
  }
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-markers", map,
                              (std::filesystem::path(map).parent_path() / "markers.csv").string()});
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  ServerProcess server;
  ASSERT_TRUE(server.Start(map, {"--threads", "1", "--admission-max-unary-inflight", "2"}))
      << server.log();
  auto channel = TestChannel(server.address());
  auto stub = v1::Localization::NewStub(channel);
  auto map_stub = v1::MapService::NewStub(channel);

  // 40 concurrent LocalizeFrame calls of a 1280x960 photo (validation + JPEG header walk each).
  v1::LocalizeFrameRequest request;
  *request.mutable_camera() = TestCamera(1280, 960);
  request.set_jpeg(TestKeyframe(1, 1280, 960).jpeg());
  request.mutable_prior()->mutable_position()->set_latitude_deg(47.3769);
  request.mutable_prior()->mutable_position()->set_longitude_deg(8.5417);
  request.mutable_prior()->mutable_position()->set_height_m(500);
  request.mutable_prior()->set_horizontal_sigma_m(5);
  request.mutable_prior()->set_vertical_sigma_m(5);
  constexpr int kCalls = 40;
  std::vector<std::thread> callers;
  std::atomic<int> refused{0}, with_hint{0}, answered{0};
  for (int i = 0; i < kCalls; ++i) {
    callers.emplace_back([&] {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
      v1::LocalizeFrameResponse response;
      const grpc::Status s = stub->LocalizeFrame(&context, request, &response);
      if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
        ++refused;
        if (!TrailerValue(context.GetServerTrailingMetadata(), "retry-after-ms").empty()) {
          ++with_hint;
        }
      } else {
        ++answered;  // OK: a pose saying why no marker was found
      }
    });
  }
  // Meanwhile a drone starts a session: admitted, its keyframe persisted.
  FlyResult fly = RunFly(stub.get(), {Wrap(TestSessionStart("uav-during-flood")),
                                      Wrap(TestKeyframe(1)), WrapEnd()});
  for (auto& t : callers) t.join();
  EXPECT_TRUE(fly.status.ok()) << fly.status.error_message();
  EXPECT_EQ(fly.count(v1::FlightUpdate::kAck), 1);
  EXPECT_EQ(refused.load() + answered.load(), kCalls);
  EXPECT_GT(refused.load(), 0);
  EXPECT_GE(answered.load(), 2);
  EXPECT_EQ(with_hint.load(), refused.load());
  std::cout << "LocalizeFrame flood: " << answered.load() << " answered, " << refused.load()
            << " refused RESOURCE_EXHAUSTED\n";

  grpc::ClientContext stats_context;
  v1::ServerStats stats;
  ASSERT_TRUE(map_stub->GetServerStats(&stats_context, {}, &stats).ok());
  EXPECT_EQ(stats.unary_refused(), static_cast<uint64_t>(refused.load()));
  EXPECT_EQ(stats.keyframes_processed(), 1u);
  EXPECT_EQ(stats.worker_threads(), 1u);
  EXPECT_GT(stats.rss_bytes(), 0u);
  bool saw_localize = false;
  for (const auto& stage : stats.stages()) {
    if (stage.stage() == "localize_frame") {
      saw_localize = true;
      EXPECT_EQ(stage.count(), static_cast<uint64_t>(answered.load()));
      EXPECT_LE(stage.p50_ms(), stage.p99_ms());
      EXPECT_LE(stage.p99_ms(), stage.max_ms());
    }
  }
  EXPECT_TRUE(saw_localize);

  // Server reflection: the method must not exist (UNIMPLEMENTED) with reflection off.
  grpc::GenericStub generic(channel);
  grpc::ClientContext reflection_context;
  grpc::CompletionQueue cq;
  auto call = generic.PrepareCall(&reflection_context,
                                  "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                  &cq);
  call->StartCall(reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  ASSERT_TRUE(cq.Next(&tag, &ok));
  const std::string list_services("\x3a\x00", 2);  // ServerReflectionRequest{list_services: ""}
  grpc::Slice slice(list_services);
  grpc::ByteBuffer buffer(&slice, 1);
  call->Write(buffer, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  call->WritesDone(reinterpret_cast<void*>(3));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(4));
  while (cq.Next(&tag, &ok) && tag != reinterpret_cast<void*>(4)) {
  }
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNIMPLEMENTED) << status.error_message();
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

// Saturation is visible to load balancers: with every session slot taken, health says
// NOT_SERVING (new drones go elsewhere) and a further stream is refused with a retry hint;
// once the slot frees, SERVING again.
TEST(Admission, HealthReportsSaturation) {
  ServerProcess server;
  ASSERT_TRUE(server.Start(MakeMap("health"), {"--max-sessions", "1"})) << server.log();
  auto channel = TestChannel(server.address());
  auto stub = v1::Localization::NewStub(channel);
  EXPECT_TRUE(IsServing(channel));
  auto wait_for = [&](bool serving) {
    const auto deadline = Clock::now() + std::chrono::seconds(10);
    while (Clock::now() < deadline) {
      if (IsServing(channel) == serving) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  };
  {
    OpenStream only(stub.get());
    ASSERT_TRUE(only.Write(Wrap(TestSessionStart("uav-only"))));
    ASSERT_TRUE(only.WaitAccepted(std::chrono::seconds(10)).has_value());
    EXPECT_TRUE(wait_for(false)) << "health still SERVING with every session slot taken";
    FlyResult refused = RunFly(stub.get(), {Wrap(TestSessionStart("uav-late")), WrapEnd()});
    EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    ASSERT_TRUE(only.Write(WrapEnd()));
    EXPECT_TRUE(only.Finish().ok());
  }
  EXPECT_TRUE(wait_for(true)) << "health did not recover";
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

}  // namespace
}  // namespace geoloc::testing
