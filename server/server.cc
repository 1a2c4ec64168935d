// GeolocServer start-up and graceful shutdown.
#include "server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include <malloc.h>

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <chrono>
#include <iterator>
#include <thread>
#include <limits>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/logging.h"
#include "common/util/status_macros.h"
#include "db/results_store.h"

namespace geoloc {
namespace {

// Linking gRPC's reflection library registers its plugin with every ServerBuilder (a static
// initializer), so reflection answered even with `reflection: false`. This option takes it out
// of the builder's plugin list again.
class WithoutReflection final : public grpc::ServerBuilderOption {
 public:
  void UpdateArguments(grpc::ChannelArguments*) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    plugins->erase(std::remove_if(plugins->begin(), plugins->end(),
                                  [](const std::unique_ptr<grpc::ServerBuilderPlugin>& p) {
                                    return p->name() == "proto_server_reflection";
                                  }),
                   plugins->end());
  }
};

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", what, " ", path));
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

bool IsLoopback(const std::string& listen) {
  const std::string host = listen.substr(0, listen.rfind(':'));
  return host == "127.0.0.1" || host == "localhost" || host == "[::1]" ||
         host.rfind("127.", 0) == 0 || host.rfind("unix:", 0) == 0;
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> Credentials(const ServerOptions& o) {
  if (o.tls_cert.empty()) {
    if (!IsLoopback(o.listen) && !o.allow_insecure) {
      return absl::FailedPreconditionError(absl::StrCat(
          "refusing to serve plaintext on ", o.listen,
          ": beyond loopback give --tls-cert/--tls-key (and --tls-client-ca for mTLS), or "
          "--allow-insecure when a TLS-terminating proxy is in front"));
    }
    if (!IsLoopback(o.listen)) {
      LOG(WARNING) << "serving PLAINTEXT on " << o.listen
                   << " (--allow-insecure): anyone who can connect reads the map catalogue and "
                      "writes sessions; put a TLS proxy in front";
    }
    return grpc::InsecureServerCredentials();
  }
  grpc::SslServerCredentialsOptions ssl(
      o.tls_client_ca.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                              : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  GEOLOC_ASSIGN_OR_RETURN(pair.cert_chain, ReadFile(o.tls_cert, "tls.cert"));
  GEOLOC_ASSIGN_OR_RETURN(pair.private_key, ReadFile(o.tls_key, "tls.key"));
  ssl.pem_key_cert_pairs.push_back(std::move(pair));
  if (!o.tls_client_ca.empty()) {
    GEOLOC_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadFile(o.tls_client_ca, "tls.client_ca"));
  }
  return grpc::SslServerCredentials(ssl);
}

}  // namespace

GeolocServer::~GeolocServer() { Shutdown(); }

absl::Status GeolocServer::Start() {
  GEOLOC_RETURN_IF_ERROR(options_.Validate());
  GEOLOC_ASSIGN_OR_RETURN(db_, OpenStore(options_.map_path, options_.results_store));
  if (auto* split = dynamic_cast<SplitDatabase*>(db_.get())) {
    LOG(INFO) << "results store: " << split->results().Describe();
  }
  GEOLOC_ASSIGN_OR_RETURN(map_, LoadMapContext(db_.get()));
  if (options_.enable_ortho) GEOLOC_RETURN_IF_ERROR(EnableOrthoEngine(map_.get(), options_.ortho));
  if (options_.enable_landmark) {
    GEOLOC_RETURN_IF_ERROR(EnableLandmarkEngine(map_.get(), options_.landmark));
  }
  if (options_.enable_marker) GEOLOC_RETURN_IF_ERROR(EnableMarkerEngine(map_.get(), options_.marker));
  if (options_.enable_streetview) {
    GEOLOC_RETURN_IF_ERROR(EnableStreetViewEngine(map_.get(), StreetViewEngineOptions()));
  }
  GEOLOC_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                          Credentials(options_));
  GEOLOC_ASSIGN_OR_RETURN(Authenticator auth,
                          Authenticator::Load(options_.auth_tokens, !options_.tls_client_ca.empty()));
  if (auth.enabled() && options_.tls_cert.empty() && !IsLoopback(options_.listen)) {
    // A bearer token sent in plaintext can be read off the wire and replayed.
    return absl::FailedPreconditionError(absl::StrCat(
        "auth tokens are accepted only over TLS off loopback; give --tls-cert/--tls-key to "
        "serve ", options_.listen));
  }
  // worker_threads for the engine turns (heavy tasks), plus answer_threads that only the turns
  // without engines (fusion-only answers, map calls) can use when every engine lane is busy.
  pool_ = std::make_unique<ThreadPool>(options_.worker_threads + options_.admission.answer_threads,
                                       options_.max_queued_tasks);
  pool_->set_heavy_limit(options_.worker_threads);
  pool_->set_heavy_reserved(static_cast<size_t>(options_.admission.reserved_engine_lanes));
  if (!pool_->set_background_nice(options_.admission.background_nice)) {
    LOG(WARNING) << "admission.background_nice " << options_.admission.background_nice
                 << " is off: this process may not restore a thread's nice value (needs "
                    "CAP_SYS_NICE or RLIMIT_NICE, e.g. ulimit -e 20); class-1 engine turns run at "
                    "normal priority";
  } else if (pool_->background_nice() > 0) {
    // Threads inherit the nice value of the thread that creates them: start OpenCV's worker
    // threads (TBB) now, at the process's own priority, or the first parallel region of a
    // class-1 engine turn would create them at admission.background_nice for good (seen:
    // two threads left at nice 10 after a few LocalizeFrame calls).
    cv::parallel_for_(cv::Range(0, 4 * std::max(1, cv::getNumThreads())), [](const cv::Range&) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    });
  }
  // Stage 1 is bounded by each session's backlog (reads pause at max_inflight_keyframes), so its
  // queue needs no bound of its own.
  ingest_pool_ = std::make_unique<ThreadPool>(options_.admission.ingest_threads,
                                              std::numeric_limits<size_t>::max());
  serving_ = std::make_unique<ServingState>();
  serving_->auth = std::move(auth);
  serving_->ingest_pool = ingest_pool_.get();
  const size_t lanes = std::max<size_t>(1, options_.worker_threads - 1);
  for (size_t i = 0; i < lanes; ++i) {
    serving_->unary_lanes.push_back(SerialQueue::Create(pool_.get(), /*bounded=*/false));
  }
  localization_ =
      std::make_unique<LocalizationService>(map_.get(), pool_.get(), options_, serving_.get());
  map_service_ =
      std::make_unique<MapServiceImpl>(map_.get(), pool_.get(), options_, serving_.get());

  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder builder;
  if (options_.enable_reflection) {
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  } else {
    builder.SetOption(std::make_unique<WithoutReflection>());
  }
  builder.AddListeningPort(options_.listen, credentials, &port_);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options_.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(options_.max_message_bytes));
  // HTTP/2 hygiene: bounded streams per connection, server keepalive pings (a vanished client's
  // stream is noticed, and its session can be resumed elsewhere), clients may not ping more
  // often than every 10 s without data (ping floods get GOAWAY), idle connections are closed.
  const AdmissionOptions& a = options_.admission;
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, a.max_concurrent_streams);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS,
                             static_cast<int>(a.keepalive_time_s * 1000));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                             static_cast<int>(a.keepalive_timeout_s * 1000));
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, 5 * 60 * 1000);
  builder.RegisterService(localization_.get());
  builder.RegisterService(map_service_.get());
  server_ = builder.BuildAndStart();
  if (!server_ || port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options_.listen,
                                               " (address in use or not local?)"));
  }
  server_->GetHealthCheckService()->SetServingStatus(true);
  load_monitor_ = std::thread([this] { MonitorLoad(); });
  std::vector<std::string> engines;
  for (const auto& engine : map_->engines) engines.push_back(engine->name());
  LOG(INFO) << "serving map " << map_->meta.map_id << " on " << options_.listen << " (port "
            << port_ << "), " << options_.worker_threads << " workers, engines: "
            << (engines.empty() ? "none" : absl::StrJoin(engines, ", "));
  if (!options_.port_file.empty()) {
    std::ofstream out(options_.port_file + ".tmp");
    out << port_ << "\n";
    out.close();
    if (!out || std::rename((options_.port_file + ".tmp").c_str(), options_.port_file.c_str()) != 0) {
      return absl::InternalError(absl::StrCat("cannot write port file ", options_.port_file));
    }
  }
  return absl::OkStatus();
}

std::string GeolocServer::Banner() const {
  std::string out = absl::StrCat("geoloc-server effective config:\n", options_.ToString());
  if (map_) {
    const MapMeta& m = map_->meta;
    auto counts = db_->CountReferences();
    absl::StrAppendFormat(&out,
                          "map %s: schema v%d, ENU origin %.7f, %.7f, %.2f m (WGS84 ellipsoidal), "
                          "crs %s\n",
                          m.map_id, m.schema_version, m.origin_latitude_deg,
                          m.origin_longitude_deg, m.origin_height_m, m.crs);
    if (counts.ok()) {
      absl::StrAppendFormat(&out, "  references: %d ortho tiles, %d street views, %d landmarks, "
                                  "%d markers\n",
                            counts->ortho_tiles, counts->street_views, counts->landmarks,
                            counts->markers);
    }
  }
  return out;
}

void GeolocServer::MonitorLoad() {
  using Clock = std::chrono::steady_clock;
  uint64_t degraded_seen = serving_->metrics.keyframes_degraded.load();
  Clock::time_point last_degraded = Clock::now() - std::chrono::hours(1);
  bool serving = true;
  int ticks = 0;
  std::unique_lock<std::mutex> lock(monitor_mutex_);
  while (!monitor_cv_.wait_for(lock, std::chrono::milliseconds(500), [this] { return monitor_stop_; })) {
    // A burst of streams (an HTTP/2 rapid reset: tens of thousands of calls opened and
    // cancelled at once) leaves its freed call memory in glibc's arenas, so the process keeps
    // the burst's peak RSS (64 -> 595 MiB after 20,000 resets, tests/deploy/rapid_reset_test.py);
    // handing free pages back every malloc_trim_interval_s returns it.
    if (options_.admission.malloc_trim_interval_s > 0 &&
        ++ticks * 0.5 >= options_.admission.malloc_trim_interval_s) {
      ticks = 0;
      malloc_trim(0);
    }
    const uint64_t degraded = serving_->metrics.keyframes_degraded.load();
    if (degraded != degraded_seen) last_degraded = Clock::now();
    degraded_seen = degraded;
    const bool full = serving_->active_sessions.load() >= options_.max_sessions;
    const bool shedding = Clock::now() - last_degraded < std::chrono::seconds(2);
    const bool now_serving = !full && !shedding;
    if (now_serving == serving) continue;
    serving = now_serving;
    server_->GetHealthCheckService()->SetServingStatus(serving);
    if (serving) {
      LOG(INFO) << "load: recovered, health SERVING";
    } else {
      LOG(WARNING) << "load: saturated (" << (full ? "every session slot taken" : "answering degraded")
                   << "), health NOT_SERVING";
    }
  }
}

void GeolocServer::Shutdown() {
  if (shut_down_) return;
  shut_down_ = true;
  if (load_monitor_.joinable()) {
    {
      std::lock_guard<std::mutex> lock(monitor_mutex_);
      monitor_stop_ = true;
    }
    monitor_cv_.notify_all();
    load_monitor_.join();
  }
  if (server_) {
    LOG(INFO) << "shutdown: not serving new calls; draining open streams (deadline "
              << options_.shutdown_deadline_s << " s, " << localization_->active_sessions()
              << " sessions open)";
    server_->GetHealthCheckService()->SetServingStatus(false);
    deadline_ = std::chrono::system_clock::now() +
                std::chrono::milliseconds(static_cast<int64_t>(options_.shutdown_deadline_s * 1000));
    server_->Shutdown(deadline_);  // waits for streams, cancels what is left at the deadline
    LOG(INFO) << "shutdown: streams closed; finishing queued work";
  }
  if (ingest_pool_) {
    // Keyframes read but not yet stored: stored and acked within the deadline, else dropped
    // unacknowledged (the clients resend them after resuming).
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline_ - std::chrono::system_clock::now());
    if (!ingest_pool_->WaitIdleFor(std::max(left, std::chrono::milliseconds(500)))) {
      const size_t dropped = ingest_pool_->ShutdownNow();
      LOG(WARNING) << "shutdown: deadline reached; " << dropped
                   << " keyframes not stored, dropped unacknowledged (clients resend them)";
    }
    ingest_pool_->Shutdown();
  }
  if (pool_) {
    // Work already queued (keyframes read but not processed) gets what is left of the deadline
    // (at least 1 s); what still has not started is dropped unacknowledged, and the clients
    // resend it after resuming. Nothing acknowledged is lost: acks follow the store's commit.
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline_ - std::chrono::system_clock::now());
    if (!pool_->WaitIdleFor(std::max(left, std::chrono::milliseconds(1000)))) {
      const size_t dropped = pool_->ShutdownNow();
      LOG(WARNING) << "shutdown: deadline reached; " << dropped
                   << " queued tasks dropped unacknowledged (clients resend them on resume)";
    }
    pool_->Shutdown();
  }
  if (server_) server_->Wait();
  if (db_) {
    if (absl::Status s = db_->Checkpoint(); !s.ok()) {
      LOG(WARNING) << "shutdown: store checkpoint failed: " << s.message();
    } else {
      LOG(INFO) << "shutdown: queued work done, store checkpointed";
    }
  }
}

}  // namespace geoloc
