// GeolocServer start-up and graceful shutdown.
#include "server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include <chrono>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/logging.h"
#include "common/util/status_macros.h"

namespace geoloc {

GeolocServer::~GeolocServer() { Shutdown(); }

absl::Status GeolocServer::Start() {
  GEOLOC_RETURN_IF_ERROR(options_.Validate());
  GEOLOC_ASSIGN_OR_RETURN(db_, OpenDatabase(options_.map_path, DatabaseOptions{}));
  GEOLOC_ASSIGN_OR_RETURN(map_, LoadMapContext(db_.get()));
  if (options_.enable_ortho) GEOLOC_RETURN_IF_ERROR(EnableOrthoEngine(map_.get(), options_.ortho));
  if (options_.enable_landmark) {
    GEOLOC_RETURN_IF_ERROR(EnableLandmarkEngine(map_.get(), options_.landmark));
  }
  if (options_.enable_marker) GEOLOC_RETURN_IF_ERROR(EnableMarkerEngine(map_.get(), options_.marker));
  pool_ = std::make_unique<ThreadPool>(options_.worker_threads, options_.max_queued_tasks);
  localization_ = std::make_unique<LocalizationService>(map_.get(), pool_.get(), options_);
  map_service_ = std::make_unique<MapServiceImpl>(map_.get(), pool_.get());

  grpc::EnableDefaultHealthCheckService(true);
  if (options_.enable_reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options_.listen, grpc::InsecureServerCredentials(), &port_);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options_.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(options_.max_message_bytes));
  builder.RegisterService(localization_.get());
  builder.RegisterService(map_service_.get());
  server_ = builder.BuildAndStart();
  if (!server_ || port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", options_.listen,
                                               " (address in use or not local?)"));
  }
  server_->GetHealthCheckService()->SetServingStatus(true);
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

void GeolocServer::Shutdown() {
  if (shut_down_) return;
  shut_down_ = true;
  if (server_) {
    LOG(INFO) << "shutdown: not serving new calls; draining open streams (deadline "
              << options_.shutdown_deadline_s << " s, " << localization_->active_sessions()
              << " sessions open)";
    server_->GetHealthCheckService()->SetServingStatus(false);
    const auto deadline = std::chrono::system_clock::now() +
                          std::chrono::milliseconds(static_cast<int64_t>(
                              options_.shutdown_deadline_s * 1000));
    server_->Shutdown(deadline);  // waits for streams, cancels what is left at the deadline
    LOG(INFO) << "shutdown: streams closed; finishing queued work";
  }
  if (pool_) pool_->Shutdown();   // finishes queued work (persists what was read)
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
