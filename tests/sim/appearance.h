// Appearance-gap knobs between the reference data (orthophoto, street view) and flight frames:
// season of the vegetation (ground texture), illumination gain / gamma / colour cast, optical
// blur, sensor noise and JPEG quality (image post-processing, seeded and deterministic).
#pragma once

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

  absl::Status Validate() const;
  // The flight-time defaults: autumn, darker, warmer, slight blur and noise.
  static AppearanceOptions FlightDefaults();
};

// Applies gain, gamma, colour cast, blur and noise to an 8-bit BGR image in place.
void ApplyPostEffects(const AppearanceOptions& options, Rng& rng, cv::Mat* image);

}  // namespace geoloc::sim
