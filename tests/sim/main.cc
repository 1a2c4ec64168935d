// geoloc-sim: generates a synthetic world (reference data + ground truth) and flights over it.
//   geoloc-sim world --seed N --out WDIR [--size-m 1500] [--gsd-m 0.25] [--origin LAT,LON[,H]]
//   geoloc-sim flight --world WDIR --profile P --out FDIR [--seed N] [--frames N] [--width W ...]
// Run without arguments for every flag.
#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "tests/sim/flight.h"
#include "tests/sim/trajectory.h"
#include "tests/sim/world_writer.h"

namespace {

using geoloc::sim::FlightOptions;
using geoloc::sim::WorldOptions;

constexpr char kUsage[] =
    "usage:\n"
    "  geoloc-sim world --seed N --out WDIR [--size-m 1500] [--gsd-m 0.25] [--origin LAT,LON[,H]]\n"
    "      [--relief-m 2] [--streetview-spacing-m 40 (0 = none)] [--reference-removed 0.3]\n"
    "  geoloc-sim flight --world WDIR --profile survey|street|markers|transit|long --out FDIR\n"
    "      [--seed 1] [--frames N] [--width 640 --height 480] [--no-images] [--supersample 2]\n"
    "      [--gnss nominal|faulty|off] [--gnss-fault-m 60] [--gnss-denied FIRST:LAST]...\n"
    "      [--gnss-dropout 0.02] [--scale-drift-pct 2] [--vo-resets-per-km X] [--season 0..1]\n"
    "      [--jpeg-quality 88] [--no-appearance-gap] [--map-points 80]\n";

int Fail(const std::string& message) {
  std::fprintf(stderr, "geoloc-sim: %s\n%s", message.c_str(), kUsage);
  return 2;
}

bool ParseArgs(int argc, char** argv, std::multimap<std::string, std::string>* flags, std::string* error) {
  static const std::vector<std::string> kSwitches = {"--no-images", "--no-appearance-gap"};
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--", 0) != 0) { *error = "unexpected argument " + a; return false; }
    if (std::find(kSwitches.begin(), kSwitches.end(), a) != kSwitches.end()) {
      flags->emplace(a, "1");
      continue;
    }
    if (i + 1 >= argc) { *error = "missing value for " + a; return false; }
    flags->emplace(a, argv[++i]);
  }
  return true;
}

template <typename T>
bool Get(const std::multimap<std::string, std::string>& f, const std::string& k, T* out, std::string* error) {
  auto it = f.find(k);
  if (it == f.end()) return true;
  bool ok;
  if constexpr (std::is_same_v<T, double>) ok = absl::SimpleAtod(it->second, out);
  else if constexpr (std::is_same_v<T, std::string>) { *out = it->second; ok = true; }
  else ok = absl::SimpleAtoi(it->second, out);
  if (!ok) *error = "bad value for " + k + ": " + it->second;
  return ok;
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int RunWorld(const std::multimap<std::string, std::string>& f) {
  static const std::vector<std::string> known = {"--seed", "--out", "--size-m", "--gsd-m", "--origin",
                                                 "--relief-m", "--streetview-spacing-m", "--reference-removed"};
  for (const auto& [k, v] : f)
    if (std::find(known.begin(), known.end(), k) == known.end()) return Fail("unknown flag " + k);
  WorldOptions o;
  std::string err, out, origin;
  uint64_t seed = 0;
  if (!Get(f, "--seed", &seed, &err) || !Get(f, "--out", &out, &err) || !Get(f, "--size-m", &o.size_m, &err) ||
      !Get(f, "--gsd-m", &o.gsd_m, &err) || !Get(f, "--origin", &origin, &err) ||
      !Get(f, "--relief-m", &o.relief_m, &err) || !Get(f, "--streetview-spacing-m", &o.streetview_spacing_m, &err) ||
      !Get(f, "--reference-removed", &o.reference_vehicles_removed, &err))
    return Fail(err);
  if (out.empty()) return Fail("world needs --out");
  o.seed = seed;
  if (!origin.empty()) {
    std::vector<std::string> parts = absl::StrSplit(origin, ',');
    if (parts.size() < 2 || !absl::SimpleAtod(parts[0], &o.origin.latitude_deg) ||
        !absl::SimpleAtod(parts[1], &o.origin.longitude_deg) ||
        (parts.size() > 2 && !absl::SimpleAtod(parts[2], &o.origin.height_m)))
      return Fail("--origin wants LAT,LON[,HEIGHT]");
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto world = geoloc::sim::GenerateWorld(o);
  if (!world.ok()) return Fail(std::string(world.status().message()));
  const absl::Status s = geoloc::sim::WriteWorld(*world, out, {});
  if (!s.ok()) return Fail(std::string(s.message()));
  std::printf("world %s: %zu buildings, %zu vehicles, %zu markers, %zu landmarks in %.1f s\n", out.c_str(),
              world->buildings.size(), world->vehicles.size(), world->markers.size(), world->landmarks.size(),
              Seconds(t0));
  return 0;
}

int RunFlightCommand(const std::multimap<std::string, std::string>& f) {
  static const std::vector<std::string> known = {
      "--world", "--profile", "--out", "--seed", "--frames", "--width", "--height", "--no-images",
      "--supersample", "--gnss", "--gnss-fault-m", "--gnss-denied", "--gnss-dropout", "--scale-drift-pct",
      "--vo-resets-per-km", "--season", "--jpeg-quality", "--no-appearance-gap", "--map-points"};
  for (const auto& [k, v] : f)
    if (std::find(known.begin(), known.end(), k) == known.end()) return Fail("unknown flag " + k);
  FlightOptions o;
  std::string err;
  if (!Get(f, "--profile", &o.profile, &err)) return Fail(err);
  geoloc::sim::ApplyProfileDefaults(&o);
  if (f.count("--no-appearance-gap")) o.appearance = geoloc::sim::AppearanceOptions();
  uint64_t seed = o.seed;
  if (!Get(f, "--world", &o.world_dir, &err) || !Get(f, "--out", &o.out_dir, &err) ||
      !Get(f, "--seed", &seed, &err) || !Get(f, "--frames", &o.max_frames, &err) ||
      !Get(f, "--width", &o.width, &err) || !Get(f, "--height", &o.height, &err) ||
      !Get(f, "--supersample", &o.supersample, &err) || !Get(f, "--gnss", &o.gnss.mode, &err) ||
      !Get(f, "--gnss-fault-m", &o.gnss.fault_max_m, &err) ||
      !Get(f, "--gnss-dropout", &o.gnss.dropout_probability, &err) ||
      !Get(f, "--scale-drift-pct", &o.vo.scale_drift_pct_per_100m, &err) ||
      !Get(f, "--vo-resets-per-km", &o.vo.resets_per_km, &err) ||
      !Get(f, "--season", &o.appearance.season, &err) ||
      !Get(f, "--jpeg-quality", &o.appearance.jpeg_quality, &err) ||
      !Get(f, "--map-points", &o.map_points_per_frame, &err))
    return Fail(err);
  o.seed = seed;
  o.render = f.count("--no-images") == 0;
  if (f.count("--gnss-denied")) o.gnss.denied.clear();
  for (auto [it, end] = f.equal_range("--gnss-denied"); it != end; ++it) {
    std::vector<std::string> p = absl::StrSplit(it->second, ':');
    int a, b;
    if (p.size() != 2 || !absl::SimpleAtoi(p[0], &a) || !absl::SimpleAtoi(p[1], &b))
      return Fail("--gnss-denied wants FIRST:LAST (0-based frames)");
    o.gnss.denied.emplace_back(a, b);
  }
  if (o.world_dir.empty()) return Fail("flight needs --world");
  const auto t0 = std::chrono::steady_clock::now();
  auto options = geoloc::sim::ReadWorldOptions(o.world_dir);
  if (!options.ok()) return Fail(std::string(options.status().message()));
  auto world = geoloc::sim::GenerateWorld(*options);
  if (!world.ok()) return Fail(std::string(world.status().message()));
  const absl::Status s = geoloc::sim::RunFlight(*world, o);
  if (!s.ok()) return Fail(std::string(s.message()));
  std::printf("flight %s (%s) written in %.1f s\n", o.out_dir.c_str(), o.profile.c_str(), Seconds(t0));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Fail("missing command");
  std::multimap<std::string, std::string> flags;
  std::string error;
  if (!ParseArgs(argc, argv, &flags, &error)) return Fail(error);
  const std::string command = argv[1];
  if (command == "world") return RunWorld(flags);
  if (command == "flight") return RunFlightCommand(flags);
  return Fail("unknown command " + command);
}
