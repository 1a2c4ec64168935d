// geoloc-landmark-benchmark: recognition latency per 640x480 keyframe against N templates on
// one core (cv::setNumThreads(1)): AKAZE on the keyframe, the shortlist vote over all templates'
// descriptors, and verification (matching, USAC affine, edge correlation) of the shortlist;
// N = 1, 10, 100, 1000, 10,000 (issue 12: median <= 150 ms at 100, growth towards 10,000).
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/localization/landmarks/landmark_recognizer.h"

namespace geoloc {
namespace {

// An aerial-looking texture (smooth noise, roads, roofs), deterministic for a seed.
cv::Mat Texture(int width, int height, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat coarse(height / 32, width / 32, CV_8UC3), image;
  rng.fill(coarse, cv::RNG::UNIFORM, cv::Scalar::all(60), cv::Scalar::all(170));
  cv::resize(coarse, image, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  for (int i = 0; i < width * height / 4000; ++i) {
    cv::line(image, {rng.uniform(0, width), rng.uniform(0, height)},
             {rng.uniform(0, width), rng.uniform(0, height)}, cv::Scalar(70, 72, 75),
             rng.uniform(3, 9), cv::LINE_AA);
  }
  for (int i = 0; i < width * height / 1200; ++i) {
    cv::RotatedRect r({rng.uniform(0.f, float(width)), rng.uniform(0.f, float(height))},
                      {rng.uniform(8.f, 40.f), rng.uniform(8.f, 30.f)}, rng.uniform(0.f, 180.f));
    cv::Point2f p[4];
    r.points(p);
    std::vector<cv::Point> poly(p, p + 4);
    cv::fillConvexPoly(image, poly,
                       cv::Scalar(rng.uniform(30, 230), rng.uniform(30, 230), rng.uniform(30, 230)),
                       cv::LINE_AA);
  }
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);
  return image;
}

struct Fixture {
  std::vector<LandmarkTemplate> templates;
  LandmarkDescriptorIndex index;
  cv::Mat keyframe;
  LandmarkRecognizerOptions options;
};

// N templates of 200 x 200 px: the first is in view of the keyframe, the others elsewhere.
const Fixture& GetFixture(int n) {
  static std::map<int, Fixture>* cache = new std::map<int, Fixture>();
  auto it = cache->find(n);
  if (it != cache->end()) return it->second;
  static const cv::Mat world = Texture(4096, 4096, 7);
  // Beyond 1000 templates, from a second world of the same kind (no overlap with the keyframe).
  static cv::Mat other;
  if (n > 1000 && other.empty()) other = Texture(4096, 4096, 8);
  Fixture& f = (*cache)[n];
  // Keyframe: the world around (1000, 1000) rotated 30 deg at 0.8 scale.
  cv::Mat a = cv::getRotationMatrix2D({1000, 1000}, 30, 0.8);
  a.at<double>(0, 2) += 320 - 1000;
  a.at<double>(1, 2) += 240 - 1000;
  cv::warpAffine(world, f.keyframe, a, {640, 480}, cv::INTER_AREA);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> pos(0, 4096 - 201);
  for (int i = 0; i < n; ++i) {
    cv::Rect r(900, 900, 200, 200);
    const bool far = i >= 1000;
    if (far) {
      r = cv::Rect(pos(rng), pos(rng), 200, 200);
    } else if (i > 0) {
      do {
        r = cv::Rect(pos(rng), pos(rng), 200, 200);
      } while (std::abs(r.x - 900) < 600 && std::abs(r.y - 900) < 600);
    }
    LandmarkRecord record;
    record.id = i + 1;
    record.name = "t" + std::to_string(i);
    record.gcps = {{0, 0, -33.70, 24.40, 0}, {199, 0, -33.70, 24.402, 0},
                   {0, 199, -33.702, 24.40, 0}};
    auto t = MakeLandmarkTemplate(record, far ? other(r) : world(r), LocalFrame({-33.7, 24.4, 0}),
                                  f.options.features);
    if (t.ok()) f.templates.push_back(*std::move(t));
  }
  f.index = BuildDescriptorIndex(f.templates, f.options);
  return f;
}

void BM_KeyframeFeatures(benchmark::State& state) {
  const Fixture& f = GetFixture(1);
  for (auto _ : state) {
    auto q = MakeLandmarkQuery(f.keyframe, f.options);
    benchmark::DoNotOptimize(q);
  }
}
BENCHMARK(BM_KeyframeFeatures)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// One candidate verified (matching, USAC affine, warp + edge correlation): the true one and a
// wrong one (refused, usually at the inlier floor).
void BM_VerifyOne(benchmark::State& state) {
  const Fixture& f = GetFixture(10);
  auto q = MakeLandmarkQuery(f.keyframe, f.options);
  const LandmarkTemplate& t = f.templates[state.range(0)];
  for (auto _ : state) {
    auto m = RecognizeLandmark(*q, t, f.options);
    benchmark::DoNotOptimize(m);
  }
}
BENCHMARK(BM_VerifyOne)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// The shortlist vote alone: the keyframe's strongest features against all N templates'
// descriptors (popcount brute force below options.index_min_rows rows, a FLANN tree above), as
// RecognizeLandmarks runs it with an index built once.
void BM_Vote(benchmark::State& state) {
  const Fixture& f = GetFixture(static_cast<int>(state.range(0)));
  auto q = MakeLandmarkQuery(f.keyframe, f.options);
  LandmarkRecognizerOptions o = f.options;
  o.shortlist = 1;
  o.min_votes = 1 << 20;  // vote only: nobody reaches the verification
  for (auto _ : state) {
    auto m = RecognizeLandmarks(*q, f.templates, o, &f.index);
    benchmark::DoNotOptimize(m);
  }
  state.counters["descriptors"] = f.index.descriptors.rows;
}
BENCHMARK(BM_Vote)->Arg(10)->Arg(100)->Arg(1000)->Arg(10000)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// Whole recognition of one keyframe: features + vote + verification of the shortlist.
void BM_RecognizeKeyframe(benchmark::State& state) {
  const Fixture& f = GetFixture(static_cast<int>(state.range(0)));
  int recognized = 0;
  for (auto _ : state) {
    auto q = MakeLandmarkQuery(f.keyframe, f.options);
    auto matches = RecognizeLandmarks(*q, f.templates, f.options, &f.index);
    if (matches.ok() && !matches->empty() && matches->front().recognized() &&
        matches->front().landmark_id == 1) {
      ++recognized;
    }
  }
  state.counters["templates"] = static_cast<double>(f.templates.size());
  state.counters["recognized_fraction"] =
      static_cast<double>(recognized) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_RecognizeKeyframe)
    ->Arg(1)->Arg(10)->Arg(100)->Arg(1000)->Arg(10000)
    ->Unit(benchmark::kMillisecond)->MinTime(2.0)->Repetitions(3)->ReportAggregatesOnly(true);

}  // namespace
}  // namespace geoloc

int main(int argc, char** argv) {
  cv::setNumThreads(1);  // one core, as the goal states
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
