// geoloc-client subcommand dispatch, and the small info / localize commands.
#include "client/cli.h"

#include <chrono>
#include <cmath>
#include <memory>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/camera_yaml.h"
#include "client/fly_command.h"
#include "client/geoloc_client.h"
#include "client/results_writer.h"
#include "client/text_table.h"

namespace geoloc {
namespace {

constexpr char kUsage[] =
    "usage:\n"
    "  geoloc-client fly DIR --server ADDR [--out OUTDIR] [--drone-id ID] [--rate HZ]\n"
    "                [--timeout-s N]\n"
    "  geoloc-client info --server ADDR [--timeout-s N]\n"
    "  geoloc-client localize IMAGE.jpg --camera camera.yaml --server ADDR\n"
    "                [--prior LAT,LON,H,SIGMA] [--timeout-s N]\n"
    "ADDR is host:port. --rate 0 (default) sends as fast as acks allow. --timeout-s (default\n"
    "30) bounds connecting and each wait for the server.\n";

int Usage(std::ostream& err, const std::string& problem) {
  err << "geoloc-client: " << problem << "\n" << kUsage;
  return 2;
}

bool ParseDouble(const std::string& s, double* v) { return absl::SimpleAtod(s, v) && std::isfinite(*v); }

std::string StatusText(const absl::Status& s) {
  return absl::StrCat(absl::StatusCodeToString(s.code()), ": ", s.message());
}

absl::StatusOr<std::unique_ptr<GeolocClient>> ConnectFor(const std::string& server,
                                                         double timeout_s) {
  ClientOptions options;
  options.connect_timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  options.rpc_timeout = options.connect_timeout;
  return GeolocClient::Connect(server, options);
}

int RunInfo(const std::string& server, double timeout_s, std::ostream& out, std::ostream& err) {
  absl::StatusOr<std::unique_ptr<GeolocClient>> client = ConnectFor(server, timeout_s);
  if (!client.ok()) {
    err << "cannot connect to " << server << ": " << client.status().message() << "\n";
    return 1;
  }
  absl::StatusOr<v1::MapInfo> info = (*client)->GetMapInfo();
  if (!info.ok()) {
    err << "GetMapInfo failed: " << StatusText(info.status()) << "\n";
    return 1;
  }
  out << absl::StrFormat(
      "map %s (schema %d, crs %s)\nenu origin: lat %.9f lon %.9f h %.3f m (WGS84 ellipsoidal)\n"
      "references: %d ortho tiles, %d street views, %d landmarks, %d markers\n",
      info->map_id(), info->schema_version(), info->crs().empty() ? "-" : info->crs(),
      info->enu_origin().latitude_deg(), info->enu_origin().longitude_deg(),
      info->enu_origin().height_m(), info->ortho_tiles(), info->street_views(),
      info->landmarks(), info->markers());
  for (const v1::GeoBox& box : info->coverage()) {
    out << absl::StrFormat("coverage: lat [%.6f, %.6f] lon [%.6f, %.6f]\n",
                           box.min_latitude_deg(), box.max_latitude_deg(),
                           box.min_longitude_deg(), box.max_longitude_deg());
  }
  return 0;
}

int RunLocalize(const CliArgs& a, double timeout_s, std::ostream& out, std::ostream& err) {
  v1::LocalizeFrameRequest request;
  if (a.flags.count("prior") > 0) {
    std::vector<std::string> parts = absl::StrSplit(a.flags.at("prior"), ',');
    double v[4];
    bool ok = parts.size() == 4;
    for (size_t i = 0; ok && i < 4; ++i) ok = ParseDouble(parts[i], &v[i]);
    if (!ok || v[0] < -90 || v[0] > 90 || v[1] < -180 || v[1] > 180 || !(v[3] > 0)) {
      return Usage(err, "--prior must be LAT,LON,H,SIGMA (degrees, metres, sigma > 0)");
    }
    v1::GnssPrior* prior = request.mutable_prior();
    prior->mutable_position()->set_latitude_deg(v[0]);
    prior->mutable_position()->set_longitude_deg(v[1]);
    prior->mutable_position()->set_height_m(v[2]);
    prior->set_horizontal_sigma_m(v[3]);
    prior->set_vertical_sigma_m(v[3]);
  }
  absl::StatusOr<v1::CameraIntrinsics> camera = ReadCameraYaml(a.flags.at("camera"));
  if (!camera.ok()) {
    err << "cannot read camera: " << camera.status().message() << "\n";
    return 1;
  }
  absl::StatusOr<std::string> jpeg = ReadFileBytes(a.positional[1]);
  if (!jpeg.ok()) {
    err << "cannot read image: " << jpeg.status().message() << "\n";
    return 1;
  }
  *request.mutable_camera() = *camera;
  request.set_jpeg(*std::move(jpeg));
  const std::string& server = a.flags.at("server");
  absl::StatusOr<std::unique_ptr<GeolocClient>> client = ConnectFor(server, timeout_s);
  if (!client.ok()) {
    err << "cannot connect to " << server << ": " << client.status().message() << "\n";
    return 1;
  }
  absl::StatusOr<v1::LocalizeFrameResponse> response = (*client)->LocalizeFrame(request);
  if (!response.ok()) {
    err << "LocalizeFrame failed: " << StatusText(response.status()) << "\n";
    return 1;
  }
  const v1::KeyframePose& p = response->pose();
  out << "status " << PoseStatusName(p.status());
  if (p.has_position()) {
    const std::optional<double> sigma = HorizontalSigmaM(p);
    out << absl::StrFormat(" lat %.9f lon %.9f h %.3f m", p.position().latitude_deg(),
                           p.position().longitude_deg(), p.position().height_m());
    if (sigma) out << absl::StrFormat(" sigma %.2f m", *sigma);
  }
  out << " source " << FixSourceName(p.last_fix_source()) << " inliers " << response->inliers()
      << " reference " << response->reference_id();
  if (!p.reason().empty()) out << " reason \"" << p.reason() << "\"";
  out << "\n";
  return 0;
}

}  // namespace

absl::StatusOr<CliArgs> ParseCliArgs(const std::vector<std::string>& args,
                                     const std::set<std::string>& known) {
  CliArgs out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.size() < 3 || arg.rfind("--", 0) != 0) {
      out.positional.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2);
    std::string value;
    const size_t eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name.resize(eq);
    } else {
      if (i + 1 >= args.size()) return absl::InvalidArgumentError("--" + name + " needs a value");
      value = args[++i];
    }
    if (known.count(name) == 0) return absl::InvalidArgumentError("unknown flag --" + name);
    if (out.flags.count(name) > 0) return absl::InvalidArgumentError("--" + name + " given twice");
    out.flags[name] = value;
  }
  return out;
}

int RunClientCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) return Usage(err, "missing command");
  const std::string& command = args[0];
  if (command == "-h" || command == "--help" || command == "help") {
    out << kUsage;
    return 0;
  }
  std::set<std::string> known;
  size_t positional = 1;
  if (command == "fly") {
    known = {"server", "out", "drone-id", "rate", "timeout-s"};
    positional = 2;
  } else if (command == "info") {
    known = {"server", "timeout-s"};
  } else if (command == "localize") {
    known = {"server", "camera", "prior", "timeout-s"};
    positional = 2;
  } else {
    return Usage(err, "unknown command '" + command + "'");
  }
  absl::StatusOr<CliArgs> a = ParseCliArgs(args, known);
  if (!a.ok()) return Usage(err, std::string(a.status().message()));
  if (a->positional.size() != positional) {
    return Usage(err, positional == 1 ? command + " takes no positional argument"
                                      : command + " takes exactly one positional argument");
  }
  if (a->flags.count("server") == 0) return Usage(err, "missing --server ADDR");
  if (command == "localize" && a->flags.count("camera") == 0) {
    return Usage(err, "missing --camera camera.yaml");
  }
  double timeout_s = 30;
  if (a->flags.count("timeout-s") > 0 &&
      (!ParseDouble(a->flags.at("timeout-s"), &timeout_s) || timeout_s <= 0)) {
    return Usage(err, "--timeout-s must be a number > 0");
  }
  if (command == "info") return RunInfo(a->flags.at("server"), timeout_s, out, err);
  if (command == "localize") return RunLocalize(*a, timeout_s, out, err);

  FlyOptions fly;
  fly.flight_dir = a->positional[1];
  fly.server = a->flags.at("server");
  fly.timeout_s = timeout_s;
  if (a->flags.count("out") > 0) fly.out_dir = a->flags.at("out");
  if (a->flags.count("drone-id") > 0) fly.drone_id = a->flags.at("drone-id");
  if (a->flags.count("rate") > 0 && (!ParseDouble(a->flags.at("rate"), &fly.rate_hz) ||
                                     fly.rate_hz < 0)) {
    return Usage(err, "--rate must be a number >= 0");
  }
  if (absl::Status s = fly.Validate(); !s.ok()) return Usage(err, std::string(s.message()));
  return RunFly(fly, out, err);
}

}  // namespace geoloc
