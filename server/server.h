// GeolocServer owns everything one geoloc-server process runs: the store, the map context, the
// worker pool, the services and the gRPC server. Start() binds and serves; Shutdown() drains
// streams until the deadline, finishes queued work and checkpoints the store.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <memory>

#include "absl/status/status.h"
#include "common/util/thread_pool.h"
#include "db/database.h"
#include "server/map_context.h"
#include "server/server_options.h"
#include "server/services.h"
#include "server/serving_state.h"

namespace geoloc {

class GeolocServer {
 public:
  explicit GeolocServer(ServerOptions options) : options_(std::move(options)) {}
  ~GeolocServer();

  // Opens the map (must be initialised), binds the listen address and starts serving.
  absl::Status Start();
  int port() const { return port_; }
  // Human-readable banner: effective options and map summary.
  std::string Banner() const;
  // Stops accepting, lets streams finish until the deadline, then cancels the rest, drains the
  // pool and checkpoints the store. Idempotent.
  void Shutdown();

 private:
  ServerOptions options_;
  std::unique_ptr<Database> db_;
  std::unique_ptr<MapContext> map_;
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<ThreadPool> ingest_pool_;  // keyframe validate + store + ack (stage 1)
  std::unique_ptr<ServingState> serving_;
  std::unique_ptr<LocalizationService> localization_;
  std::unique_ptr<MapServiceImpl> map_service_;
  std::unique_ptr<grpc::Server> server_;
  // Health reports NOT_SERVING while the server is saturated (every session slot taken, or
  // keyframes answered degraded within the last 2 s), so a load balancer or Kubernetes
  // readiness sends new drones elsewhere; SERVING again once it has recovered.
  void MonitorLoad();
  std::thread load_monitor_;
  std::mutex monitor_mutex_;
  std::condition_variable monitor_cv_;
  bool monitor_stop_ = false;
  int port_ = 0;
  bool shut_down_ = false;
  std::chrono::system_clock::time_point deadline_ = std::chrono::system_clock::now();
};

}  // namespace geoloc
