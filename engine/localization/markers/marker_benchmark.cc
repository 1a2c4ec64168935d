// Marker engine latency (issue 13 goal: detection + PnP <= 10 ms per 640x480 keyframe on one
// core): MarkerDetector::Detect, with the default and a two-pass candidate search, (aruco detection, sub-pixel + edge refinement, IPPE-square PnP +
// LM, covariance) on rendered keyframes with 0, 1, 2 and 6 markers 1.5-4 m away, and the
// multiple line convergence of 50 rays.
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "engine/localization/markers/line_convergence.h"
#include "engine/localization/markers/marker_detector.h"
#include "engine/localization/markers/marker_scene_test_util.h"

namespace geoloc {
namespace {

cv::Mat Keyframe(int markers, const CameraModel& camera) {
  auto dictionary = MarkerDictionaryByName("DICT_4X4_50");
  std::vector<testing::SyntheticMarker> scene;
  for (int i = 0; i < markers; ++i) {
    testing::SyntheticMarker m;
    m.id = i;
    m.world_from_marker.translation = Eigen::Vector3d(-0.9 + 0.6 * (i % 4), 1.5 + 0.9 * (i / 4), 0);
    m.world_from_marker.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4 * i, Eigen::Vector3d::UnitZ()));
    scene.push_back(m);
  }
  // Camera 1.4 m up, looking north, pitched 40 degrees down.
  const double pitch = 40 * M_PI / 180;
  Eigen::Matrix3d world_from_cam;
  const Eigen::Vector3d forward(0, std::cos(pitch), -std::sin(pitch));
  const Eigen::Vector3d right(1, 0, 0);
  world_from_cam << right, forward.cross(right), forward;
  const Rigid3d cam_from_world =
      Rigid3d(Eigen::Quaterniond(world_from_cam), Eigen::Vector3d(0, 0, 1.4)).Inverse();
  return testing::RenderMarkers(testing::MakeTexturedBackground({640, 480}, 5), camera,
                                cam_from_world, scene, *dictionary, {});
}

void BM_DetectAndPose(benchmark::State& state) {
  cv::setNumThreads(1);  // one core, as the issue asks
  const CameraModel camera = testing::SyntheticCamera640();
  const cv::Mat image = Keyframe(static_cast<int>(state.range(0)), camera);
  MarkerDetectorOptions options;
  options.default_size_m = 0.2;
  // Mode 0: defaults (3 threshold passes: windows 3, 13, 23); 1: two passes (7, 23).
  if (state.range(1) == 1) {
    options.threshold_window_min_px = 7;
    options.threshold_window_step_px = 16;
  }
  auto detector = MarkerDetector::Create(options);
  if (!detector.ok()) {
    state.SkipWithError("detector");
    return;
  }
  size_t found = 0;
  for (auto _ : state) {
    auto detections = detector->Detect(image, camera);
    if (!detections.ok()) {
      state.SkipWithError("detect failed");
      return;
    }
    found = detections->size();
    benchmark::DoNotOptimize(detections);
  }
  state.counters["markers_found"] = static_cast<double>(found);
}
BENCHMARK(BM_DetectAndPose)
    ->ArgsProduct({{0, 1, 2, 6}, {0, 1}})
    ->ArgNames({"markers", "mode"})
    ->Unit(benchmark::kMillisecond);

void BM_LineConvergence(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 1);
  std::vector<Ray> rays;
  for (int i = 0; i < 50; ++i) {
    Ray r;
    r.origin = Eigen::Vector3d(0.1 * i, -3, 1.4);
    r.direction = (Eigen::Vector3d(0.5, 2, 0) - r.origin).normalized() + 0.003 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    rays.push_back(r);
  }
  for (auto _ : state) benchmark::DoNotOptimize(ConvergeRays(rays));
}
BENCHMARK(BM_LineConvergence)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace geoloc

BENCHMARK_MAIN();
