// Latency statistics of one session: per-keyframe milliseconds from SendKeyframe to the
// first KeyframePose for that seq, with median / p95 / max summaries for reports.
// Thread-compatible (the client guards it with its own mutex).
#pragma once

#include <cstdint>
#include <map>
#include <optional>

namespace geoloc {

class LatencyStats {
 public:
  // Records `latency_ms` for `seq`; a second value for the same seq is ignored (first wins).
  void Add(uint64_t seq, double latency_ms);

  size_t count() const { return by_seq_.size(); }
  // Latency of `seq`, or nullopt when none was recorded.
  std::optional<double> Get(uint64_t seq) const;
  const std::map<uint64_t, double>& by_seq() const { return by_seq_; }

  // Median (mean of the two middle values for an even count); 0 when empty.
  double Median() const;
  // Nearest-rank percentile, `p` in [0, 100] (p95 = value at rank ceil(0.95 n)); 0 when empty.
  double Percentile(double p) const;
  double Max() const;

 private:
  std::map<uint64_t, double> by_seq_;
};

}  // namespace geoloc
