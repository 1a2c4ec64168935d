// Marker engine latency (issue 13 goal: detection + PnP <= 10 ms per 640x480 keyframe on one
// core): MarkerDetector::Detect with several candidate-search settings (aruco detection,
// sub-pixel + edge refinement, IPPE-square PnP + LM, covariance) on rendered keyframes with 0,
// 1, 2 and 6 markers 1.5-4 m away; a 60-keyframe walk per keyframe with Detect vs
// MarkerTracker (BM_DetectSequence: median and p90 thread CPU ms per keyframe); and the
// multiple line convergence of 50 rays.
#include <algorithm>
#include <ctime>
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
  // Mode 0: defaults (3 threshold passes: windows 3, 13, 23); 1: two passes (7, 23); 2: no
  // small-contour pruning; 3: ArUco3; 4, 5, 6: one pass of window 7, 11, 15; 7: passes 9, 19.
  // 2: no contour pruning (OpenCV's default perimeter rate); 3: ArUco3 (downscaled search).
  if (state.range(1) == 1) {
    options.threshold_window_min_px = 7;
    options.threshold_window_step_px = 16;
  }
  if (state.range(1) == 2) options.prune_small_contours = false;
  if (state.range(1) == 3) options.use_aruco3 = true;
  if (state.range(1) >= 4) {  // one pass: window 7, 11, 15
    options.threshold_window_min_px = options.threshold_window_max_px = 7 + 4 * (state.range(1) - 4);
  }
  if (state.range(1) == 7) {  // two passes 9, 19
    options.threshold_window_min_px = 9;
    options.threshold_window_max_px = 19;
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
    ->ArgsProduct({{0, 1, 2, 6}, {0, 1, 2, 3, 4, 5, 6, 7}})
    ->ArgNames({"markers", "mode"})
    ->Unit(benchmark::kMillisecond);

// A walk past two markers (0.2 m, 1.4 m camera height, pitched 25 degrees down, 0.12 m per
// keyframe, 7 m; the markers are in view for part of it), detected per keyframe with
// MarkerDetector::Detect (range 0 = 0) or MarkerTracker (1). Counters: the median and 90th
// percentile per keyframe over all repetitions (thread CPU time: the machine may be shared),
// and the detections per keyframe.
double ThreadCpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * t.tv_sec + 1e-6 * t.tv_nsec;
}

void BM_DetectSequence(benchmark::State& state) {
  cv::setNumThreads(1);
  const CameraModel camera = testing::SyntheticCamera640();
  auto dictionary = MarkerDictionaryByName("DICT_4X4_50");
  std::vector<testing::SyntheticMarker> scene(2);
  scene[0].id = 0;
  scene[1].id = 1;
  scene[1].world_from_marker.translation = Eigen::Vector3d(0.8, 1.5, 0);
  scene[1].world_from_marker.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  const double pitch = 25 * M_PI / 180;
  const Eigen::Vector3d forward(0, std::cos(pitch), -std::sin(pitch));
  const Eigen::Vector3d right(1, 0, 0);
  Eigen::Matrix3d r;
  r << right, forward.cross(right), forward;
  const cv::Mat background = testing::MakeTexturedBackground({640, 480}, 9);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 60; ++k) {
    const Rigid3d cam_from_world =
        Rigid3d(Eigen::Quaterniond(r), Eigen::Vector3d(-0.4, -6.0 + 0.12 * k, 1.4)).Inverse();
    testing::MarkerRenderOptions render;
    render.seed = 50 + k;
    frames.push_back(testing::RenderMarkers(background, camera, cam_from_world, scene, *dictionary, render));
  }
  MarkerDetectorOptions options;
  options.default_size_m = 0.2;
  auto detector = MarkerDetector::Create(options);
  if (!detector.ok()) {
    state.SkipWithError("detector");
    return;
  }
  std::vector<double> ms;
  double found = 0;
  for (auto _ : state) {
    auto tracker = MarkerTracker::Create(&*detector);
    for (const cv::Mat& image : frames) {
      const double t0 = ThreadCpuMs();
      auto d = state.range(0) == 0 ? detector->Detect(image, camera) : tracker->Detect(image, camera);
      const double t1 = ThreadCpuMs();
      if (!d.ok()) {
        state.SkipWithError("detect failed");
        return;
      }
      found += d->size();
      ms.push_back(t1 - t0);
    }
  }
  std::sort(ms.begin(), ms.end());
  state.counters["median_ms"] = ms[ms.size() / 2];
  state.counters["p90_ms"] = ms[ms.size() * 9 / 10];
  state.counters["detections_per_keyframe"] = found / ms.size();
}
BENCHMARK(BM_DetectSequence)->Arg(0)->Arg(1)->ArgName("tracker")->Unit(benchmark::kMillisecond);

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
