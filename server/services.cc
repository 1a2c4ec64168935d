// Service handlers: argument checks on the reactor thread, store work on the pool.
#include "server/services.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string_view>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/logging.h"
#include "server/engine_adapter.h"
#include "server/fly_reactor.h"
#include "server/grpc_status.h"
#include "server/validation.h"

namespace geoloc {
namespace {

// Runs `work` on the pool and finishes `reactor` with its status. Unary calls have a budget of
// their own (admission.max_unary_inflight, queued + running) so that a flood of them is refused
// early (RESOURCE_EXHAUSTED, trailing metadata retry-after-ms) and never takes the pool from
// Fly streams; `stage` names its latency in the server stats.
template <typename Work>
grpc::ServerUnaryReactor* RunUnary(grpc::CallbackServerContext* context, ThreadPool* pool,
                                   const ServerOptions& options, ServingState* serving,
                                   const char* stage, Work work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  if (auto who = serving->auth.Authenticate(*context); !who.ok()) {
    reactor->Finish(ToGrpcStatus(who.status()));
    return reactor;
  }
  const int limit = options.admission.max_unary_inflight;
  auto refuse = [&](const std::string& why) {
    ++serving->metrics.unary_refused;
    if (uint64_t more = 0; serving->unary_refusal_log.Allow(&more)) {
      LOG(WARNING) << "refused a unary request from " << context->peer() << ": " << why
                   << " (RESOURCE_EXHAUSTED)"
                   << (more > 0 ? absl::StrCat("; ", more, " more refused in the last period")
                                : std::string());
    }
    context->AddTrailingMetadata("retry-after-ms", "1000");
    reactor->Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 absl::StrCat(why, "; retry after 1000 ms")));
  };
  if (serving->metrics.unary_inflight.fetch_add(1) >= limit) {
    serving->metrics.unary_inflight.fetch_sub(1);
    refuse(absl::StrCat(limit, " unary calls in progress already (admission.max_unary_inflight)"));
    return reactor;
  }
  const auto queued_at = std::chrono::steady_clock::now();
  // LocalizeFrame runs the engines: its turns count against the pool's engine lanes, and its
  // time in the server's engine turn estimate. They are class 1 (background), as replays are:
  // behind real-time keyframes' turns, on at most the background engine lanes
  // (admission.reserved_engine_lanes are kept for real-time keyframes) and at
  // admission.background_nice. Map calls are light class-0 turns.
  const bool heavy = std::string_view(stage) == "localize_frame";
  const int priority_class = heavy ? 1 : 0;
  auto task = [reactor, serving, stage, queued_at, heavy, work = std::move(work)]() mutable {
    const auto begin = std::chrono::steady_clock::now();
    const absl::Status status = work();
    if (heavy) serving->engine_turns.AddEngineTurn(MillisecondsSince(begin));
    serving->metrics.Record(stage, MillisecondsSince(queued_at));
    serving->metrics.unary_inflight.fetch_sub(1);
    reactor->Finish(ToGrpcStatus(status));
  };
  // On a unary lane (bounded by the budget above), so unary work takes fair turns with the
  // sessions; straight onto the pool where no lanes exist.
  const std::vector<std::shared_ptr<SerialQueue>>& lanes = serving->unary_lanes;
  const bool queued =
      lanes.empty()
          ? pool->SubmitAt(priority_class, pool->virtual_now(), std::move(task),
                           /*bounded=*/true, heavy)
          : lanes[serving->next_unary_lane.fetch_add(1) % lanes.size()]->Submit(
                std::move(task), priority_class, heavy);
  if (!queued) {
    serving->metrics.unary_inflight.fetch_sub(1);
    refuse("server work queue is full");
  }
  return reactor;
}

constexpr double kDefaultSearchRadiusM = 100;
constexpr double kMaxSearchRadiusM = 2000;

}  // namespace

grpc::ServerBidiReactor<v1::FlightMessage, v1::FlightUpdate>* LocalizationService::Fly(
    grpc::CallbackServerContext* context) {
  return FlyReactor::Create(context, map_, pool_, options_, serving_);
}

grpc::ServerUnaryReactor* LocalizationService::LocalizeFrame(
    grpc::CallbackServerContext* context, const v1::LocalizeFrameRequest* request,
    v1::LocalizeFrameResponse* response) {
  return RunUnary(context, pool_, options_, serving_, "localize_frame",
                  [this, request, response]() -> absl::Status {
    auto result = LocalizeSingleFrame(*map_, *request, options_.limits);
    if (!result.ok()) return result.status();
    *response = std::move(*result);
    return absl::OkStatus();
  });
}

absl::StatusOr<v1::LocalizeFrameResponse> LocalizeSingleFrame(const MapContext& map,
                                                              const v1::LocalizeFrameRequest& r,
                                                              const InputLimits& limits) {
  if (absl::Status s = ValidateLocalizeFrameRequest(r, limits); !s.ok()) return s;
  EnuBox search;
  std::string where;
  if (r.has_prior()) {
    const auto& p = r.prior().position();
    const Eigen::Vector3d c = map.frame.ToEnu({p.latitude_deg(), p.longitude_deg(), p.height_m()});
    const double radius =
        std::min(kMaxSearchRadiusM, std::max(kDefaultSearchRadiusM, 3 * r.prior().horizontal_sigma_m()));
    search = {c.x() - radius, c.y() - radius, c.x() + radius, c.y() + radius};
    where = absl::StrFormat("within %.0f m of the prior (%.6f, %.6f)", radius, p.latitude_deg(),
                            p.longitude_deg());
  } else {
    search = {-1e9, -1e9, 1e9, 1e9};
    where = "anywhere";
  }
  auto found = map.db->QueryFootprints(search, ReferenceKind::kUnspecified, 1);
  if (!found.ok()) return found.status();
  if (found->empty()) {
    return absl::NotFoundError(absl::StrCat("map has no reference data ", where));
  }
  v1::LocalizeFrameResponse response;
  engine::KeyframeInput input;
  input.camera = ToCameraModel(r.camera());
  SetRequestPriors(map, r, &input);
  EnginesOutcome outcome = RunEngines(map, r.jpeg(), &input);
  if (const EnginesOutcome::Found* best = BestFix(outcome)) {
    *response.mutable_pose() = FixToWirePose(map, best->fix);
    response.set_inliers(best->fix.inliers);
    response.set_reference_id(best->fix.reference_id);
    return response;
  }
  if (!outcome.first_error.ok()) return outcome.first_error;
  for (const std::string& note : outcome.notes) {
    GEOLOC_LOG_DEBUG << "LocalizeFrame: no fix from " << note;
  }
  if (outcome.engines_run > 0) {
    response.mutable_pose()->set_reason(absl::StrJoin(outcome.notes, "; "));
  } else {
    response.mutable_pose()->set_reason(absl::StrCat(
        "reference data exists ", where, " but ",
        input.position ? "no engine for it is enabled"
                       : "a single photo needs a prior to search around"));
  }
  response.mutable_pose()->set_status(v1::POSE_STATUS_NOT_INITIALIZED);
  response.mutable_pose()->set_last_fix_source(v1::FIX_SOURCE_NONE);
  return response;
}

grpc::ServerUnaryReactor* MapServiceImpl::GetMapInfo(grpc::CallbackServerContext* context,
                                                     const v1::GetMapInfoRequest* request,
                                                     v1::MapInfo* response) {
  return RunUnary(context, pool_, options_, serving_, "get_map_info",
                  [this, response]() -> absl::Status {
    auto info = BuildMapInfo(*map_);
    if (!info.ok()) return info.status();
    *response = std::move(*info);
    return absl::OkStatus();
  });
}

absl::StatusOr<v1::ListReferencesResponse> ListReferencesInRegion(
    const MapContext& map, const v1::ListReferencesRequest& request) {
  const v1::GeoBox& box = request.region();
  for (double v : {box.min_latitude_deg(), box.max_latitude_deg(), box.min_longitude_deg(),
                   box.max_longitude_deg()}) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError("region has a non-finite value");
  }
  if (box.min_latitude_deg() > box.max_latitude_deg() ||
      box.min_longitude_deg() > box.max_longitude_deg()) {
    return absl::InvalidArgumentError("region is inverted (min > max)");
  }
  if (box.min_latitude_deg() < -90 || box.max_latitude_deg() > 90 ||
      box.min_longitude_deg() < -180 || box.max_longitude_deg() > 180) {
    return absl::InvalidArgumentError("region is outside [-90, 90] x [-180, 180] degrees");
  }
  if (request.kind() < v1::REFERENCE_KIND_UNSPECIFIED || request.kind() > v1::REFERENCE_KIND_MARKER) {
    return absl::InvalidArgumentError("unknown reference kind");
  }
  const size_t limit = request.max_results() == 0 ? 1000 : std::min<size_t>(request.max_results(), 10000);
  auto rows = map.db->QueryFootprints(GeoBoxToEnu(map, box),
                                      static_cast<ReferenceKind>(request.kind()), limit + 1);
  if (!rows.ok()) return rows.status();
  v1::ListReferencesResponse response;
  response.set_truncated(rows->size() > limit);
  for (size_t i = 0; i < rows->size() && i < limit; ++i) {
    const ReferenceFootprint& row = (*rows)[i];
    v1::Reference* ref = response.add_references();
    ref->set_id(row.id);
    ref->set_kind(static_cast<v1::ReferenceKind>(row.kind));
    ref->set_name(row.name);
    *ref->mutable_footprint() = EnuBoxToGeo(map, row.footprint);
  }
  return response;
}

grpc::ServerUnaryReactor* MapServiceImpl::ListReferences(grpc::CallbackServerContext* context,
                                                         const v1::ListReferencesRequest* request,
                                                         v1::ListReferencesResponse* response) {
  return RunUnary(context, pool_, options_, serving_, "list_references",
                  [this, request, response]() -> absl::Status {
    auto result = ListReferencesInRegion(*map_, *request);
    if (!result.ok()) return result.status();
    *response = std::move(*result);
    return absl::OkStatus();
  });
}

grpc::ServerUnaryReactor* MapServiceImpl::GetServerStats(grpc::CallbackServerContext* context,
                                                         const v1::GetServerStatsRequest*,
                                                         v1::ServerStats* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto who = serving_->auth.Authenticate(*context);
  if (!who.ok() || !who->admin) {
    reactor->Finish(who.ok() ? grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                                            "server statistics need an admin token")
                             : ToGrpcStatus(who.status()));
    return reactor;
  }
  *response = serving_->metrics.Snapshot();
  response->set_worker_threads(static_cast<uint32_t>(options_.worker_threads));
  response->set_active_sessions(static_cast<uint32_t>(serving_->active_sessions.load()));
  response->set_max_sessions(static_cast<uint32_t>(options_.max_sessions));
  response->set_queued_tasks(static_cast<uint32_t>(pool_->queued()));
  reactor->Finish(grpc::Status::OK);
  return reactor;
}

}  // namespace geoloc
