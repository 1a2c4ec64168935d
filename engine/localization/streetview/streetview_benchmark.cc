// Street-view recognition latency per 640 x 480 keyframe (issue 11 goal: median <= 300 ms with
// a prior, one core): a street of N synthetic facades 40 m apart, the keyframe taken 12 m above
// one of them pitched 45 deg down; with a 90 m prior (about 5 street views searched) and
// without (global). Counters: the stages' mean milliseconds. Run with taskset -c 0 for a
// one-core figure; median_ms / cpu_median_ms: the median wall / process CPU time over the
// iterations (the first excluded: it builds the prior cell's index).
//   BM_RecognizeWithPrior/30      default options, the camera attitude known (two views)
//   BM_RecognizeWithPriorNoAttitude/30   the three views of seed 000 (no attitude)
//   BM_RecognizeWithPriorAllCandidates/30  early exit off: all c candidates verified
//   BM_RecognizeWithPriorSeedViews/30  warped views up to 1.5x the frame, 64 FLANN checks
//   BM_RecognizeGlobal/N          no prior, N facades (the no-prior curve)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <map>
#include <memory>
#include <vector>

#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc::streetview {
namespace {

double ProcessCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Database features of facade i, computed once per process.
const ViewFeatures& FacadeFeatures(int i) {
  static auto* cache = new std::map<int, ViewFeatures>;
  auto it = cache->find(i);
  if (it != cache->end()) return it->second;
  VirtualViewOptions db_views;
  db_views.tilts_deg = {0};  // as geoloc-map import-streetview stores them
  db_views.max_features_per_view = 3000;
  return (*cache)[i] = *ExtractViewFeatures(testing::Facade(i), testing::TestK(), db_views);
}

std::unique_ptr<PlaceRecognizer> MakeStreet(int n, const PlaceRecognizerOptions& options) {
  std::vector<StreetViewEntry> entries;
  for (int i = 0; i < n; ++i) {
    StreetViewEntry e;
    e.id = i + 1;
    e.position_enu = cv::Point2d(40.0 * i, 0);
    e.features = FacadeFeatures(i);
    entries.push_back(std::move(e));
  }
  return *PlaceRecognizer::Create(std::move(entries), options);
}

// The keyframe camera: looking north, pitched 45 deg down (camera axes OpenCV in ENU).
cv::Matx33d PitchedDownNorth(double pitch_deg) {
  const double a = pitch_deg * M_PI / 180.0;
  const cv::Vec3d x(1, 0, 0), z(0, std::cos(a), -std::sin(a));
  const cv::Vec3d y = z.cross(x);
  return {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
}

void Run(benchmark::State& state, bool with_prior, const PlaceRecognizerOptions& options,
         bool attitude) {
  const int n = static_cast<int>(state.range(0));
  auto recognizer = MakeStreet(n, options);
  const int target = n / 2;
  const cv::Mat query = testing::QueryImage(testing::Facade(target),
                                            testing::AirGroundHomography(20, 12, 45), 3);
  std::optional<PlacePrior> prior;
  if (with_prior) prior = PlacePrior{{40.0 * target + 5, 0}, 90};
  std::optional<cv::Matx33d> enu_from_cam;
  if (attitude) enu_from_cam = PitchedDownNorth(45);
  double extract = 0, index = 0, search = 0, match = 0, verify = 0, verified = 0, views = 0;
  int found = 0, iterations = 0;
  std::vector<double> total_ms, cpu_ms;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = ProcessCpuMs();
    auto r = recognizer->Recognize(query, testing::TestK(), prior, 0, enu_from_cam);
    total_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu_ms.push_back(ProcessCpuMs() - c0);
    if (!r.ok()) {
      state.SkipWithError(std::string(r.status().message()).c_str());
      break;
    }
    if (iterations == 0 && std::getenv("GEOLOC_BENCH_VERBOSE") != nullptr) {
      for (const PlaceCandidate& c : r->candidates) {
        std::fprintf(stderr, "  candidate %lld votes %d view %d matches %d inliers %d %s\n",
                     static_cast<long long>(c.id), c.votes, c.peak_view, c.matches, c.inliers,
                     c.model.c_str());
      }
    }
    extract += r->extract_ms;
    index += r->index_ms;
    search += r->search_ms;
    match += r->match_ms;
    verify += r->verify_ms;
    verified += r->verified;
    views += r->query_views;
    found += r->found && r->best()->id == target + 1;
    ++iterations;
  }
  if (iterations > 0) {
    const size_t skip = total_ms.size() > 1 ? 1 : 0;
    state.counters["median_ms"] = Median({total_ms.begin() + skip, total_ms.end()});
    state.counters["cpu_median_ms"] = Median({cpu_ms.begin() + skip, cpu_ms.end()});
    state.counters["first_ms"] = total_ms.front();
    state.counters["views"] = views / iterations;
    state.counters["extract_ms"] = extract / iterations;
    state.counters["index_ms"] = index / iterations;
    state.counters["search_ms"] = search / iterations;
    state.counters["match_ms"] = match / iterations;
    state.counters["verify_ms"] = verify / iterations;
    state.counters["verified"] = verified / iterations;
    state.counters["correct"] = static_cast<double>(found) / iterations;
  }
}

void BM_RecognizeWithPrior(benchmark::State& state) {
  Run(state, true, PlaceRecognizerOptions(), true);
}
void BM_RecognizeWithPriorNoAttitude(benchmark::State& state) {
  Run(state, true, PlaceRecognizerOptions(), false);
}
void BM_RecognizeWithPriorAllCandidates(benchmark::State& state) {
  PlaceRecognizerOptions o;
  o.early_exit = false;
  Run(state, true, o, true);
}
void BM_RecognizeWithPriorSeedViews(benchmark::State& state) {  // the previous defaults
  PlaceRecognizerOptions o;
  o.query_views.max_area_ratio = 1.5;
  o.flann_checks = 64;
  Run(state, true, o, true);
}
void BM_RecognizeGlobal(benchmark::State& state) {
  Run(state, false, PlaceRecognizerOptions(), true);
}
BENCHMARK(BM_RecognizeWithPrior)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(11);
BENCHMARK(BM_RecognizeWithPriorNoAttitude)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(11);
BENCHMARK(BM_RecognizeWithPriorAllCandidates)
    ->Arg(30)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(11);
BENCHMARK(BM_RecognizeWithPriorSeedViews)->Arg(30)->Unit(benchmark::kMillisecond)->Iterations(11);
BENCHMARK(BM_RecognizeGlobal)
    ->Arg(10)
    ->Arg(30)
    ->Arg(100)
    ->Arg(300)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(6);

}  // namespace
}  // namespace geoloc::streetview

BENCHMARK_MAIN();
