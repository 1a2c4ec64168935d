// Early-return helpers for absl::Status / absl::StatusOr, as used across the engine:
//   GEOLOC_RETURN_IF_ERROR(DoThing());
//   GEOLOC_ASSIGN_OR_RETURN(auto value, ComputeValue());
#pragma once

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define GEOLOC_STATUS_CONCAT_INNER(a, b) a##b
#define GEOLOC_STATUS_CONCAT(a, b) GEOLOC_STATUS_CONCAT_INNER(a, b)

#define GEOLOC_RETURN_IF_ERROR(expr)            \
  do {                                          \
    ::absl::Status geoloc_status_ = (expr);     \
    if (!geoloc_status_.ok()) return geoloc_status_; \
  } while (0)

#define GEOLOC_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return tmp.status();                \
  lhs = std::move(tmp).value()

#define GEOLOC_ASSIGN_OR_RETURN(lhs, expr) \
  GEOLOC_ASSIGN_OR_RETURN_IMPL(GEOLOC_STATUS_CONCAT(geoloc_statusor_, __LINE__), lhs, expr)
