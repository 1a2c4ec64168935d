// Appearance-gap knobs between the reference data (orthophoto, street view) and flight frames:
// season of the vegetation (ground texture), illumination gain / gamma / colour cast, optical
// blur, sensor noise and JPEG quality (image post-processing, seeded and deterministic).
#pragma once

#include <array>
#include <string>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "tests/sim/random.h"

namespace geoloc::sim {

struct AppearanceOptions {
  double season = 0;          // 0 summer .. 1 autumn (parks, trees, grass)
  double gain = 1.0;          // brightness multiplier
  double gamma = 1.0;         // out = 255 * (in / 255) ^ gamma
  double blue_gain = 1.0, green_gain = 1.0, red_gain = 1.0;  // colour cast
  double blur_sigma_px = 0;   // Gaussian optical blur
  double noise_sigma = 0;     // additive Gaussian sensor noise (8-bit levels)
  int jpeg_quality = 90;
  // Another sensor's colour response: out_bgr = colour_matrix (row-major 3x3, BGR) * in_bgr,
  // applied before gain and gamma. Identity = the reference camera's response.
  std::array<double, 9> colour_matrix = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  // Flight-time sunlight (cast shadows on the ground); shadow_strength 0 = none.
  double sun_azimuth_deg = 180, sun_elevation_deg = 45, shadow_strength = 0;

  absl::Status Validate() const;
  // The flight-time defaults: autumn, darker, warmer, slight blur and noise.
  static AppearanceOptions FlightDefaults();
  // The strongest gap the simulator models: late autumn, another sensor's colour response,
  // evening light from the west with long shadows (the reference world may be lit from
  // elsewhere, see WorldOptions::reference_sun), underexposed, blur, noise, JPEG 80.
  static AppearanceOptions Strong();
};

// Applies gain, gamma, colour cast, blur and noise to an 8-bit BGR image in place.
void ApplyPostEffects(const AppearanceOptions& options, Rng& rng, cv::Mat* image);

}  // namespace geoloc::sim
