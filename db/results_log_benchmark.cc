// AppendKeyframe (+ the fusion inputs and pose upserts that follow it in the server) latency, SQLite vs
// PostgreSQL, each durable on return: SQLite a WAL file with synchronous=FULL; PostgreSQL a
// real local server (db/postgres_test_util.h, fsync on, synchronous_commit on) over loopback
// TCP. Threads(N): N sessions appending at once (SQLite serialises on its one connection;
// PostgreSQL runs them on its pool / the sessions' claim connections).
//   geoloc-results-log-benchmark [--benchmark_filter=...]   (Google Benchmark means)
//   geoloc-results-log-benchmark --percentiles 2000 [--threads 4]   (per-call percentiles)
// Reported, never a pass/fail test.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "benchmark/benchmark.h"
#include "db/postgres_test_util.h"
#include "db/results_store.h"

namespace geoloc {
namespace {

struct Backend {
  std::unique_ptr<ResultsLog> log;
  std::string error;
};

// Started on first use; stopped and deleted when the program exits (static destructor).
testing::PostgresTestServer* Server(std::string* error) {
  static std::string why;
  static std::unique_ptr<testing::PostgresTestServer> server = [] {
    auto started = testing::PostgresTestServer::Start();
    if (!started.ok()) {
      why = std::string(started.status().message());
      return std::unique_ptr<testing::PostgresTestServer>();
    }
    return std::move(*started);
  }();
  *error = why;
  return server.get();
}

Backend Open(const std::string& kind) {
  static int n = 0;
  Backend b;
  std::string url;
  if (kind == "postgres") {
    testing::PostgresTestServer* server = Server(&b.error);
    if (server == nullptr) return b;
    auto fresh = server->FreshDatabaseUrl();
    if (!fresh.ok()) {
      b.error = std::string(fresh.status().message());
      return b;
    }
    url = *fresh;
  } else {
    std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                ("geoloc_bench_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    url = "sqlite://" + (dir / ("results" + std::to_string(++n) + ".sqlite")).string();
  }
  auto log = OpenResultsLog(url);
  if (!log.ok()) {
    b.error = std::string(log.status().message());
    return b;
  }
  b.log = std::move(*log);
  return b;
}

// One backend and one session per thread for each (kind, claim, threads) run, made by whichever
// of the run's threads comes first.
struct Run {
  Backend backend;
  std::vector<int64_t> sessions;
};

Run* GetRun(const std::string& kind, bool claim, int threads) {
  static std::mutex mutex;
  static auto* runs = new std::map<std::string, std::unique_ptr<Run>>;
  std::lock_guard<std::mutex> lock(mutex);
  std::unique_ptr<Run>& run = (*runs)[kind + (claim ? "+claim/" : "/") + std::to_string(threads)];
  if (run == nullptr) {
    run = std::make_unique<Run>();
    run->backend = Open(kind);
    if (run->backend.log != nullptr) {
      for (int t = 0; t < threads; ++t) {
        SessionRecord s;
        s.drone_id = "bench" + std::to_string(t);
        auto created = run->backend.log->CreateSession(s);
        run->sessions.push_back(created.ok() ? created->id : 0);
        if (claim && created.ok()) (void)run->backend.log->ClaimSessionWriter(created->id, 0);
      }
    }
  }
  return run.get();
}

void BM_AppendKeyframeAndPose(benchmark::State& state, const std::string& kind, bool claim) {
  Run* run = GetRun(kind, claim, state.threads());
  ResultsLog* log = run->backend.log.get();
  if (log == nullptr) {
    for (auto _ : state) state.SkipWithError(run->backend.error.c_str());
    return;
  }
  const int64_t session = run->sessions[static_cast<size_t>(state.thread_index())];
  // Google Benchmark may run a benchmark several times (iteration-count probing): continue
  // the session's seqs from what it already holds.
  uint64_t seq = log->GetSession(session)->last_seq;
  for (auto _ : state) {
    KeyframeRecord k;
    k.session_id = session;
    k.seq = ++seq;
    k.timestamp_s = 0.25 * static_cast<double>(seq);
    k.received_unix_s = 1.7e9 + static_cast<double>(seq);
    k.image_bytes = 40000;
    if (!log->AppendKeyframe(k).ok()) state.SkipWithError("AppendKeyframe failed");
    PoseRecord p;
    p.session_id = session;
    p.seq = seq;
    p.status = 2;
    p.reason = "fused";
    if (!log->UpsertPose(p).ok()) state.SkipWithError("UpsertPose failed");
  }
  state.SetItemsProcessed(state.iterations());
}

// What the server writes per answered keyframe since issue 10 item 4: the keyframe, then its
// pose with its fusion inputs (GNSS, attitude and height observations and two fixes with
// rotation) in one transaction.
void BM_AppendKeyframeInputsAndPose(benchmark::State& state, const std::string& kind, bool claim) {
  Run* run = GetRun(kind, claim, state.threads());  // shared with BM_AppendKeyframeAndPose
  ResultsLog* log = run->backend.log.get();
  if (log == nullptr) {
    for (auto _ : state) state.SkipWithError(run->backend.error.c_str());
    return;
  }
  const int64_t session = run->sessions[static_cast<size_t>(state.thread_index())];
  uint64_t seq = log->GetSession(session)->last_seq;
  FusionInputsRecord inputs;
  inputs.session_id = session;
  inputs.has_gnss = inputs.has_attitude = inputs.has_height = inputs.has_answer_position = true;
  inputs.gnss_position_enu[0] = 12.345678901234;
  inputs.gnss_horizontal_sigma_m = 1.5;
  inputs.gnss_vertical_sigma_m = 3;
  inputs.attitude_enu_from_cam_q[0] = 0.9238795325112867;
  inputs.attitude_enu_from_cam_q[1] = 0.3826834323650898;
  inputs.attitude_tilt_sigma_rad = 0.017453292519943295;
  inputs.height_up_m = 3.0123456789;
  inputs.height_sigma_m = 0.3;
  inputs.answer_latitude_deg = 47.3769123456789;
  inputs.answer_longitude_deg = 8.5417123456789;
  inputs.answer_height_m = 453.0123456789;
  FusionFixRecord fix;
  fix.source = 4;
  for (int i = 0; i < 9; ++i) fix.covariance_enu[i] = i % 4 == 0 ? 0.0012345678901 : 1.2345e-5;
  fix.has_rotation = true;
  fix.rotation_sigma_rad = 0.0034906585039886592;
  inputs.fixes = {fix, fix};
  for (auto _ : state) {
    KeyframeRecord k;
    k.session_id = session;
    k.seq = ++seq;
    k.timestamp_s = 0.25 * static_cast<double>(seq);
    k.received_unix_s = 1.7e9 + static_cast<double>(seq);
    k.image_bytes = 40000;
    if (!log->AppendKeyframe(k).ok()) state.SkipWithError("AppendKeyframe failed");
    inputs.seq = seq;
    PoseRecord p;
    p.session_id = session;
    p.seq = seq;
    p.status = 2;
    p.reason = "fused";
    if (!log->UpsertFusionInputsAndPose(inputs, p).ok()) {
      state.SkipWithError("UpsertFusionInputsAndPose failed");
    }
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_AppendKeyframe(benchmark::State& state, const std::string& kind) {
  Backend b = Open(kind);
  if (b.log == nullptr) {
    for (auto _ : state) state.SkipWithError(b.error.c_str());
    return;
  }
  SessionRecord s;
  s.drone_id = "bench";
  const int64_t session = b.log->CreateSession(s)->id;
  uint64_t seq = 0;
  for (auto _ : state) {
    KeyframeRecord k;
    k.session_id = session;
    k.seq = ++seq;
    k.image_bytes = 40000;
    if (!b.log->AppendKeyframe(k).ok()) state.SkipWithError("AppendKeyframe failed");
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_CAPTURE(BM_AppendKeyframe, sqlite, std::string("sqlite"))->UseRealTime();
BENCHMARK_CAPTURE(BM_AppendKeyframe, postgres, std::string("postgres"))->UseRealTime();
BENCHMARK_CAPTURE(BM_AppendKeyframeAndPose, sqlite, std::string("sqlite"), false)
    ->UseRealTime()->Threads(1)->Threads(4);
BENCHMARK_CAPTURE(BM_AppendKeyframeAndPose, postgres_pool, std::string("postgres"), false)
    ->UseRealTime()->Threads(1)->Threads(4);
BENCHMARK_CAPTURE(BM_AppendKeyframeAndPose, postgres_claimed, std::string("postgres"), true)
    ->UseRealTime()->Threads(1)->Threads(4);
BENCHMARK_CAPTURE(BM_AppendKeyframeInputsAndPose, sqlite, std::string("sqlite"), false)
    ->UseRealTime()->Threads(1);
BENCHMARK_CAPTURE(BM_AppendKeyframeInputsAndPose, postgres_claimed, std::string("postgres"), true)
    ->UseRealTime()->Threads(1);

}  // namespace
}  // namespace geoloc

// --percentiles N [--threads T]: instead of Google Benchmark's means (which one slow fsync
// skews on a shared disk), T threads (default 1), each with its own session (claimed, as the
// server does), time N AppendKeyframe calls each per backend; prints p50 / p95 / p99 / max of
// one call and the aggregate keyframes per second.
int main(int argc, char** argv) {
  int n = 0, threads = 1;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--percentiles") n = std::max(1, std::atoi(argv[i + 1]));
    if (std::string(argv[i]) == "--threads") threads = std::max(1, std::atoi(argv[i + 1]));
  }
  if (n > 0) {
    for (const std::string kind : {"sqlite", "postgres"}) {
      geoloc::Backend b = geoloc::Open(kind);
      if (b.log == nullptr) {
        std::printf("%-8s skipped: %s\n", kind.c_str(), b.error.c_str());
        continue;
      }
      std::vector<int64_t> sessions;
      for (int t = 0; t < threads; ++t) {
        geoloc::SessionRecord s;
        s.drone_id = "percentiles" + std::to_string(t);
        sessions.push_back(b.log->CreateSession(s)->id);
        if (!b.log->ClaimSessionWriter(sessions.back(), 0).ok()) return 1;
      }
      std::vector<std::vector<double>> per_thread(static_cast<size_t>(threads));
      std::atomic<int> failures{0};
      const auto start = std::chrono::steady_clock::now();
      std::vector<std::thread> workers;
      for (int t = 0; t < threads; ++t) {
        workers.emplace_back([&, t] {
          for (int k = 1; k <= n; ++k) {
            geoloc::KeyframeRecord record;
            record.session_id = sessions[static_cast<size_t>(t)];
            record.seq = static_cast<uint64_t>(k);
            record.image_bytes = 40000;
            const auto t0 = std::chrono::steady_clock::now();
            if (!b.log->AppendKeyframe(record).ok()) ++failures;
            per_thread[static_cast<size_t>(t)].push_back(
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                    .count());
          }
        });
      }
      for (std::thread& w : workers) w.join();
      const double wall_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::vector<double> ms;
      for (const auto& v : per_thread) ms.insert(ms.end(), v.begin(), v.end());
      std::sort(ms.begin(), ms.end());
      auto at = [&](double q) {
        return ms[std::min(ms.size() - 1, static_cast<size_t>(q * static_cast<double>(ms.size())))];
      };
      std::printf("%-8s AppendKeyframe, %d thread(s) x %d: p50 %.3f ms  p95 %.3f ms  p99 %.3f ms"
                  "  max %.3f ms  %.0f keyframes/s  failures %d\n",
                  kind.c_str(), threads, n, at(0.5), at(0.95), at(0.99), ms.back(),
                  static_cast<double>(ms.size()) / wall_s, failures.load());
    }
    return 0;
  }
  ::benchmark::Initialize(&argc, argv);
  ::benchmark::RunSpecifiedBenchmarks();
  ::benchmark::Shutdown();
  return 0;
}
