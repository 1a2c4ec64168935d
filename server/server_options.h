// Everything geoloc-server can be told: command-line flags, optionally on top of a YAML file
// (flags win). Each option is registered once (ServerOptionList, in the way of COLMAP's
// OptionManager): its YAML key, its flag, its help and how to read and write it; the YAML loader,
// the command line, the start-up banner and the example config (deploy/server.example.yaml, from
// --dump-config) all come from that one list, so they cannot disagree.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/util/logging.h"
#include "engine/fusion/fusion_options.h"
#include "engine/localization/landmarks/landmark_engine.h"
#include "engine/localization/markers/marker_engine.h"
#include "engine/localization/markers/marker_session.h"
#include "engine/localization/ortho_registrar_options.h"
#include "server/admission.h"
#include "server/validation.h"

namespace geoloc {

struct ServerOptions {
  std::string map_path;                    // SQLite map file (must be initialised)
  // Where sessions, keyframes, poses and objects go (db/results_store.h): "" = the map file;
  // sqlite:///abs/path; postgresql://user@host:port/db shared by replicas on any host.
  std::string results_store;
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
  // TLS: PEM files. cert + key serve TLS; client_ca also requires and verifies client
  // certificates (mTLS). Without TLS the server binds only to loopback unless allow_insecure.
  std::string tls_cert;
  std::string tls_key;
  std::string tls_client_ca;
  bool allow_insecure = false;             // plaintext beyond loopback (behind a TLS proxy)
  std::string auth_tokens;                 // CSV drone_id,role,token_sha256 (server/auth.h)
  AdmissionOptions admission;              // fairness, timeouts, overload; admission.*
  InputLimits limits;                      // per-message cost bounds; limits.*
  LogOptions log;                          // YAML log.level / log.json
  FusionOptions fusion;                    // per-session fusion; YAML fusion.*
  bool enable_ortho = true;                // orthophoto registration of JPEG keyframes
  OrthoRegistrarOptions ortho;             // its parameters (defaults as measured); ortho.*
  bool enable_landmark = true;             // landmark recognition (runs where the map has some)
  LandmarkEngineOptions landmark;          // landmark.*
  bool enable_marker = true;               // surveyed ArUco markers (where the map has some)
  bool enable_streetview = true;           // street-view place recognition (where the map has some)
  MarkerEngineOptions marker;              // marker.*
  bool geolocate_markers = true;           // unknown markers -> objects (marker.geolocate_unknown)
  MarkerSessionOptions marker_session;     // their per-session accumulator (marker.session.*)

  // OK when every value is in range; INVALID_ARGUMENT naming the first bad one.
  absl::Status Validate() const;
  // One "  key: value" line per registered option, for the start-up banner.
  std::string ToString() const;
};

// One option: YAML key (dotted for sections: "ortho.min_inliers" is `min_inliers:` under
// `ortho:`), CLI11 flag names, help, and its value as text in a ServerOptions.
struct ServerOption {
  std::string key;
  std::string flags;  // e.g. "--threads,--worker-threads"; bool options: "--x,!--no-x" allowed
  std::string help;
  std::string group;  // section of --help
  bool is_bool = false;
  std::string type_name;  // for --help: INT, NUMBER, TEXT, LIST or the names of an enum
  // Parses `text` (a YAML scalar, or comma-separated numbers for lists) into the option;
  // INVALID_ARGUMENT "key: 'text' is not ..." otherwise.
  std::function<absl::Status(const std::string& text, ServerOptions* options)> set;
  // The value as YAML text (scalar or flow sequence) that `set` reads back unchanged.
  std::function<std::string(const ServerOptions& options)> get;
};

// Every option, in the order of the example config.
const std::vector<ServerOption>& ServerOptionList();

// Sets the option with YAML key `key` from `text`. INVALID_ARGUMENT for an unknown key or value.
absl::Status SetServerOption(const std::string& key, const std::string& text,
                             ServerOptions* options);

// Reads a YAML mapping (sections nested, e.g. `ortho: {min_inliers: 20}`) into `options`.
// NOT_FOUND / INVALID_ARGUMENT naming the file for an unreadable file, unknown keys or bad
// values; keys not in the file keep their value.
absl::Status LoadServerOptionsYaml(const std::string& path, ServerOptions* options);

// YAML with every option and its value in `options`, each under its help as a comment.
std::string ServerOptionsYaml(const ServerOptions& options);

// The command line: --config FILE.yaml is applied first, then every flag given, then Validate.
// nullopt: `*options` is ready. Otherwise the exit code to return: 0 after --help, --version or
// --dump-config (printed on `out`); 2 for a usage error (bad flag or value, invalid options);
// 1 when the config file cannot be read or holds bad keys or values. Messages on `err`, prefixed
// "geoloc-server: ".
std::optional<int> ParseServerCommandLine(const std::vector<std::string>& args,
                                          ServerOptions* options, std::ostream& out,
                                          std::ostream& err);

}  // namespace geoloc
