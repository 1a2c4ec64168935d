// Post-processing of rendered frames.
#include "tests/sim/appearance.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace geoloc::sim {

absl::Status AppearanceOptions::Validate() const {
  if (season < 0 || season > 1) return absl::InvalidArgumentError("season must be in [0, 1]");
  if (gain <= 0 || gamma <= 0) return absl::InvalidArgumentError("gain and gamma must be > 0");
  if (blur_sigma_px < 0 || noise_sigma < 0)
    return absl::InvalidArgumentError("blur and noise must be >= 0");
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return absl::InvalidArgumentError("jpeg_quality must be in [1, 100]");
  if (shadow_strength < 0 || shadow_strength >= 1)
    return absl::InvalidArgumentError("shadow_strength must be in [0, 1)");
  if (!(sun_elevation_deg > 0 && sun_elevation_deg <= 90))
    return absl::InvalidArgumentError("sun elevation must be in (0, 90] deg");
  for (double v : colour_matrix) {
    if (!std::isfinite(v) || std::abs(v) > 4)
      return absl::InvalidArgumentError("colour_matrix entries must be finite, |v| <= 4");
  }
  return absl::OkStatus();
}

AppearanceOptions AppearanceOptions::FlightDefaults() {
  AppearanceOptions a;
  a.season = 0.6;
  a.gain = 0.92;
  a.gamma = 1.1;
  a.blue_gain = 0.95;
  a.red_gain = 1.05;
  a.blur_sigma_px = 0.5;
  a.noise_sigma = 2.0;
  a.jpeg_quality = 88;
  return a;
}

AppearanceOptions AppearanceOptions::Strong() {
  AppearanceOptions a;
  a.season = 1.0;
  a.gain = 0.78;
  a.gamma = 1.3;
  // A sensor with broader, overlapping colour filters (desaturated, green-shifted).
  a.colour_matrix = {0.70, 0.25, 0.05,  //
                     0.10, 0.80, 0.10,  //
                     0.05, 0.30, 0.65};
  a.red_gain = 1.08;
  a.blue_gain = 0.9;
  a.blur_sigma_px = 0.8;
  a.noise_sigma = 4.0;
  a.jpeg_quality = 80;
  a.sun_azimuth_deg = 250;
  a.sun_elevation_deg = 28;
  a.shadow_strength = 0.55;
  return a;
}

void ApplyPostEffects(const AppearanceOptions& o, Rng& rng, cv::Mat* image) {
  const std::array<double, 9> identity = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  if (o.colour_matrix != identity) {
    cv::Matx33f m;
    for (int i = 0; i < 9; ++i) m.val[i] = static_cast<float>(o.colour_matrix[i]);
    cv::transform(*image, *image, m);  // saturating per channel
  }
  cv::Mat lut(1, 256, CV_8UC3);
  const double gains[3] = {o.blue_gain, o.green_gain, o.red_gain};
  for (int i = 0; i < 256; ++i) {
    for (int c = 0; c < 3; ++c) {
      const double v = 255.0 * std::pow(i / 255.0, o.gamma) * o.gain * gains[c];
      lut.at<cv::Vec3b>(0, i)[c] = cv::saturate_cast<uchar>(v);
    }
  }
  cv::LUT(*image, lut, *image);
  if (o.blur_sigma_px > 0) cv::GaussianBlur(*image, *image, cv::Size(0, 0), o.blur_sigma_px);
  if (o.noise_sigma > 0) {
    for (int r = 0; r < image->rows; ++r) {
      uchar* p = image->ptr<uchar>(r);
      for (int k = 0; k < image->cols * 3; ++k)
        p[k] = cv::saturate_cast<uchar>(p[k] + o.noise_sigma * rng.Normal());
    }
  }
}

}  // namespace geoloc::sim
