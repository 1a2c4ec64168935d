// geoloc-sim: generates a synthetic world (reference data + ground truth) and flights over it.
//   geoloc-sim world --seed N --out WDIR [--size-m 1500] [--gsd-m 0.25] [--origin LAT,LON[,H]]
//   geoloc-sim flight --world WDIR --profile P --out FDIR [--seed N] [--frames N] [--width W ...]
// `geoloc-sim COMMAND --help` lists every flag. Exit codes: 0 success, 1 failure, 2 usage error.
#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/cli.h"
#include "tests/sim/flight.h"
#include "tests/sim/trajectory.h"
#include "tests/sim/world_writer.h"

namespace {

using geoloc::sim::FlightOptions;
using geoloc::sim::WorldOptions;

constexpr char kProgram[] = "geoloc-sim";

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Flight flags override the profile's defaults, which are known only once --profile is parsed:
// each flag is parsed into its own value and copied onto the options afterwards, if given.
class Overrides {
 public:
  template <typename T>
  CLI::Option* Add(CLI::App* sub, const std::string& name, T* target, const std::string& help) {
    auto value = std::make_shared<T>(*target);
    CLI::Option* option = sub->add_option(name, *value, help)->default_val(*target);
    apply_.push_back([option, value, target] {
      if (option->count() > 0) *target = *value;
    });
    return option;
  }
  void Apply() const {
    for (const auto& f : apply_) f();
  }

 private:
  std::vector<std::function<void()>> apply_;
};

int RunWorld(const WorldOptions& options, const std::string& out,
             const geoloc::sim::WorldWriteOptions& write) {
  const auto t0 = std::chrono::steady_clock::now();
  auto world = geoloc::sim::GenerateWorld(options);
  if (!world.ok()) return geoloc::cli::Fail(std::cerr, kProgram, world.status());
  const absl::Status s = geoloc::sim::WriteWorld(*world, out, write);
  if (!s.ok()) return geoloc::cli::Fail(std::cerr, kProgram, s);
  std::printf("world %s: %zu buildings, %zu vehicles, %zu markers, %zu landmarks in %.1f s\n",
              out.c_str(), world->buildings.size(), world->vehicles.size(),
              world->markers.size(), world->landmarks.size(), Seconds(t0));
  return 0;
}

int RunFlightCommand(const FlightOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto options = geoloc::sim::ReadWorldOptions(o.world_dir);
  if (!options.ok()) return geoloc::cli::Fail(std::cerr, kProgram, options.status());
  auto world = geoloc::sim::GenerateWorld(*options);
  if (!world.ok()) return geoloc::cli::Fail(std::cerr, kProgram, world.status());
  const absl::Status s = geoloc::sim::RunFlight(*world, o);
  if (!s.ok()) return geoloc::cli::Fail(std::cerr, kProgram, s);
  std::printf("flight %s (%s) written in %.1f s\n", o.out_dir.c_str(), o.profile.c_str(),
              Seconds(t0));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Synthetic worlds (reference data + ground truth) and flights over them.",
               kProgram};
  app.require_subcommand(1);

  WorldOptions world;
  std::string world_out, origin, reference_sun;
  CLI::App* world_cmd = app.add_subcommand("world", "Generate a world directory");
  world_cmd->add_option("--seed", world.seed, "World seed")->required();
  world_cmd->add_option("--out", world_out, "Output directory WDIR")->required();
  world_cmd->add_option("--size-m", world.size_m, "Side of the square world, metres")
      ->capture_default_str();
  world_cmd->add_option("--gsd-m", world.gsd_m, "Orthophoto ground sample distance, metres")
      ->capture_default_str();
  world_cmd->add_option("--origin", origin,
                        "WGS84 origin LAT,LON[,H] (H: ellipsoidal height of the ground, metres)");
  world_cmd->add_option("--relief-m", world.relief_m, "Terrain amplitude, metres (0 = flat)")
      ->capture_default_str();
  world_cmd->add_option("--streetview-spacing-m", world.streetview_spacing_m,
                        "Street-view image spacing, metres (0 = none)")
      ->capture_default_str();
  world_cmd->add_option("--reference-sun", reference_sun,
                        "Reference-time sunlight AZIMUTH_DEG,ELEVATION_DEG,SHADOW_STRENGTH "
                        "(cast shadows in the ortho; default none)");
  world_cmd->add_option("--reference-removed", world.reference_vehicles_removed,
                        "Fraction of parked cars absent at reference time")
      ->capture_default_str();
  geoloc::sim::WorldWriteOptions world_write;
  world_cmd->add_option("--threads", world_write.threads,
                        "Street views rendered in parallel (0 = all cores; same bytes for any count)")
      ->capture_default_str()
      ->check(CLI::Range(0, 256));

  FlightOptions flight;
  Overrides overrides;
  bool no_images = false, no_appearance_gap = false;
  std::string appearance_gap = "default";
  std::vector<std::string> denied;
  CLI::App* flight_cmd = app.add_subcommand("flight", "Fly a profile over a world directory");
  flight_cmd->add_option("--world", flight.world_dir, "World directory WDIR")->required();
  flight_cmd->add_option("--profile", flight.profile, "survey|street|markers|transit|long")
      ->required();
  flight_cmd->add_option("--out", flight.out_dir, "Output directory FDIR")->required();
  // Defaults of a plain FlightOptions; the profile may change some (see ApplyProfileDefaults).
  overrides.Add(flight_cmd, "--seed", &flight.seed, "Flight seed");
  overrides.Add(flight_cmd, "--frames", &flight.max_frames, "Keyframes (0 = the whole profile)");
  overrides.Add(flight_cmd, "--width", &flight.width, "Image width, pixels");
  overrides.Add(flight_cmd, "--height", &flight.height, "Image height, pixels");
  flight_cmd->add_flag("--no-images", no_images, "No frames/ (fast, for statistics)");
  overrides.Add(flight_cmd, "--supersample", &flight.supersample, "Renderer supersampling");
  overrides.Add(flight_cmd, "--gnss", &flight.gnss.mode, "GNSS mode nominal|faulty|off");
  overrides.Add(flight_cmd, "--gnss-fault-m", &flight.gnss.fault_max_m,
                "Faulty GNSS: offset bound per horizontal axis, metres");
  flight_cmd->add_option("--gnss-denied", denied,
                         "Frames FIRST:LAST (0-based) without GNSS; repeatable");
  overrides.Add(flight_cmd, "--gnss-dropout", &flight.gnss.dropout_probability,
                "Probability of a missing fix");
  overrides.Add(flight_cmd, "--scale-drift-pct", &flight.vo.scale_drift_pct_per_100m,
                "VO scale drift, percent per 100 m");
  overrides.Add(flight_cmd, "--vo-resets-per-km", &flight.vo.resets_per_km,
                "Expected VO tracking resets per km");
  overrides.Add(flight_cmd, "--season", &flight.appearance.season,
                "Vegetation season, 0 summer .. 1 autumn");
  overrides.Add(flight_cmd, "--jpeg-quality", &flight.appearance.jpeg_quality, "JPEG quality");
  flight_cmd->add_flag("--no-appearance-gap", no_appearance_gap,
                       "Keyframes look like the reference (no season / light / camera gap)");
  flight_cmd
      ->add_option("--appearance-gap", appearance_gap,
                   "none (= --no-appearance-gap) | default (autumn, darker, warmer) | strong "
                   "(late autumn, another sensor's colours, evening shadows, underexposed)")
      ->check(CLI::IsMember({"none", "default", "strong"}));
  overrides.Add(flight_cmd, "--map-points", &flight.map_points_per_frame,
                "VO map points per keyframe");

  geoloc::cli::AddVersionFlags(app);
  if (std::optional<int> code = geoloc::cli::Parse(
          app, std::vector<std::string>(argv + 1, argv + argc), std::cout, std::cerr)) {
    return *code;
  }

  if (world_cmd->parsed()) {
    if (!origin.empty()) {
      std::vector<std::string> parts = absl::StrSplit(origin, ',');
      if (parts.size() < 2 || parts.size() > 3 ||
          !absl::SimpleAtod(parts[0], &world.origin.latitude_deg) ||
          !absl::SimpleAtod(parts[1], &world.origin.longitude_deg) ||
          (parts.size() > 2 && !absl::SimpleAtod(parts[2], &world.origin.height_m))) {
        return geoloc::cli::UsageError(std::cerr, kProgram,
                                       "--origin wants LAT,LON[,HEIGHT], got '" + origin + "'");
      }
    }
    if (!reference_sun.empty()) {
      std::vector<std::string> parts = absl::StrSplit(reference_sun, ',');
      if (parts.size() != 3 || !absl::SimpleAtod(parts[0], &world.reference_sun_azimuth_deg) ||
          !absl::SimpleAtod(parts[1], &world.reference_sun_elevation_deg) ||
          !absl::SimpleAtod(parts[2], &world.reference_shadow_strength)) {
        return geoloc::cli::UsageError(
            std::cerr, kProgram,
            "--reference-sun wants AZIMUTH_DEG,ELEVATION_DEG,STRENGTH, got '" + reference_sun + "'");
      }
    }
    if (absl::Status s = world.Validate(); !s.ok()) {
      return geoloc::cli::UsageError(std::cerr, kProgram, s.message());
    }
    return RunWorld(world, world_out, world_write);
  }

  geoloc::sim::ApplyProfileDefaults(&flight);
  if (no_appearance_gap || appearance_gap == "none") {
    flight.appearance = geoloc::sim::AppearanceOptions();
  } else if (appearance_gap == "strong") {
    flight.appearance = geoloc::sim::AppearanceOptions::Strong();
  }
  overrides.Apply();
  flight.render = !no_images;
  if (!denied.empty()) flight.gnss.denied.clear();
  for (const std::string& range : denied) {
    std::vector<std::string> p = absl::StrSplit(range, ':');
    int a = 0, b = 0;
    if (p.size() != 2 || !absl::SimpleAtoi(p[0], &a) || !absl::SimpleAtoi(p[1], &b)) {
      return geoloc::cli::UsageError(std::cerr, kProgram,
                                     "--gnss-denied wants FIRST:LAST (0-based frames), got '" +
                                         range + "'");
    }
    flight.gnss.denied.emplace_back(a, b);
  }
  if (absl::Status s = flight.Validate(); !s.ok()) {
    return geoloc::cli::UsageError(std::cerr, kProgram, s.message());
  }
  return RunFlightCommand(flight);
}
