// Everything geoloc-server can be told: command-line flags, optionally on top of a YAML file
// (flags win). Printed at start so an operator sees the effective configuration.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/fusion/fusion_options.h"
#include "common/localization/ortho_registrar_options.h"

namespace geoloc {

struct ServerOptions {
  std::string map_path;                    // SQLite map file (must be initialised)
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one
  std::string port_file;                   // if set, the chosen port is written here
  int worker_threads = 2;                  // engine pool size, [1, 256]
  int max_queued_tasks = 256;              // pool queue bound; beyond it: RESOURCE_EXHAUSTED
  int max_inflight_keyframes = 8;          // per session: reads pause beyond this (backpressure)
  int max_sessions = 64;                   // concurrent Fly streams
  size_t max_message_bytes = 16u << 20;    // largest accepted message (default 16 MiB)
  bool store_images = false;               // keep keyframe JPEGs if the client asks for it
  bool enable_reflection = false;          // gRPC server reflection
  double shutdown_deadline_s = 10;         // drain time on SIGINT/SIGTERM
  FusionOptions fusion;                    // per-session fusion; YAML/flag `fusion_method`
  bool enable_ortho = true;                // orthophoto registration of JPEG keyframes
  OrthoRegistrarOptions ortho;             // its parameters (defaults as measured)

  // OK when every value is in range; INVALID_ARGUMENT naming the first bad one.
  absl::Status Validate() const;
  // One "key: value" line per option, for the start-up banner.
  std::string ToString() const;
};

// Reads a YAML mapping with keys named as the fields above (e.g. `worker_threads: 4`,
// `max_message_mib: 16`) into `options`. INVALID_ARGUMENT on unknown keys or bad values.
absl::Status LoadServerOptionsYaml(const std::string& path, ServerOptions* options);

// Parses argv: --map PATH --listen ADDR [--config FILE.yaml] [--threads N] [--max-queued N]
// [--max-inflight N] [--max-sessions N] [--max-message-mib N] [--store-images] [--reflection]
// [--port-file PATH] [--shutdown-deadline-s S]. A --config file is applied first, then flags.
// INVALID_ARGUMENT with a message for the user; `*help` set when --help was given.
absl::StatusOr<ServerOptions> ParseServerArgs(const std::vector<std::string>& args, bool* help);

// Usage text for --help and errors.
std::string ServerUsage();

}  // namespace geoloc
