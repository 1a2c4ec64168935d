// One simulated flight over a World, written as the client's flight directory (camera.yaml,
// frames/, vo.csv, gnss.csv, attitude.csv, camera_mount.csv, detections.csv, map_points.csv) plus
// ground truth (groundtruth.csv, objects_truth.csv, objects_truth_tracks.csv) and flight.json.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "tests/sim/appearance.h"
#include "tests/sim/detection_sim.h"
#include "tests/sim/gnss_sim.h"
#include "tests/sim/vo_sim.h"
#include "tests/sim/world.h"

namespace geoloc::sim {

struct FlightOptions {
  std::string profile = "survey";
  std::string world_dir;     // recorded in flight.json
  std::string out_dir;
  uint64_t seed = 1;
  int max_frames = 0;        // 0 = the whole profile
  int width = 640, height = 480;
  bool render = true;        // false: no frames/ (fast, for statistics)
  int supersample = 2;
  int map_points_per_frame = 80;
  double map_point_sigma_px = 0.7;
  double attitude_sigma_deg = 0.5;
  AppearanceOptions appearance = AppearanceOptions::FlightDefaults();
  VoOptions vo;
  GnssOptions gnss;
  DetectionOptions detections;
  absl::Status Validate() const;
};

// Profile-specific defaults (VO resets, GNSS mode and denied stretches) for `options->profile`.
void ApplyProfileDefaults(FlightOptions* options);

// Simulates and writes the flight; INVALID_ARGUMENT on bad options, INTERNAL on I/O errors.
absl::Status RunFlight(const World& world, const FlightOptions& options);

}  // namespace geoloc::sim
