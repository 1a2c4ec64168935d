// Process-wide logging on glog: one call at start-up picks the level and the line format.
// Plain lines are glog's own ("I20240102 15:04:05.123456 1234 session.cc:42] ..."); JSON
// lines are one object per line on stderr with ts (UTC, RFC 3339, microseconds), level, msg,
// file, line, for log shippers. Use LOG(INFO|WARNING|ERROR) as usual and GEOLOC_LOG_DEBUG for
// debug lines (VLOG(1) that the JSON sink labels "debug"; plain VLOG(1) lines are "info").
#pragma once

#include <string>

#include <glog/logging.h>

#include "absl/status/status.h"

namespace geoloc {

struct LogOptions {
  std::string level = "info";  // debug|info|warning|error
  bool json = false;           // one JSON object per line on stderr: ts, level, msg, file, line
};

// Initialises glog once per process (later calls only change level and format, so tests and
// tools may call it again). Logs go to stderr only, never to files. INVALID_ARGUMENT for an
// unknown level (nothing is changed then).
absl::Status InitLogging(const char* argv0, const LogOptions& options);

namespace logging_internal {
// Marks the log message built in the same full expression as debug for the JSON sink. The
// temporary outlives the LogMessage temporary constructed after it (destroyed in reverse order),
// so the flag is still set when glog flushes the message to the sinks.
class DebugScope {
 public:
  DebugScope();
  ~DebugScope();
  DebugScope(const DebugScope&) = delete;
  DebugScope& operator=(const DebugScope&) = delete;
};
bool InDebugScope();
}  // namespace logging_internal

}  // namespace geoloc

// Debug-level line: emitted only with level "debug" (VLOG(1) is on); streams like LOG(INFO).
#define GEOLOC_LOG_DEBUG                                          \
  !VLOG_IS_ON(1) ? (void)0                                        \
                 : ::google::LogMessageVoidify() &                \
                       (::geoloc::logging_internal::DebugScope(), LOG(INFO))
