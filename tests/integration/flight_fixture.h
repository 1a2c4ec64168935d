// Test helper: writes a small flight directory in the format geoloc-client reads (README,
// "Flight directory"): textured JPEG frames, camera.yaml, vo.csv (TUM), gnss.csv, detections.csv.
// The scene is simple on purpose; accuracy tests use geoloc-sim flights instead.
#pragma once

#include <string>

#include <Eigen/Core>

#include "common/geo/geodetic.h"

namespace geoloc::testing {

struct FlightFixtureOptions {
  int frames = 12;
  int width_px = 320;
  int height_px = 240;
  bool with_gnss = true;
  bool with_detections = true;
  unsigned seed = 1;
};

// Origin of the fixture's ENU frame (WGS84, ellipsoidal height).
inline const GeodeticPoint kFixtureOrigin{47.3769, 8.5417, 450.0};
// True camera position of frame i (0-based) in ENU at kFixtureOrigin, metres.
Eigen::Vector3d FixturePositionInEnu(int i, int frames);

// Creates `dir` (and dir/frames); returns false on an I/O error.
bool WriteFlightFixture(const std::string& dir, const FlightFixtureOptions& options = {});

}  // namespace geoloc::testing
