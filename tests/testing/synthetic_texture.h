// A deterministic aerial-looking test texture (smooth terrain noise, roads, roof rectangles,
// tree blobs) for tests and benchmarks of features, registration and import; header-only so
// any test target can use it without a library. Not for production code.
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace geoloc::testing {

// BGR CV_8UC3 image of `width` x `height`; the same seed gives the same image. `scale` is the
// size of the structures in pixels at which roofs are ~scale..4*scale wide.
inline cv::Mat SyntheticAerialTexture(int width, int height, uint64_t seed, double scale = 12) {
  cv::RNG rng(seed);
  cv::Mat image(height, width, CV_8UC3);
  // Multi-octave smooth noise for the ground.
  cv::Mat ground(height, width, CV_32FC3, cv::Scalar(0, 0, 0));
  for (int octave = 0; octave < 4; ++octave) {
    const int cells = 4 << octave;
    cv::Mat coarse(cells, cells, CV_32FC3);
    rng.fill(coarse, cv::RNG::UNIFORM, cv::Scalar::all(-1), cv::Scalar::all(1));
    cv::Mat up;
    cv::resize(coarse, up, image.size(), 0, 0, cv::INTER_CUBIC);
    ground += up * (40.0 / (1 << octave));
  }
  ground += cv::Scalar(95, 120, 110);
  ground.convertTo(image, CV_8UC3);
  const double area = static_cast<double>(width) * height;
  // Roads: long lines of asphalt grey with a centre marking.
  const int roads = std::max(2, static_cast<int>(area / (scale * scale * 400)));
  for (int i = 0; i < roads; ++i) {
    cv::Point a(rng.uniform(0, width), rng.uniform(0, height));
    cv::Point b(rng.uniform(0, width), rng.uniform(0, height));
    const int w = std::max(2, static_cast<int>(scale * rng.uniform(0.4, 0.9)));
    cv::line(image, a, b, cv::Scalar(70, 72, 75), w, cv::LINE_AA);
    cv::line(image, a, b, cv::Scalar(220, 220, 220), std::max(1, w / 8), cv::LINE_AA);
  }
  // Roofs: rotated rectangles of varied colour with a ridge line.
  const int roofs = static_cast<int>(area / (scale * scale * 12));
  for (int i = 0; i < roofs; ++i) {
    const cv::Point2f centre(rng.uniform(0.f, float(width)), rng.uniform(0.f, float(height)));
    const cv::Size2f size(static_cast<float>(scale * rng.uniform(1.0, 4.0)),
                          static_cast<float>(scale * rng.uniform(1.0, 3.0)));
    cv::RotatedRect rect(centre, size, rng.uniform(0.f, 180.f));
    cv::Point2f p[4];
    rect.points(p);
    std::vector<cv::Point> poly(p, p + 4);
    const cv::Scalar colour(rng.uniform(30, 230), rng.uniform(30, 230), rng.uniform(30, 230));
    cv::fillConvexPoly(image, poly, colour, cv::LINE_AA);
    cv::line(image, (poly[0] + poly[1]) / 2, (poly[2] + poly[3]) / 2, colour * 0.6, 1, cv::LINE_AA);
  }
  // Trees: dark green blobs.
  const int trees = static_cast<int>(area / (scale * scale * 20));
  for (int i = 0; i < trees; ++i) {
    cv::circle(image, cv::Point(rng.uniform(0, width), rng.uniform(0, height)),
               std::max(1, static_cast<int>(scale * rng.uniform(0.3, 0.8))),
               cv::Scalar(rng.uniform(20, 50), rng.uniform(70, 110), rng.uniform(30, 60)), -1,
               cv::LINE_AA);
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);
  return image;
}

}  // namespace geoloc::testing
