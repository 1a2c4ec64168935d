// Service handlers: argument checks on the reactor thread, store work on the pool.
#include "server/services.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/logging.h"
#include "server/engine_adapter.h"
#include "server/fly_reactor.h"
#include "server/grpc_status.h"
#include "server/validation.h"

namespace geoloc {
namespace {

// Runs `work` on the pool and finishes `reactor` with its status; RESOURCE_EXHAUSTED when the
// pool refuses.
template <typename Work>
grpc::ServerUnaryReactor* RunUnary(grpc::CallbackServerContext* context, ThreadPool* pool,
                                   Work work) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  if (!pool->TrySubmit([reactor, work = std::move(work)]() mutable {
        reactor->Finish(ToGrpcStatus(work()));
      })) {
    LOG(WARNING) << "refused a unary request from " << context->peer()
                 << ": server work queue is full (RESOURCE_EXHAUSTED)";
    reactor->Finish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 "server work queue is full; retry later"));
  }
  return reactor;
}

constexpr double kDefaultSearchRadiusM = 100;
constexpr double kMaxSearchRadiusM = 2000;

}  // namespace

grpc::ServerBidiReactor<v1::FlightMessage, v1::FlightUpdate>* LocalizationService::Fly(
    grpc::CallbackServerContext* context) {
  return FlyReactor::Create(map_, pool_, options_, &active_sessions_);
}

grpc::ServerUnaryReactor* LocalizationService::LocalizeFrame(
    grpc::CallbackServerContext* context, const v1::LocalizeFrameRequest* request,
    v1::LocalizeFrameResponse* response) {
  return RunUnary(context, pool_, [this, request, response]() -> absl::Status {
    auto result = LocalizeSingleFrame(*map_, *request);
    if (!result.ok()) return result.status();
    *response = std::move(*result);
    return absl::OkStatus();
  });
}

absl::StatusOr<v1::LocalizeFrameResponse> LocalizeSingleFrame(const MapContext& map,
                                                              const v1::LocalizeFrameRequest& r) {
  if (absl::Status s = ValidateLocalizeFrameRequest(r); !s.ok()) return s;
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
  return RunUnary(context, pool_, [this, response]() -> absl::Status {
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
  return RunUnary(context, pool_, [this, request, response]() -> absl::Status {
    auto result = ListReferencesInRegion(*map_, *request);
    if (!result.ok()) return result.status();
    *response = std::move(*result);
    return absl::OkStatus();
  });
}

}  // namespace geoloc
