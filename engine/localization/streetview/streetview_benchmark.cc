// Street-view recognition latency per 640 x 480 keyframe (issue 11 goal: median <= 300 ms with
// a prior, one core): a street of N synthetic facades 40 m apart, the keyframe taken 12 m above
// one of them pitched 45 deg down; with a 90 m prior (about 5 street views searched) and
// without (global). Counters: the stages' mean milliseconds. Run with --benchmark_repetitions
// and taskset -c 0 for a one-core figure.
#include <benchmark/benchmark.h>

#include <memory>
#include <vector>

#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc::streetview {
namespace {

std::unique_ptr<PlaceRecognizer> MakeStreet(int n, const PlaceRecognizerOptions& options) {
  std::vector<StreetViewEntry> entries;
  VirtualViewOptions db_views;
  db_views.tilts_deg = {0};  // as geoloc-map import-streetview stores them
  db_views.max_features_per_view = 3000;
  for (int i = 0; i < n; ++i) {
    StreetViewEntry e;
    e.id = i + 1;
    e.position_enu = cv::Point2d(40.0 * i, 0);
    e.features = *ExtractViewFeatures(testing::Facade(i), testing::TestK(), db_views);
    entries.push_back(std::move(e));
  }
  return *PlaceRecognizer::Create(std::move(entries), options);
}

void Run(benchmark::State& state, bool with_prior, int usac, bool light = false) {
  const int n = static_cast<int>(state.range(0));
  PlaceRecognizerOptions options;
  options.usac_method = usac;
  if (light) {  // fewer features, views no larger than the frame, 3 candidates
    options.query_views.max_features_per_view = 600;
    options.query_views.max_area_ratio = 1.0;
    options.candidates = 3;
  }
  auto recognizer = MakeStreet(n, options);
  const int target = n / 2;
  const cv::Mat query = testing::QueryImage(testing::Facade(target),
                                            testing::AirGroundHomography(20, 12, 45), 3);
  std::optional<PlacePrior> prior;
  if (with_prior) prior = PlacePrior{{40.0 * target + 5, 0}, 90};
  double extract = 0, search = 0, verify = 0;
  int found = 0, iterations = 0;
  for (auto _ : state) {
    auto r = recognizer->Recognize(query, testing::TestK(), prior);
    if (!r.ok()) {
      state.SkipWithError(std::string(r.status().message()).c_str());
      break;
    }
    extract += r->extract_ms;
    search += r->search_ms;
    verify += r->verify_ms;
    found += r->found && r->best()->id == target + 1;
    ++iterations;
  }
  if (iterations > 0) {
    state.counters["extract_ms"] = extract / iterations;
    state.counters["search_ms"] = search / iterations;
    state.counters["verify_ms"] = verify / iterations;
    state.counters["correct"] = static_cast<double>(found) / iterations;
  }
}

void BM_RecognizeWithPrior(benchmark::State& state) { Run(state, true, cv::USAC_MAGSAC); }
void BM_RecognizeGlobal(benchmark::State& state) { Run(state, false, cv::USAC_MAGSAC); }
void BM_RecognizeWithPriorUsacDefault(benchmark::State& state) {
  Run(state, true, cv::USAC_DEFAULT);
}
void BM_RecognizeWithPriorLight(benchmark::State& state) {
  Run(state, true, cv::USAC_MAGSAC, true);
}
BENCHMARK(BM_RecognizeWithPriorLight)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_RecognizeWithPrior)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_RecognizeWithPriorUsacDefault)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_RecognizeGlobal)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace geoloc::streetview

BENCHMARK_MAIN();
