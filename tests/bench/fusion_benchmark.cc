// Per-keyframe cost of the session fusion engine at 5,000 keyframes in the session (issue 5:
// p95 <= 5 ms on one core), and the cost of one full optimization at that size.
//   build/bin/geoloc-bench-fusion [--benchmark_filter=...]
// Counters: p50_ms / p95_ms / p99_ms / max_ms over 1,000 AddKeyframe calls (fixes on ~30% of
// keyframes delivered 2 keyframes late; Optimize() outside the timing whenever NeedsOptimize(),
// as the server's pool does; a due snapshot nobody solved would be solved inside AddKeyframe).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "tests/testing/fusion_evaluation.h"
#include "engine/fusion/session_fusion.h"
#include "tests/testing/synthetic_flight.h"

namespace geoloc {
namespace {

using fusion_testing::Percentile;

constexpr int kWarmKeyframes = 5000;
constexpr int kTimedKeyframes = 1000;

const fusion_testing::SyntheticFlight& LongFlight() {
  static const fusion_testing::SyntheticFlight flight = [] {
    fusion_testing::StreetFlightOptions o;
    o.length_m = (kWarmKeyframes + kTimedKeyframes + 10) * o.speed_mps * o.keyframe_interval_s;
    return fusion_testing::MakeStreetFlight(o);
  }();
  return flight;
}

// Feeds keyframes [from, to) with their fixes; Optimize() (untimed) every `optimize_every`
// keyframes, or whenever NeedsOptimize() for 0.
void Feed(SessionFusion* fusion, const fusion_testing::SyntheticFlight& flight, int from, int to,
          size_t* next_fix, int optimize_every, std::vector<double>* add_ms) {
  for (int k = from; k < to; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(fusion->AddKeyframe(flight.keyframes[k]));
    while (*next_fix < flight.fixes.size() && flight.fixes[*next_fix].deliver_after <= k) {
      (void)fusion->AddFix(flight.fixes[(*next_fix)++].fix);
    }
    if (add_ms != nullptr) {
      add_ms->push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    if (optimize_every > 0 ? (k + 1) % optimize_every == 0 : fusion->NeedsOptimize()) {
      fusion->Optimize();
    }
  }
}

void BM_AddKeyframeAt5000(benchmark::State& state, FusionMethod method) {
  const fusion_testing::SyntheticFlight& flight = LongFlight();
  for (auto _ : state) {
    FusionOptions options;
    options.method = method;
    SessionFusion fusion(options);
    size_t next_fix = 0;
    Feed(&fusion, flight, 0, kWarmKeyframes, &next_fix, 0, nullptr);
    std::vector<double> ms;
    Feed(&fusion, flight, kWarmKeyframes, kWarmKeyframes + kTimedKeyframes, &next_fix, 0, &ms);
    state.counters["p50_ms"] = Percentile(ms, 50);
    state.counters["p95_ms"] = Percentile(ms, 95);
    state.counters["p99_ms"] = Percentile(ms, 99);
    state.counters["max_ms"] = Percentile(ms, 100);
    state.counters["keyframes"] = fusion.size();
  }
}
BENCHMARK_CAPTURE(BM_AddKeyframeAt5000, pose_graph, FusionMethod::kPoseGraph)
    ->Iterations(1)
    ->Unit(benchmark::kSecond);
BENCHMARK_CAPTURE(BM_AddKeyframeAt5000, paper, FusionMethod::kPaperScale)
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

void BM_FullOptimizeAt5000(benchmark::State& state) {
  const fusion_testing::SyntheticFlight& flight = LongFlight();
  FusionOptions options;
  options.full_max_keyframes = static_cast<int>(state.range(0));
  SessionFusion fusion(options);
  size_t next_fix = 0;
  Feed(&fusion, flight, 0, kWarmKeyframes, &next_fix, 100, nullptr);
  fusion.Optimize();
  int k = kWarmKeyframes;
  for (auto _ : state) {
    state.PauseTiming();
    Feed(&fusion, flight, k, k + 10, &next_fix, 1 << 30, nullptr);  // new fixes pending
    k += 10;
    state.ResumeTiming();
    benchmark::DoNotOptimize(fusion.Optimize());
  }
}
BENCHMARK(BM_FullOptimizeAt5000)->Arg(4000)->Arg(0)->Iterations(5)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geoloc

BENCHMARK_MAIN();
