// Test helper: writes a small flight directory in the format geoloc-client reads (README,
// "Flight directory"): textured JPEG frames, camera.yaml, vo.csv (TUM), gnss.csv, detections.csv.
// The scene is simple on purpose; accuracy tests use geoloc-sim flights instead.
#pragma once

#include <string>

namespace geoloc::testing {

struct FlightFixtureOptions {
  int frames = 12;
  int width_px = 320;
  int height_px = 240;
  bool with_gnss = true;
  bool with_detections = true;
  unsigned seed = 1;
};

// Creates `dir` (and dir/frames); returns false on an I/O error.
bool WriteFlightFixture(const std::string& dir, const FlightFixtureOptions& options = {});

}  // namespace geoloc::testing
