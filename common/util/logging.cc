// glog set-up: level, plain stderr lines or JSON lines through a LogSink.
#include "common/util/logging.h"

#include <cstdio>
#include <ctime>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc {
namespace logging_internal {
namespace {
thread_local int debug_depth = 0;
}  // namespace

DebugScope::DebugScope() { ++debug_depth; }
DebugScope::~DebugScope() { --debug_depth; }
bool InDebugScope() { return debug_depth > 0; }
}  // namespace logging_internal

namespace {

void AppendJsonString(std::string_view text, std::string* out) {
  out->push_back('"');
  for (const char c : text) {
    switch (c) {
      case '"': out->append("\\\""); break;
      case '\\': out->append("\\\\"); break;
      case '\n': out->append("\\n"); break;
      case '\r': out->append("\\r"); break;
      case '\t': out->append("\\t"); break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          absl::StrAppendFormat(out, "\\u%04x", static_cast<unsigned char>(c));
        } else {
          out->push_back(c);  // UTF-8 passes through unchanged
        }
    }
  }
  out->push_back('"');
}

const char* LevelName(google::LogSeverity severity) {
  switch (severity) {
    case google::GLOG_INFO: return logging_internal::InDebugScope() ? "debug" : "info";
    case google::GLOG_WARNING: return "warning";
    case google::GLOG_ERROR: return "error";
    default: return "fatal";
  }
}

// Writes each message as one JSON object and newline with a single fwrite, so lines of
// concurrent threads never interleave (stdio locks the stream per call). Sinks must not log.
class JsonStderrSink : public google::LogSink {
 public:
  void send(google::LogSeverity severity, const char* full_filename, const char* base_filename,
            int line, const google::LogMessageTime& time, const char* message,
            size_t message_len) override {
    std::tm utc;
    const std::time_t seconds = time.timestamp();
    gmtime_r(&seconds, &utc);
    std::string out;
    out.reserve(message_len + 128);
    absl::StrAppendFormat(&out, "{\"ts\":\"%04d-%02d-%02dT%02d:%02d:%02d.%06dZ\",\"level\":\"%s\",",
                          utc.tm_year + 1900, utc.tm_mon + 1, utc.tm_mday, utc.tm_hour,
                          utc.tm_min, utc.tm_sec, time.usec(), LevelName(severity));
    out.append("\"msg\":");
    AppendJsonString(std::string_view(message, message_len), &out);
    out.append(",\"file\":");
    AppendJsonString(base_filename, &out);
    absl::StrAppend(&out, ",\"line\":", line, "}\n");
    std::fwrite(out.data(), 1, out.size(), stderr);
  }
};

JsonStderrSink* Sink() {
  static JsonStderrSink* sink = new JsonStderrSink();  // never destroyed: glog may log at exit
  return sink;
}

}  // namespace

absl::Status InitLogging(const char* argv0, const LogOptions& options) {
  int min_level = google::GLOG_INFO;
  int verbosity = 0;
  if (options.level == "debug") {
    verbosity = 1;
  } else if (options.level == "info") {
  } else if (options.level == "warning") {
    min_level = google::GLOG_WARNING;
  } else if (options.level == "error") {
    min_level = google::GLOG_ERROR;
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown log level \"", options.level, "\" (expected debug, info, warning or error)"));
  }
  static std::mutex mutex;
  static bool sink_added = false;
  std::lock_guard<std::mutex> lock(mutex);
  if (!google::IsGoogleLoggingInitialized()) {
    google::InitGoogleLogging(argv0 != nullptr && argv0[0] != '\0' ? argv0 : "geoloc");
  }
  // Never log files: a server's logs belong to its supervisor (journald, container runtime).
  for (int severity = 0; severity < google::NUM_SEVERITIES; ++severity) {
    google::SetLogDestination(severity, "");
  }
  FLAGS_minloglevel = min_level;
  FLAGS_v = verbosity;
  FLAGS_colorlogtostderr = false;
  FLAGS_alsologtostderr = false;
  if (options.json) {
    // glog's own stderr copy off; the sink writes every message that passes minloglevel.
    FLAGS_logtostderr = false;
    FLAGS_stderrthreshold = google::NUM_SEVERITIES;
    if (!sink_added) google::AddLogSink(Sink());
    sink_added = true;
  } else {
    FLAGS_logtostderr = true;
    if (sink_added) google::RemoveLogSink(Sink());
    sink_added = false;
  }
  return absl::OkStatus();
}

}  // namespace geoloc
