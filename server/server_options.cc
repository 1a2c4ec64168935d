// ServerOptions: validation, YAML loading (yaml-cpp) and flag parsing.
#include "server/server_options.h"

#include <yaml-cpp/yaml.h>

#include <cstdlib>
#include <functional>
#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/status_macros.h"

namespace geoloc {

absl::Status ServerOptions::Validate() const {
  if (map_path.empty()) return absl::InvalidArgumentError("--map is required");
  if (listen.find(':') == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("--listen '", listen, "' is not host:port"));
  }
  if (worker_threads < 1 || worker_threads > 256) {
    return absl::InvalidArgumentError("worker_threads must be in [1, 256]");
  }
  if (max_queued_tasks < 1) return absl::InvalidArgumentError("max_queued_tasks must be >= 1");
  if (max_inflight_keyframes < 1 || max_inflight_keyframes > 1024) {
    return absl::InvalidArgumentError("max_inflight_keyframes must be in [1, 1024]");
  }
  if (max_sessions < 1) return absl::InvalidArgumentError("max_sessions must be >= 1");
  if (max_message_bytes < (64u << 10) || max_message_bytes > (1u << 30)) {
    return absl::InvalidArgumentError("max_message_bytes must be in [64 KiB, 1 GiB]");
  }
  if (!(shutdown_deadline_s >= 0 && shutdown_deadline_s <= 3600)) {
    return absl::InvalidArgumentError("shutdown_deadline_s must be in [0, 3600]");
  }
  if (absl::Status s = ortho.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("ortho: ", s.message()));
  }
  if (absl::Status s = fusion.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("fusion: ", s.message()));
  }
  return absl::OkStatus();
}

std::string ServerOptions::ToString() const {
  return absl::StrFormat(
      "  map: %s\n  listen: %s\n  worker_threads: %d\n  max_queued_tasks: %d\n"
      "  max_inflight_keyframes: %d\n  max_sessions: %d\n  max_message_mib: %.2f\n"
      "  store_images: %s\n  reflection: %s\n  shutdown_deadline_s: %.1f\n"
      "  fusion_method: %s\n  ortho: %s\n",
      map_path, listen, worker_threads, max_queued_tasks, max_inflight_keyframes, max_sessions,
      max_message_bytes / double(1 << 20), store_images ? "true" : "false",
      enable_reflection ? "true" : "false", shutdown_deadline_s,
      fusion.method == FusionMethod::kPaperScale ? "paper" : "pose_graph",
      enable_ortho ? "on" : "off");
}

namespace {

// Setters shared by YAML keys and flags, keyed by the YAML name.
using Setter = std::function<absl::Status(const std::string&, ServerOptions*)>;

absl::Status ParseInt(const std::string& key, const std::string& v, int* out) {
  if (!absl::SimpleAtoi(v, out)) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": '", v, "' is not an integer"));
  }
  return absl::OkStatus();
}
absl::Status ParseDouble(const std::string& key, const std::string& v, double* out) {
  if (!absl::SimpleAtod(v, out)) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": '", v, "' is not a number"));
  }
  return absl::OkStatus();
}
absl::Status ParseBool(const std::string& key, const std::string& v, bool* out) {
  if (!absl::SimpleAtob(v, out)) {
    return absl::InvalidArgumentError(absl::StrCat(key, ": '", v, "' is not true/false"));
  }
  return absl::OkStatus();
}

const std::map<std::string, Setter>& Setters() {
  static const auto* setters = new std::map<std::string, Setter>{
      {"map", [](const std::string& v, ServerOptions* o) { o->map_path = v; return absl::OkStatus(); }},
      {"listen", [](const std::string& v, ServerOptions* o) { o->listen = v; return absl::OkStatus(); }},
      {"port_file", [](const std::string& v, ServerOptions* o) { o->port_file = v; return absl::OkStatus(); }},
      {"worker_threads", [](const std::string& v, ServerOptions* o) { return ParseInt("worker_threads", v, &o->worker_threads); }},
      {"max_queued_tasks", [](const std::string& v, ServerOptions* o) { return ParseInt("max_queued_tasks", v, &o->max_queued_tasks); }},
      {"max_inflight_keyframes", [](const std::string& v, ServerOptions* o) { return ParseInt("max_inflight_keyframes", v, &o->max_inflight_keyframes); }},
      {"max_sessions", [](const std::string& v, ServerOptions* o) { return ParseInt("max_sessions", v, &o->max_sessions); }},
      {"max_message_mib", [](const std::string& v, ServerOptions* o) {
         double mib = 0;
         GEOLOC_RETURN_IF_ERROR(ParseDouble("max_message_mib", v, &mib));
         if (!(mib > 0 && mib <= 1024)) return absl::InvalidArgumentError("max_message_mib must be in (0, 1024]");
         o->max_message_bytes = static_cast<size_t>(mib * (1 << 20));
         return absl::OkStatus();
       }},
      {"store_images", [](const std::string& v, ServerOptions* o) { return ParseBool("store_images", v, &o->store_images); }},
      {"reflection", [](const std::string& v, ServerOptions* o) { return ParseBool("reflection", v, &o->enable_reflection); }},
      {"shutdown_deadline_s", [](const std::string& v, ServerOptions* o) { return ParseDouble("shutdown_deadline_s", v, &o->shutdown_deadline_s); }},
      {"ortho", [](const std::string& v, ServerOptions* o) { return ParseBool("ortho", v, &o->enable_ortho); }},
      {"fusion_method", [](const std::string& v, ServerOptions* o) {
         if (v == "pose_graph") {
           o->fusion.method = FusionMethod::kPoseGraph;
         } else if (v == "paper") {
           o->fusion.method = FusionMethod::kPaperScale;
         } else {
           return absl::InvalidArgumentError(absl::StrCat("fusion_method: '", v, "' is not pose_graph or paper"));
         }
         return absl::OkStatus();
       }},
  };
  return *setters;
}

// Flag name -> YAML key; flags without a value are booleans.
const std::map<std::string, std::string>& FlagKeys() {
  static const auto* keys = new std::map<std::string, std::string>{
      {"--map", "map"}, {"--listen", "listen"}, {"--port-file", "port_file"},
      {"--threads", "worker_threads"}, {"--max-queued", "max_queued_tasks"},
      {"--max-inflight", "max_inflight_keyframes"}, {"--max-sessions", "max_sessions"},
      {"--max-message-mib", "max_message_mib"}, {"--store-images", "store_images"},
      {"--reflection", "reflection"}, {"--shutdown-deadline-s", "shutdown_deadline_s"},
      {"--fusion-method", "fusion_method"}, {"--no-ortho", "ortho"}};
  return *keys;
}

}  // namespace

absl::Status LoadServerOptionsYaml(const std::string& path, ServerOptions* options) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("config ", path, ": ", e.what()));
  }
  if (root.IsNull()) return absl::OkStatus();
  if (!root.IsMap()) return absl::InvalidArgumentError(absl::StrCat("config ", path, ": not a mapping"));
  for (const auto& item : root) {
    const std::string key = item.first.as<std::string>();
    auto it = Setters().find(key);
    if (it == Setters().end()) {
      return absl::InvalidArgumentError(absl::StrCat("config ", path, ": unknown key '", key, "'"));
    }
    if (!item.second.IsScalar()) {
      return absl::InvalidArgumentError(absl::StrCat("config ", path, ": '", key, "' is not a scalar"));
    }
    if (absl::Status s = it->second(item.second.as<std::string>(), options); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("config ", path, ": ", s.message()));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<ServerOptions> ParseServerArgs(const std::vector<std::string>& args, bool* help) {
  *help = false;
  ServerOptions options;
  // The config file first, so that flags override it wherever they appear.
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) return absl::InvalidArgumentError("--config needs a file");
      GEOLOC_RETURN_IF_ERROR(LoadServerOptionsYaml(args[i + 1], &options));
    }
  }
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& flag = args[i];
    if (flag == "--help" || flag == "-h") {
      *help = true;
      return options;
    }
    if (flag == "--config") {
      ++i;
      continue;
    }
    auto it = FlagKeys().find(flag);
    if (it == FlagKeys().end()) {
      return absl::InvalidArgumentError(absl::StrCat("unknown argument '", flag, "'"));
    }
    const bool is_bool =
        it->second == "store_images" || it->second == "reflection" || it->second == "ortho";
    std::string value = it->second == "ortho" ? "false" : "true";  // --no-ortho
    if (!is_bool) {
      if (i + 1 >= args.size()) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
      value = args[++i];
    }
    GEOLOC_RETURN_IF_ERROR(Setters().at(it->second)(value, &options));
  }
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  return options;
}

std::string ServerUsage() {
  return "usage: geoloc-server --map MAP.sqlite [--listen 127.0.0.1:50051] [--config FILE.yaml]\n"
         "         [--threads N] [--max-queued N] [--max-inflight N] [--max-sessions N]\n"
         "         [--max-message-mib N] [--store-images] [--reflection] [--port-file PATH]\n"
         "         [--shutdown-deadline-s S] [--fusion-method pose_graph|paper] [--no-ortho]\n"
         "Serves the geoloc.v1 Localization and MapService APIs plus grpc.health.v1 over the map.\n"
         "YAML keys: map, listen, port_file, worker_threads, max_queued_tasks,\n"
         "  max_inflight_keyframes, max_sessions, max_message_mib, store_images, reflection,\n"
         "  shutdown_deadline_s, fusion_method, ortho (true/false). Flags override the file.\n";
}

}  // namespace geoloc
