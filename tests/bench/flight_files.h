// Readers shared by the simulator-flight evaluators (geoloc-ortho-eval, geoloc-landmark-eval):
// a flight directory's CSV files and camera.yaml as geoloc-sim writes them.
#pragma once

#include <string>
#include <vector>

#include "common/image/camera_model.h"

namespace geoloc::bench {

using Rows = std::vector<std::vector<std::string>>;

// Rows of a CSV file without its header line; empty and '#' lines skipped. Missing file: none.
Rows ReadCsv(const std::string& path);
// The number in `s`, 0 when it is not one.
double D(const std::string& s);
// camera.yaml (width, height, fx, fy, cx, cy, distortion [k1, k2, p1, p2, k3]) into `camera`;
// false when the result does not validate.
bool ReadCamera(const std::string& path, CameraModel* camera);
// The p-quantile (0..1, nearest rank) of v; NaN when empty.
double Percentile(std::vector<double> v, double p);

}  // namespace geoloc::bench
