// Flight-directory readers of the evaluators (tests/bench/flight_files.h).
#include "tests/bench/flight_files.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include <opencv2/core.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"

namespace geoloc::bench {

Rows ReadCsv(const std::string& path) {
  Rows rows;
  std::ifstream in(path);
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header) {
      header = false;
      continue;
    }
    rows.push_back(absl::StrSplit(line, ','));
  }
  return rows;
}

double D(const std::string& s) {
  double v = 0;
  (void)absl::SimpleAtod(s, &v);
  return v;
}

bool ReadCamera(const std::string& path, CameraModel* camera) {
  std::ifstream in(path);
  std::string line;
  std::map<std::string, std::string> kv;
  while (std::getline(in, line)) {
    const size_t colon = line.find(':');
    if (line.empty() || line[0] == '#' || colon == std::string::npos) continue;
    kv[line.substr(0, colon)] = line.substr(colon + 1);
  }
  camera->width = static_cast<int>(D(kv["width"]));
  camera->height = static_cast<int>(D(kv["height"]));
  camera->K = cv::Matx33d(D(kv["fx"]), 0, D(kv["cx"]), 0, D(kv["fy"]), D(kv["cy"]), 0, 0, 1);
  std::string dist = kv["distortion"];
  dist.erase(std::remove_if(dist.begin(), dist.end(), [](char c) { return c == '[' || c == ']'; }),
             dist.end());
  std::vector<double> coefficients;
  for (const std::string& v : std::vector<std::string>(absl::StrSplit(dist, ','))) {
    coefficients.push_back(D(v));
  }
  if (coefficients.size() == 5) camera->dist = cv::Mat(coefficients, true).reshape(1, 1);
  return camera->Validate().ok();
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5))];
}

}  // namespace geoloc::bench
