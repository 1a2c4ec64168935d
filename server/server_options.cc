// ServerOptions: the option registry (one entry per option feeding YAML, flags, banner and the
// example config), validation, YAML loading (yaml-cpp) and the command line (CLI11).
#include "server/server_options.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <type_traits>
#include <utility>

#include <opencv2/calib3d.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "common/util/cli.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

constexpr char kProgram[] = "geoloc-server";

absl::Status BadValue(const std::string& key, const std::string& text, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(key, ": '", text, "' is not ", what));
}

// Shortest decimal text that reads back as exactly `v`.
std::string FormatDouble(double v) {
  // Start with enough digits for the integer part, so 10 reads "10" rather than "1e+01".
  int first = 1;
  if (std::isfinite(v) && std::abs(v) >= 1 && std::abs(v) < 1e15) {
    first = static_cast<int>(std::floor(std::log10(std::abs(v)))) + 1;
  }
  for (int precision = first; precision <= 17; ++precision) {
    const std::string text = absl::StrFormat("%.*g", precision, v);
    double back = 0;
    if (absl::SimpleAtod(text, &back) && back == v) return text;
  }
  return absl::StrFormat("%.17g", v);
}

// Text <-> value for each field type the options use.
absl::Status Parse(const std::string& key, const std::string& text, bool* out) {
  if (!absl::SimpleAtob(text, out)) return BadValue(key, text, "true or false");
  return absl::OkStatus();
}
absl::Status Parse(const std::string& key, const std::string& text, double* out) {
  if (!absl::SimpleAtod(text, out) || std::isnan(*out)) return BadValue(key, text, "a number");
  return absl::OkStatus();
}
absl::Status Parse(const std::string& key, const std::string& text, std::string* out) {
  *out = text;
  return absl::OkStatus();
}
template <typename Int>
  requires std::is_integral_v<Int>
absl::Status Parse(const std::string& key, const std::string& text, Int* out) {
  int64_t v = 0;
  if (!absl::SimpleAtoi(text, &v) || v < static_cast<int64_t>(std::numeric_limits<Int>::min()) ||
      static_cast<uint64_t>(std::max<int64_t>(v, 0)) > std::numeric_limits<Int>::max()) {
    return BadValue(key, text,
                    absl::StrCat("an integer in [", std::numeric_limits<Int>::min(), ", ",
                                 std::numeric_limits<Int>::max(), "]"));
  }
  *out = static_cast<Int>(v);
  return absl::OkStatus();
}
absl::Status Parse(const std::string& key, const std::string& text, std::vector<double>* out) {
  std::string list(absl::StripAsciiWhitespace(text));
  if (!list.empty() && list.front() == '[' && list.back() == ']') {
    list = list.substr(1, list.size() - 2);
  }
  std::vector<double> values;
  for (absl::string_view part : absl::StrSplit(list, ',', absl::SkipWhitespace())) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v) || !std::isfinite(v)) {
      return BadValue(key, text, "a list of numbers (e.g. 30,60,120)");
    }
    values.push_back(v);
  }
  *out = std::move(values);
  return absl::OkStatus();
}

std::string Format(bool v) { return v ? "true" : "false"; }
std::string Format(double v) { return FormatDouble(v); }
std::string Format(const std::string& v) {
  // Quote anything YAML could read as something else (empty, special characters); control
  // characters are escaped, as YAML would fold a raw line break into a space (found by
  // tests/fuzz: a dumped config did not load back).
  const bool has_control =
      std::any_of(v.begin(), v.end(), [](unsigned char c) { return c < 0x20 || c == 0x7f; });
  const bool plain = !v.empty() && !has_control &&
                     v.find_first_of(":#{}[],&*!|>'\"%@`") == std::string::npos &&
                     v.front() != ' ' && v.back() != ' ' && v.front() != '-';
  if (plain) return v;
  std::string out = "\"";
  for (unsigned char c : v) {
    switch (c) {
      case '\\': out += "\\\\"; break;
      case '"': out += "\\\""; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          out += absl::StrFormat("\\x%02x", c);
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}
template <typename Int>
  requires std::is_integral_v<Int>
std::string Format(Int v) {
  return absl::StrCat(v);
}
std::string Format(const std::vector<double>& v) {
  std::vector<std::string> parts;
  for (double x : v) parts.push_back(FormatDouble(x));
  return absl::StrCat("[", absl::StrJoin(parts, ", "), "]");
}

// Builds the list; fields are reached through accessors so that one registration serves any
// ServerOptions instance (parsing, defaults, the banner).
class Registry {
 public:
  void Group(std::string group) { group_ = std::move(group); }

  // `flags` empty: "--" + key with '.' and '_' turned into '-'.
  template <typename Access>
  void Add(std::string key, Access access, std::string help, std::string flags = "") {
    using T = std::remove_reference_t<decltype(access(std::declval<ServerOptions&>()))>;
    ServerOption option = Base(std::move(key), std::move(help), std::move(flags));
    option.is_bool = std::is_same_v<T, bool>;
    option.type_name = std::is_same_v<T, std::string>           ? "TEXT"
                       : std::is_same_v<T, double>              ? "NUMBER"
                       : std::is_same_v<T, std::vector<double>> ? "LIST"
                                                                : "INT";
    const std::string k = option.key;
    option.set = [k, access](const std::string& text, ServerOptions* o) {
      T value{};
      GEOLOC_RETURN_IF_ERROR(Parse(k, text, &value));
      access(*o) = std::move(value);
      return absl::OkStatus();
    };
    option.get = [access](const ServerOptions& o) {
      return Format(access(const_cast<ServerOptions&>(o)));
    };
    list_.push_back(std::move(option));
  }

  // An enum (or an int with named values) written by name.
  template <typename Access, typename E>
  void AddEnum(std::string key, Access access, std::vector<std::pair<std::string, E>> names,
               std::string help) {
    std::vector<std::string> choices;
    for (const auto& [name, value] : names) choices.push_back(name);
    ServerOption option = Base(std::move(key), help, "");
    option.type_name = absl::StrJoin(choices, "|");
    const std::string k = option.key;
    option.set = [k, access, names, choices](const std::string& text, ServerOptions* o) {
      for (const auto& [name, value] : names) {
        if (absl::AsciiStrToLower(text) == absl::AsciiStrToLower(name)) {
          access(*o) = value;
          return absl::OkStatus();
        }
      }
      return BadValue(k, text, absl::StrCat("one of ", absl::StrJoin(choices, ", ")));
    };
    option.get = [access, names](const ServerOptions& o) {
      const E value = access(const_cast<ServerOptions&>(o));
      for (const auto& [name, v] : names) {
        if (v == value) return name;
      }
      return absl::StrCat(static_cast<int64_t>(value));  // not a named value: shown as is
    };
    list_.push_back(std::move(option));
  }

  // A value stored in other units than written (max_message_mib).
  void AddCustom(std::string key, std::string help,
                 std::function<absl::Status(const std::string&, ServerOptions*)> set,
                 std::function<std::string(const ServerOptions&)> get) {
    ServerOption option = Base(std::move(key), std::move(help), "");
    option.type_name = "NUMBER";
    option.set = std::move(set);
    option.get = std::move(get);
    list_.push_back(std::move(option));
  }

  std::vector<ServerOption> Take() { return std::move(list_); }

 private:
  ServerOption Base(std::string key, std::string help, std::string flags) {
    ServerOption option;
    if (flags.empty()) flags = "--" + absl::StrReplaceAll(key, {{".", "-"}, {"_", "-"}});
    option.key = std::move(key);
    option.flags = std::move(flags);
    option.help = std::move(help);
    option.group = group_;
    return option;
  }

  std::string group_;
  std::vector<ServerOption> list_;
};

// `path` is both the field of ServerOptions and the YAML key.
#define GEOLOC_OPTION(registry, path, help) \
  (registry).Add(#path, [](ServerOptions& o) -> auto& { return o.path; }, help)
#define GEOLOC_ENUM_OPTION(registry, path, names, help) \
  (registry).AddEnum(#path, [](ServerOptions& o) -> auto& { return o.path; }, names, help)

std::vector<ServerOption> BuildOptionList() {
  Registry r;
  r.Group("Server");
  r.Add("map", [](ServerOptions& o) -> auto& { return o.map_path; },
        "SQLite map file (created by geoloc-map init)");
  GEOLOC_OPTION(r, results_store,
                "Results log (sessions, keyframes, poses, objects): empty = the map file; "
                "sqlite:///abs/path; postgresql://user@host:port/db shared by replicas");
  GEOLOC_OPTION(r, listen, "host:port to serve on; port 0 picks a free one");
  GEOLOC_OPTION(r, port_file, "If set, the chosen port is written to this file");
  r.Add("worker_threads", [](ServerOptions& o) -> auto& { return o.worker_threads; },
        "Engine pool size, [1, 256]; heavy work never runs on gRPC threads",
        "--threads,--worker-threads");
  r.Add("max_queued_tasks", [](ServerOptions& o) -> auto& { return o.max_queued_tasks; },
        "Pool queue bound; beyond it requests get RESOURCE_EXHAUSTED",
        "--max-queued,--max-queued-tasks");
  r.Add("max_inflight_keyframes",
        [](ServerOptions& o) -> auto& { return o.max_inflight_keyframes; },
        "Per session: reads pause beyond this many queued keyframes (backpressure)",
        "--max-inflight,--max-inflight-keyframes");
  GEOLOC_OPTION(r, max_sessions, "Concurrent Fly streams");
  r.AddCustom(
      "max_message_mib", "Largest accepted message, MiB, (0, 1024]",
      [](const std::string& text, ServerOptions* o) {
        double mib = 0;
        GEOLOC_RETURN_IF_ERROR(Parse("max_message_mib", text, &mib));
        if (!(mib > 0 && mib <= 1024)) return BadValue("max_message_mib", text, "in (0, 1024]");
        o->max_message_bytes = static_cast<size_t>(mib * (1 << 20));
        return absl::OkStatus();
      },
      [](const ServerOptions& o) {
        return FormatDouble(static_cast<double>(o.max_message_bytes) / (1 << 20));
      });
  GEOLOC_OPTION(r, store_images,
                "Keep keyframe JPEGs when a client asks (SessionStart.store_images)");
  r.Add("reflection", [](ServerOptions& o) -> auto& { return o.enable_reflection; },
        "gRPC server reflection (grpcurl); off in production");
  GEOLOC_OPTION(r, shutdown_deadline_s,
                "Drain time on SIGINT/SIGTERM before streams are cancelled, seconds");

  r.Group("Transport security");
  r.Add("tls.cert", [](ServerOptions& o) -> auto& { return o.tls_cert; },
        "PEM certificate chain: serve TLS (with tls.key)", "--tls-cert");
  r.Add("tls.key", [](ServerOptions& o) -> auto& { return o.tls_key; },
        "PEM private key of tls.cert", "--tls-key");
  r.Add("tls.client_ca", [](ServerOptions& o) -> auto& { return o.tls_client_ca; },
        "PEM CA bundle: require and verify client certificates (mTLS)", "--tls-client-ca");
  r.Add("tls.allow_insecure", [](ServerOptions& o) -> auto& { return o.allow_insecure; },
        "Serve plaintext on a non-loopback address (only behind a TLS-terminating proxy)",
        "--allow-insecure");
  r.Add("auth.tokens_file", [](ServerOptions& o) -> auto& { return o.auth_tokens; },
        "CSV drone_id,role,token_sha256 (role drone|admin): every call needs 'authorization: "
        "Bearer <token>' and a drone flies only as itself; with tls.client_ca, certificates' "
        "common names are drone ids too",
        "--auth-tokens");

  r.Group("Admission and fairness (server/admission.h)");
  GEOLOC_OPTION(r, admission.max_unary_inflight,
                "LocalizeFrame + map calls queued or running; beyond: RESOURCE_EXHAUSTED "
                "(a budget of their own, so unary floods cannot refuse Fly streams)");
  GEOLOC_OPTION(r, admission.max_streams_per_peer,
                "Fly streams open from one client address (0: no limit)");
  GEOLOC_OPTION(r, admission.start_timeout_s,
                "A Fly stream that sends no SessionStart within this is closed (DEADLINE_EXCEEDED)");
  GEOLOC_OPTION(r, admission.idle_timeout_s,
                "A session that sends nothing for this long is closed (it stays resumable)");
  GEOLOC_OPTION(r, admission.max_queue_wait_ms,
                "A keyframe that waited longer for its turn is answered fusion-only, marked "
                "degraded (engines skipped); 0 = never");
  GEOLOC_OPTION(r, admission.pose_deadline_ms,
                "A real-time keyframe whose lateness against its capture clock plus the "
                "session's expected engine time passes this is answered fusion-only, marked "
                "degraded; 0 = off");
  GEOLOC_OPTION(r, admission.ingest_threads,
                "Threads that validate, persist and ack keyframes ahead of the engines' turns");
  GEOLOC_OPTION(r, admission.answer_threads,
                "Workers beyond worker_threads for turns without engines (fusion-only answers, "
                "map calls); engine turns run on at most worker_threads workers at once");
  GEOLOC_OPTION(r, admission.reserved_engine_lanes,
                "Engine lanes kept for real-time keyframes: class-1 engine turns (replays faster "
                "than real time, LocalizeFrame) run on at most max(1, worker_threads - this)");
  GEOLOC_OPTION(r, admission.background_nice,
                "OS nice value of a worker while it runs a class-1 engine turn (Linux, per "
                "thread; needs CAP_SYS_NICE or RLIMIT_NICE to restore it); 0 = off");
  GEOLOC_OPTION(r, admission.resume_ttl_s,
                "A resume token expires this long after its session's last keyframe, seconds");
  GEOLOC_OPTION(r, admission.max_concurrent_streams,
                "HTTP/2 streams per client connection (SETTINGS_MAX_CONCURRENT_STREAMS)");
  GEOLOC_OPTION(r, admission.keepalive_time_s,
                "Server keepalive ping interval on idle connections, seconds");
  GEOLOC_OPTION(r, admission.keepalive_timeout_s,
                "A connection whose keepalive ping is not answered in this is closed, seconds");
  GEOLOC_OPTION(r, admission.malloc_trim_interval_s,
                "Free heap pages handed back to the system this often (after stream bursts such "
                "as an HTTP/2 rapid reset), seconds; 0 = never");

  r.Group("Input limits (server/validation.h)");
  GEOLOC_OPTION(r, limits.max_image_pixels, "Camera width * height, pixels");
  GEOLOC_OPTION(r, limits.max_image_bytes, "JPEG bytes per keyframe or LocalizeFrame request");
  GEOLOC_OPTION(r, limits.max_jpeg_scans,
                "Scans in a progressive JPEG (baseline has 1, libjpeg progressive 10)");
  GEOLOC_OPTION(r, limits.max_detections, "Detections per keyframe");
  GEOLOC_OPTION(r, limits.max_map_points, "VO map point observations per keyframe");
  GEOLOC_OPTION(r, limits.max_features, "Precomputed keypoints per keyframe");
  GEOLOC_OPTION(r, limits.max_class_name_bytes, "Bytes of a detection's class name");

  r.Group("Logging");
  GEOLOC_OPTION(r, log.level, "Least severe level logged: debug, info, warning or error");
  GEOLOC_OPTION(r, log.json, "Log one JSON object per line on stderr (for log shippers)");

  r.Group("Session fusion (engine/fusion/fusion_options.h)");
  GEOLOC_ENUM_OPTION(r, fusion.method,
                     (std::vector<std::pair<std::string, FusionMethod>>{
                         {"pose_graph", FusionMethod::kPoseGraph},
                         {"paper", FusionMethod::kPaperScale}}),
                     "Fusion method: robust Sim(3) pose graph, or seed 000's eq. 3 scale");
  GEOLOC_ENUM_OPTION(r, fusion.vo_edge_model,
                     (std::vector<std::pair<std::string, VoEdgeModel>>{
                         {"sim3", VoEdgeModel::kSim3},
                         {"se3_segment_scale", VoEdgeModel::kSe3SegmentScale}}),
                     "VO edges: per-keyframe log-scale random walk, or one scale per segment");
  GEOLOC_ENUM_OPTION(r, fusion.robust_loss,
                     (std::vector<std::pair<std::string, RobustLoss>>{
                         {"none", RobustLoss::kNone},
                         {"huber", RobustLoss::kHuber},
                         {"cauchy", RobustLoss::kCauchy}}),
                     "Robust loss on fix / GNSS priors");
  GEOLOC_OPTION(r, fusion.robust_loss_scale, "Robust loss scale, sigmas");
  GEOLOC_OPTION(r, fusion.outlier_gate_sigma,
                "Fixes with a larger whitened residual (or Mahalanobis distance) are not used");
  GEOLOC_OPTION(r, fusion.vo_rotation_sigma_deg_per_sqrt_100m, "VO rotation noise");
  GEOLOC_OPTION(r, fusion.vo_rotation_sigma_floor_deg, "VO rotation noise floor per edge");
  GEOLOC_OPTION(r, fusion.vo_translation_sigma_fraction, "VO translation noise, of step length");
  GEOLOC_OPTION(r, fusion.vo_translation_sigma_floor_m, "VO translation noise floor per edge");
  GEOLOC_OPTION(r, fusion.scale_walk_sigma_per_sqrt_100m, "Log-scale random walk (sim3 edges)");
  GEOLOC_OPTION(r, fusion.learn_scale_walk,
                "Learn the session's scale-walk rate from each full solve (blended with the prior)");
  GEOLOC_OPTION(r, fusion.scale_walk_learning_stretch_m, "Stretch the log-scale change is measured over");
  GEOLOC_OPTION(r, fusion.scale_walk_prior_weight_100m, "Weight of the prior rate, in 100 m of data");
  GEOLOC_OPTION(r, fusion.scale_walk_learned_min_factor, "Learnt rate at least this x the prior");
  GEOLOC_OPTION(r, fusion.scale_walk_learned_max_factor, "Learnt rate at most this x the prior");
  GEOLOC_OPTION(r, fusion.scale_walk_live_inflation, "Live filter's rate = learnt rate x this");
  GEOLOC_OPTION(r, fusion.min_fixes_to_initialize, "Fixes needed to initialise a VO segment");
  GEOLOC_OPTION(r, fusion.init_inlier_threshold_m, "Robust Umeyama inlier threshold");
  GEOLOC_OPTION(r, fusion.init_min_spread_m, "RMS spread of the fixes along the track");
  GEOLOC_OPTION(r, fusion.init_min_lateral_spread_m,
                "Below: collinear fixes, needing fix rotations or attitude");
  GEOLOC_OPTION(r, fusion.init_ransac_iterations, "Initialisation RANSAC iterations");
  GEOLOC_OPTION(r, fusion.sliding_window_keyframes,
                "Per-keyframe solve over the newest keyframes");
  GEOLOC_OPTION(r, fusion.window_max_iterations, "Solver iterations per window solve");
  GEOLOC_OPTION(r, fusion.max_window_extension, "Window reaches back to the last fix (bounded)");
  GEOLOC_OPTION(r, fusion.full_max_iterations, "Solver iterations of a full optimization");
  GEOLOC_OPTION(r, fusion.full_optimization_min_interval,
                "Full optimizations at least this many keyframes apart");
  GEOLOC_OPTION(r, fusion.full_optimization_interval_fraction,
                "... and this fraction of the keyframes so far");
  GEOLOC_OPTION(r, fusion.full_optimization_lag_keyframes,
                "An unsolved snapshot is solved by the keyframe this many later");
  GEOLOC_OPTION(r, fusion.full_max_keyframes,
                "Full optimization covers the newest N keyframes; 0 = all");
  GEOLOC_OPTION(r, fusion.changed_pose_threshold_m, "Corrections reported beyond this move");
  GEOLOC_OPTION(r, fusion.changed_pose_threshold_deg, "... or this rotation");
  GEOLOC_OPTION(r, fusion.use_gnss, "GNSS as absolute priors (robust loss)");
  GEOLOC_OPTION(r, fusion.use_height, "Height observations as vertical priors (robust loss)");
  GEOLOC_OPTION(r, fusion.altitude.use_barometric, "Fuse AltitudeObservation barometric heights");
  GEOLOC_OPTION(r, fusion.altitude.barometric_sigma_m, "Barometric height 1-sigma (noise + offset), m");
  GEOLOC_OPTION(r, fusion.altitude.use_agl, "Fuse AltitudeObservation AGL over the map's DEM");
  GEOLOC_OPTION(r, fusion.altitude.agl_sigma_m, "AGL (rangefinder) 1-sigma, m");
  GEOLOC_OPTION(r, fusion.altitude.dem_sigma_m, "DEM height 1-sigma under an AGL, m");
  GEOLOC_OPTION(r, fusion.altitude.agl_motion_sigma_m,
                "AGL without GNSS: horizontal sigma of one step since the newest pose, m");
  GEOLOC_OPTION(r, fusion.initialize_from_gnss, "GNSS may initialise a segment without fixes");
  GEOLOC_OPTION(r, fusion.use_attitude, "IMU tilt (and yaw if given) priors");
  GEOLOC_OPTION(r, fusion.gnss_full_optimization_interval,
                "New GNSS priors that request a full optimization");
  GEOLOC_OPTION(r, fusion.bridge_max_speed_mps, "VO reset bridge: largest speed across a reset");
  GEOLOC_OPTION(r, fusion.bridge_rotation_sigma_deg, "VO reset bridge: rotation sigma");
  GEOLOC_OPTION(r, fusion.localized_max_time_from_fix_s,
                "LOCALIZED needs an absolute constraint within this time");
  GEOLOC_OPTION(r, fusion.localized_max_sigma_m, "... and a horizontal sigma below this");
  GEOLOC_OPTION(r, fusion.paper.r_in, "paper method: scale chosen when sigma/mean <= r_in");
  GEOLOC_OPTION(r, fusion.paper.r_out, "paper method: scale reset when sigma/mean >= r_out");
  GEOLOC_OPTION(r, fusion.paper.sigma_s, "paper method: eq. (1) noise of d_s, VO units");
  GEOLOC_OPTION(r, fusion.paper.sigma_g_m, "paper method: eq. (1) noise of d_g, metres");
  GEOLOC_OPTION(r, fusion.paper.min_pair_distance_m,
                "paper method: a new fix pairs with the previous one this far away");
  GEOLOC_OPTION(r, fusion.paper.edge_sigma, "paper method: eq. (5) edge sigma");

  r.Group("Ortho registration (engine/localization/ortho_registrar_options.h)");
  r.Add("ortho.enabled", [](ServerOptions& o) -> auto& { return o.enable_ortho; },
        "Orthophoto registration of JPEG keyframes", "--ortho-enabled,!--no-ortho");
  GEOLOC_ENUM_OPTION(r, ortho.features.detector,
                     (std::vector<std::pair<std::string, FeatureDetector>>{
                         {"SIFT", FeatureDetector::kSift},
                         {"AKAZE", FeatureDetector::kAkaze},
                         {"ORB", FeatureDetector::kOrb}}),
                     "Keyframe feature detector");
  GEOLOC_OPTION(r, ortho.features.max_features, "Keyframe features (strongest); 0 = no limit");
  GEOLOC_OPTION(r, ortho.features.affine_tilts, "ASIFT tilts; 0 = off");
  GEOLOC_OPTION(r, ortho.features.sift_contrast_threshold, "SIFT contrast threshold");
  GEOLOC_OPTION(r, ortho.features.clahe_clip_limit,
                "CLAHE clip limit of the grey image before detection (0 = off)");
  GEOLOC_OPTION(r, ortho.features.clahe_tile_px, "CLAHE tile side, pixels");
  GEOLOC_OPTION(r, ortho.features.akaze_threshold, "AKAZE detector threshold");
  GEOLOC_OPTION(r, ortho.features.orb_fast_threshold, "ORB FAST threshold");
  GEOLOC_OPTION(r, ortho.root_sift, "RootSIFT descriptors");
  GEOLOC_OPTION(r, ortho.tile_max_features, "Map-side extraction when no features are stored");
  GEOLOC_OPTION(r, ortho.matching.ratio, "Lowe ratio; 1 = off");
  GEOLOC_OPTION(r, ortho.matching.mutual, "Keep only mutual nearest neighbours");
  GEOLOC_OPTION(r, ortho.matching.flann_min_train, "KD-tree from this many train rows");
  GEOLOC_OPTION(r, ortho.matching.flann_trees, "FLANN trees");
  GEOLOC_OPTION(r, ortho.matching.flann_checks, "FLANN checks");
  GEOLOC_OPTION(r, ortho.matching.seed, "Seed of the KD-tree construction");
  GEOLOC_ENUM_OPTION(r, ortho.model,
                     (std::vector<std::pair<std::string, OrthoModel>>{
                         {"homography", OrthoModel::kHomography},
                         {"affine", OrthoModel::kAffine}}),
                     "Image-to-ortho model");
  GEOLOC_ENUM_OPTION(r, ortho.usac_method,
                     (std::vector<std::pair<std::string, int>>{{"magsac", cv::USAC_MAGSAC},
                                                               {"default", cv::USAC_DEFAULT},
                                                               {"accurate", cv::USAC_ACCURATE},
                                                               {"prosac", cv::USAC_PROSAC},
                                                               {"parallel", cv::USAC_PARALLEL},
                                                               {"fast", cv::USAC_FAST},
                                                               {"ransac", cv::RANSAC}}),
                     "Robust estimator (OpenCV USAC)");
  GEOLOC_OPTION(r, ortho.ransac_threshold_px, "Inlier threshold, keyframe pixels");
  GEOLOC_OPTION(r, ortho.ransac_max_iterations, "Robust estimator iterations");
  GEOLOC_OPTION(r, ortho.ransac_confidence, "Robust estimator confidence");
  GEOLOC_OPTION(r, ortho.min_inliers, "Inlier floor below which no count is evidence");
  GEOLOC_OPTION(r, ortho.max_log_nfa, "Accept when log10 NFA of the inlier set is below this");
  GEOLOC_OPTION(r, ortho.min_inlier_ratio, "Least inlier ratio");
  GEOLOC_OPTION(r, ortho.min_edge_correlation, "Edge-correlation check (unguided)");
  GEOLOC_OPTION(r, ortho.max_anisotropy, "Largest singular value ratio of the image->ground map");
  GEOLOC_OPTION(r, ortho.max_scale_error, "Footprint scale vs expectation (altitude known)");
  GEOLOC_OPTION(r, ortho.search_sigma_factor, "Search radius, prior sigmas");
  GEOLOC_OPTION(r, ortho.min_search_radius_m, "Search radius floor");
  GEOLOC_OPTION(r, ortho.max_search_radius_m, "Search radius ceiling");
  GEOLOC_OPTION(r, ortho.default_footprint_radius_m, "Footprint radius without altitude");
  GEOLOC_OPTION(r, ortho.max_footprint_radius_m, "Largest footprint radius");
  GEOLOC_OPTION(r, ortho.matching_gsd_ratio, "Keyframe resampled to this times the ortho GSD");
  GEOLOC_OPTION(r, ortho.rectify_with_attitude, "Rectify onto the ground by the attitude prior");
  GEOLOC_OPTION(r, ortho.rectify_north_up, "Rectified view north-up (false: image axes)");
  GEOLOC_OPTION(r, ortho.min_view_px, "Working resolution: least footprint span, pixels");
  GEOLOC_OPTION(r, ortho.max_ortho_upsample, "Working resolution: largest ortho upsampling");
  GEOLOC_OPTION(r, ortho.upsampled_max_features, "Features per 1024^2 px of upsampled ortho");
  GEOLOC_OPTION(r, ortho.rendered_cache_cells, "Upsampled-ortho feature cells cached; 0 = none");
  GEOLOC_OPTION(r, ortho.rendered_cache_mib,
                "Upsampled-ortho feature cells: at most this many MiB (0: no byte cap)");
  GEOLOC_OPTION(r, ortho.max_guided_yaw_sigma_deg,
                "Heading sigma above which the prior's yaw is not trusted for guided matching");
  GEOLOC_OPTION(r, ortho.guided_matching, "Match guided by the prior");
  GEOLOC_OPTION(r, ortho.guided_min_radius_m, "Guided matching radius floor");
  GEOLOC_OPTION(r, ortho.guided_ratio, "Lowe ratio among the guided candidates");
  GEOLOC_OPTION(r, ortho.recentre_radius_m, "Guided radius beyond which a voted shift recentres");
  GEOLOC_OPTION(r, ortho.min_inliers_guided, "Inlier floor of guided registrations");
  GEOLOC_OPTION(r, ortho.edge_check_guided, "Edge-correlation check on guided ones too");
  GEOLOC_OPTION(r, ortho.max_attitude_deviation_deg, "Largest deviation from the attitude prior");
  GEOLOC_OPTION(r, ortho.use_attitude_prior_in_pose, "PnP with the attitude prior as a soft term");
  GEOLOC_OPTION(r, ortho.refine_points,
                "sub-pixel refinement of the inliers' ortho positions (kept when it lowers the RMS)");
  GEOLOC_OPTION(r, ortho.refinement.patch_radius_px, "refinement template half side, pixels");
  GEOLOC_OPTION(r, ortho.refinement.search_px, "refinement shift search half width, pixels");
  GEOLOC_OPTION(r, ortho.refinement.min_zncc, "refinement peak correlation needed");
  GEOLOC_OPTION(r, ortho.scale_search_agl_m, "AGL hypotheses tried without altitude, metres");
  GEOLOC_OPTION(r, ortho.filter_roads, "Drop keypoints on roads (needs a semantic layer)");
  GEOLOC_OPTION(r, ortho.filter_buildings, "Drop keypoints on buildings (needs a semantic layer)");
  GEOLOC_OPTION(r, ortho.filter_vehicles, "Drop keypoints inside detection boxes");
  GEOLOC_OPTION(r, ortho.vehicle_margin_px, "Growth of the detection boxes, pixels");
  GEOLOC_OPTION(r, ortho.exclude_vehicles_from_pose, "PnP skips inliers inside detection boxes");
  GEOLOC_OPTION(r, ortho.min_pose_points, "... unless fewer than this would remain");
  GEOLOC_OPTION(r, ortho.raised_surface_sigmas,
                "PnP camera this many sigmas below the prior height: inliers lifted (roofs on a "
                "terrain-only DEM), height from the prior; 0 = off");
  GEOLOC_OPTION(r, ortho.raised_surface_min_m, "... and at least this far below, metres");
  GEOLOC_OPTION(r, ortho.max_tiles, "Nearest tiles kept per registration");
  GEOLOC_OPTION(r, ortho.max_reference_features, "Map features kept per registration");
  GEOLOC_OPTION(r, ortho.cache_tiles, "Decoded tiles kept in the LRU cache");
  GEOLOC_OPTION(r, ortho.cache_mib,
                "And at most this many MiB of decoded tiles, least recently used evicted first "
                "(0: no byte cap)");
  GEOLOC_OPTION(r, ortho.flat_ground_up_m, "Ground height without DEM and without AGL (ENU up)");
  GEOLOC_OPTION(r, ortho.min_reprojection_sigma_px, "Floor of the covariance's pixel sigma");
  GEOLOC_OPTION(r, ortho.ortho_georeference_sigma_m,
                "Ortho georeference accuracy added to the covariance, metres");
  GEOLOC_OPTION(r, ortho.ortho_gsd_sigma_fraction, "Fraction of the ortho GSD added likewise");
  GEOLOC_OPTION(r, ortho.rng_seed, "Seed of every random choice of the registrar");

  r.Group("Landmark recognition (engine/localization/landmarks/landmark_engine.h)");
  r.Add("landmark.enabled", [](ServerOptions& o) -> auto& { return o.enable_landmark; },
        "Landmark recognition (seed 003) where the map holds landmarks",
        "--landmark-enabled,!--no-landmark");
  GEOLOC_OPTION(r, landmark.max_candidates, "Templates verified per keyframe");
  GEOLOC_OPTION(r, landmark.search_sigma_factor, "Candidate search radius, prior sigmas");
  GEOLOC_OPTION(r, landmark.footprint_radius_m, "Candidate search radius beyond the prior's");
  GEOLOC_OPTION(r, landmark.global_search, "Without a position prior: every template");
  GEOLOC_OPTION(r, landmark.recognizer.min_inliers, "Least inliers of a recognition");
  GEOLOC_OPTION(r, landmark.recognizer.max_log_nfa, "Accept when log10 NFA is below this");
  GEOLOC_OPTION(r, landmark.recognizer.edge_threshold, "Edge-correlation guard (seed 003)");
  GEOLOC_OPTION(r, landmark.recognizer.ransac_threshold_px, "Inlier threshold, keyframe pixels");

  r.Group("Surveyed markers (engine/localization/markers/marker_engine.h)");
  r.Add("marker.enabled", [](ServerOptions& o) -> auto& { return o.enable_marker; },
        "ArUco detection of the map's surveyed markers (seed 002) -> camera fixes",
        "--marker-enabled,!--no-marker");
  GEOLOC_OPTION(r, marker.search_sigma_factor, "Markers within this many prior sigmas ...");
  GEOLOC_OPTION(r, marker.visibility_m, "... plus this range of the prior");
  GEOLOC_OPTION(r, marker.global_search, "Without a position prior: every marker");
  GEOLOC_OPTION(r, marker.survey_position_sigma_m, "Surveyed marker centre 1-sigma");
  GEOLOC_OPTION(r, marker.survey_rotation_sigma_deg, "Surveyed marker orientation 1-sigma");
  GEOLOC_OPTION(r, marker.detector.max_reprojection_px, "Largest corner RMS of a pose");
  GEOLOC_OPTION(r, marker.detector.min_side_px, "Smaller detections are dropped");
  GEOLOC_OPTION(r, marker.unknown_size_m,
                "Printed size of markers not in the map (PnP depth); 0: unknown, rays only");
  r.Add("marker.geolocate_unknown", [](ServerOptions& o) -> auto& { return o.geolocate_markers; },
        "Geolocate markers not in the map over a session's keyframes -> ObjectUpdates",
        "--marker-geolocate-unknown,!--no-marker-geolocate-unknown");
  r.Add("marker.session.min_keyframes",
        [](ServerOptions& o) -> auto& { return o.marker_session.min_keyframes; },
        "Keyframes that must see an unknown marker before it is geolocated");
  r.Add("marker.session.min_baseline_deg",
        [](ServerOptions& o) -> auto& { return o.marker_session.rays.min_baseline_angle_deg; },
        "Refuse an unknown marker whose rays span less than this angle");
  r.Add("marker.session.camera_sigma_floor_m",
        [](ServerOptions& o) -> auto& { return o.marker_session.camera_sigma_floor_m; },
        "Floor of the camera position sigma per axis used for unknown markers");
  r.Group("Client tracks by ray convergence (engine/localization/markers/track_rays.h)");
  r.Add("objects.rays.enabled",
        [](ServerOptions& o) -> auto& { return o.marker_session.client_tracks.enabled; },
        "Geolocate the client's detection tracks in keyframes without an ortho registration by "
        "the convergence of their box-centre rays from the session's answered poses -> "
        "ObjectUpdates",
        "--objects-rays-enabled,!--no-objects-rays");
  r.Add("objects.rays.min_keyframes",
        [](ServerOptions& o) -> auto& { return o.marker_session.client_tracks.min_keyframes; },
        "Keyframes that must see a track before it is geolocated");
  r.Add("objects.rays.min_baseline_deg",
        [](ServerOptions& o) -> auto& {
          return o.marker_session.client_tracks.rays.min_baseline_angle_deg;
        },
        "Refuse a track whose inlier rays span less than this angle");
  r.Add("objects.rays.camera_sigma_floor_m",
        [](ServerOptions& o) -> auto& { return o.marker_session.client_tracks.camera_sigma_floor_m; },
        "Floor of the camera position sigma per axis in a track's covariance");
  r.Add("objects.rays.rotation_sigma_floor_deg",
        [](ServerOptions& o) -> auto& {
          return o.marker_session.client_tracks.rotation_sigma_floor_deg;
        },
        "Floor of the camera rotation sigma per axis in a track's covariance");
  r.Add("objects.rays.update_sigma_ratio",
        [](ServerOptions& o) -> auto& { return o.marker_session.client_tracks.update_sigma_ratio; },
        "A track is answered again when it moves beyond its sigma, its sigma falls below this "
        "fraction of the last one answered ...");
  r.Add("objects.rays.update_keyframe_ratio",
        [](ServerOptions& o) -> auto& { return o.marker_session.client_tracks.update_keyframe_ratio; },
        "... or it rests on this many times the keyframes of the last one answered");
  r.Group("Street views (engine/localization/streetview/streetview_engine.h)");
  r.Add("streetview.enabled", [](ServerOptions& o) -> auto& { return o.enable_streetview; },
        "Place recognition against the map's street views (seed 000) -> rotation + ray fixes; "
        "loads every street view's features at start",
        "--streetview-enabled,!--no-streetview");
  return r.Take();
}

#undef GEOLOC_OPTION
#undef GEOLOC_ENUM_OPTION

const ServerOption* FindOption(const std::string& key) {
  static const auto* index = [] {
    auto* m = new std::map<std::string, const ServerOption*>;
    for (const ServerOption& o : ServerOptionList()) (*m)[o.key] = &o;
    return m;
  }();
  auto it = index->find(key);
  return it == index->end() ? nullptr : it->second;
}

// Flattens a YAML mapping into dotted keys; sequences become comma-separated text.
absl::Status Flatten(const YAML::Node& node, const std::string& prefix,
                     std::vector<std::pair<std::string, std::string>>* out) {
  for (const auto& item : node) {
    const std::string key = prefix + item.first.as<std::string>();
    const YAML::Node& value = item.second;
    if (value.IsMap()) {
      GEOLOC_RETURN_IF_ERROR(Flatten(value, key + ".", out));
    } else if (value.IsSequence()) {
      std::vector<std::string> parts;
      for (const auto& element : value) {
        if (!element.IsScalar()) {
          return absl::InvalidArgumentError(absl::StrCat("'", key, "' holds a nested list"));
        }
        parts.push_back(element.as<std::string>());
      }
      out->emplace_back(key, absl::StrJoin(parts, ","));
    } else if (value.IsNull()) {
      out->emplace_back(key, "");
    } else {
      out->emplace_back(key, value.as<std::string>());
    }
  }
  return absl::OkStatus();
}

}  // namespace

const std::vector<ServerOption>& ServerOptionList() {
  static const auto* list = new std::vector<ServerOption>(BuildOptionList());
  return *list;
}

absl::Status SetServerOption(const std::string& key, const std::string& text,
                             ServerOptions* options) {
  const ServerOption* option = FindOption(key);
  if (option == nullptr) return absl::InvalidArgumentError(absl::StrCat("unknown key '", key, "'"));
  return option->set(text, options);
}

absl::Status ServerOptions::Validate() const {
  if (map_path.empty()) return absl::InvalidArgumentError("--map is required");
  if (!results_store.empty() && !absl::StartsWith(results_store, "sqlite:///") &&
      !absl::StartsWith(results_store, "postgresql://") &&
      !absl::StartsWith(results_store, "postgres://")) {
    return absl::InvalidArgumentError(absl::StrCat(
        "results_store '", results_store, "' is neither sqlite:///abs/path nor postgresql://..."));
  }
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
  if (tls_cert.empty() != tls_key.empty()) {
    return absl::InvalidArgumentError("tls.cert and tls.key go together (both or neither)");
  }
  if (!tls_client_ca.empty() && tls_cert.empty()) {
    return absl::InvalidArgumentError("tls.client_ca (mTLS) needs tls.cert and tls.key");
  }
  GEOLOC_RETURN_IF_ERROR(admission.Validate());
  GEOLOC_RETURN_IF_ERROR(limits.Validate());
  if (log.level != "debug" && log.level != "info" && log.level != "warning" &&
      log.level != "error") {
    return absl::InvalidArgumentError(
        absl::StrCat("log.level '", log.level, "' is not debug, info, warning or error"));
  }
  if (absl::Status s = ortho.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("ortho: ", s.message()));
  }
  if (absl::Status s = landmark.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("landmark: ", s.message()));
  }
  if (absl::Status s = marker.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("marker: ", s.message()));
  }
  if (absl::Status s = marker_session.client_tracks.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("objects.rays: ", s.message()));
  }
  if (absl::Status s = marker_session.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("marker.session: ", s.message()));
  }
  if (absl::Status s = fusion.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("fusion: ", s.message()));
  }
  return absl::OkStatus();
}

std::string ServerOptions::ToString() const {
  std::string out;
  for (const ServerOption& o : ServerOptionList()) {
    absl::StrAppend(&out, "  ", o.key, ": ", o.get(*this), "\n");
  }
  return out;
}

absl::Status LoadServerOptionsYaml(const std::string& path, ServerOptions* options) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return absl::NotFoundError(absl::StrCat("config ", path, ": cannot open the file"));
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("config ", path, ": ", e.what()));
  }
  if (root.IsNull()) return absl::OkStatus();
  if (!root.IsMap()) {
    return absl::InvalidArgumentError(absl::StrCat("config ", path, ": not a mapping"));
  }
  std::vector<std::pair<std::string, std::string>> items;
  absl::Status flat;
  try {
    flat = Flatten(root, "", &items);
  } catch (const YAML::Exception& e) {
    flat = absl::InvalidArgumentError(e.what());
  }
  if (!flat.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("config ", path, ": ", flat.message()));
  }
  for (const auto& [key, text] : items) {
    if (absl::Status s = SetServerOption(key, text, options); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("config ", path, ": ", s.message()));
    }
  }
  return absl::OkStatus();
}

std::string ServerOptionsYaml(const ServerOptions& options) {
  std::string out;
  std::vector<std::string> open;  // sections currently open, outermost first
  for (const ServerOption& o : ServerOptionList()) {
    std::vector<std::string> path = absl::StrSplit(o.key, '.');
    const std::string leaf = path.back();
    path.pop_back();
    size_t common = 0;
    while (common < open.size() && common < path.size() && open[common] == path[common]) {
      ++common;
    }
    open.resize(common);
    for (size_t i = common; i < path.size(); ++i) {
      absl::StrAppend(&out, i == 0 ? "\n" : "", std::string(2 * i, ' '), path[i], ":\n");
      open.push_back(path[i]);
    }
    const std::string indent(2 * path.size(), ' ');
    absl::StrAppend(&out, indent, "# ", o.help, "\n", indent, leaf, ": ", o.get(options), "\n");
  }
  return out;
}

std::optional<int> ParseServerCommandLine(const std::vector<std::string>& args,
                                          ServerOptions* options, std::ostream& out,
                                          std::ostream& err) {
  CLI::App app{"Serves the geoloc.v1 Localization and MapService APIs plus grpc.health.v1 over "
               "one map. Every option is also a key of the --config YAML file (see "
               "deploy/server.example.yaml or --dump-config); flags win over the file.",
               kProgram};
  std::string config_path;
  bool dump_config = false;
  app.add_option("--config", config_path, "YAML file applied before the flags");
  app.add_flag("--dump-config", dump_config,
               "Print the effective configuration as YAML (every key) and exit");
  const ServerOptions defaults;
  const std::vector<ServerOption>& list = ServerOptionList();
  // Flags are read as text and parsed by the same setters as the YAML file.
  std::vector<std::string> texts(list.size());
  std::unique_ptr<bool[]> bools(new bool[list.size()]());
  std::vector<CLI::Option*> flags(list.size());
  for (size_t i = 0; i < list.size(); ++i) {
    const ServerOption& o = list[i];
    const std::string help =
        absl::StrCat(o.help, " [YAML ", o.key, ", default ", o.get(defaults), "]");
    if (o.is_bool) {
      flags[i] = app.add_flag(o.flags, bools[i], help);
    } else {
      flags[i] = app.add_option(o.flags, texts[i], help)->type_name(o.type_name);
    }
    flags[i]->group(o.group);
  }
  cli::AddVersionFlags(app);
  if (std::optional<int> code = cli::Parse(app, args, out, err)) return code;

  ServerOptions parsed;
  if (!config_path.empty()) {
    if (absl::Status s = LoadServerOptionsYaml(config_path, &parsed); !s.ok()) {
      return cli::Fail(err, kProgram, s);
    }
  }
  for (size_t i = 0; i < list.size(); ++i) {
    if (flags[i]->count() == 0) continue;
    const std::string text = list[i].is_bool ? (bools[i] ? "true" : "false") : texts[i];
    if (absl::Status s = list[i].set(text, &parsed); !s.ok()) {
      return cli::UsageError(err, kProgram,
                             absl::StrCat(flags[i]->get_name(), ": ", s.message()));
    }
  }
  if (dump_config) {
    // The map may be left out here: the dump is a template to fill in.
    ServerOptions check = parsed;
    if (check.map_path.empty()) check.map_path = "MAP.sqlite";
    if (absl::Status s = check.Validate(); !s.ok()) {
      return cli::UsageError(err, kProgram, s.message());
    }
    out << ServerOptionsYaml(parsed);
    return cli::kExitOk;
  }
  if (absl::Status s = parsed.Validate(); !s.ok()) {
    return cli::UsageError(err, kProgram, s.message());
  }
  *options = std::move(parsed);
  return std::nullopt;
}

}  // namespace geoloc
