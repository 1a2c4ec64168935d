// Median / nearest-rank percentile / max over recorded per-seq latencies.
#include "client/latency_stats.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace geoloc {
namespace {

std::vector<double> Sorted(const std::map<uint64_t, double>& by_seq) {
  std::vector<double> v;
  v.reserve(by_seq.size());
  for (const auto& [seq, ms] : by_seq) v.push_back(ms);
  std::sort(v.begin(), v.end());
  return v;
}

}  // namespace

void LatencyStats::Add(uint64_t seq, double latency_ms) { by_seq_.emplace(seq, latency_ms); }

std::optional<double> LatencyStats::Get(uint64_t seq) const {
  const auto it = by_seq_.find(seq);
  if (it == by_seq_.end()) return std::nullopt;
  return it->second;
}

double LatencyStats::Median() const {
  const std::vector<double> v = Sorted(by_seq_);
  if (v.empty()) return 0;
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double LatencyStats::Percentile(double p) const {
  const std::vector<double> v = Sorted(by_seq_);
  if (v.empty()) return 0;
  p = std::clamp(p, 0.0, 100.0);
  const double rank = std::ceil(p / 100.0 * static_cast<double>(v.size()));
  const size_t index = rank < 1 ? 0 : static_cast<size_t>(rank) - 1;
  return v[std::min(index, v.size() - 1)];
}

double LatencyStats::Max() const {
  double m = 0;
  for (const auto& [seq, ms] : by_seq_) m = std::max(m, ms);
  return m;
}

}  // namespace geoloc
