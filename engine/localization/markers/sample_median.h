// The median of a sample (the mean of the two middle values for an even count), used by the
// marker library's robust scale estimates. Empty input: NaN.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

namespace geoloc::markers_internal {

inline double SampleMedian(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  if (v.size() % 2 == 1) return v[mid];
  const double upper = v[mid];
  std::nth_element(v.begin(), v.begin() + mid - 1, v.end());
  return 0.5 * (upper + v[mid - 1]);
}

}  // namespace geoloc::markers_internal
