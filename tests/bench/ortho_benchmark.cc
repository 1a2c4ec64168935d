// Per-keyframe orthophoto registration latency at 1280x720 on one core (issue 4's speed
// target: median <= 2x feature extraction alone), split into decode / map / features /
// matching / model / verify / pose (reported as per-iteration mean counters, in ms), against
// feature extraction alone on the same frame at full resolution and at the registration's
// matching resolution. Synthetic map: 153.6 m square orthophoto at 0.1 m in 16 stored tiles.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/image/feature_extractor.h"
#include "engine/localization/ortho_registrar.h"
#include "tests/testing/synthetic_ortho_scene.h"
#include "db/importers/gdal_raster.h"
#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"

namespace geoloc {
namespace {

struct Fixture {
  Fixture() : scene(1536, 0.1, 2024) {
    cv::setNumThreads(1);  // one core, as the issue asks
    db = std::move(*SqliteDatabase::Open(":memory:", {}));
    (void)scene.Import(db.get());
    registrar = std::move(*OrthoRegistrar::Create(db.get(), scene.frame(), {}));
    // The same ground as a 0.3 m ortho (7.5x coarser than the keyframes, like the simulator's
    // 0.25 m ortho under 0.035 m frames): the registrar upsamples the ortho crop there.
    coarse_db = std::move(*SqliteDatabase::Open(":memory:", {}));
    cv::Mat coarse;
    cv::resize(scene.ortho(), coarse, cv::Size(), 1.0 / 3, 1.0 / 3, cv::INTER_AREA);
    RasterGrid grid = scene.grid();
    grid.geotransform[1] *= 3;
    grid.geotransform[5] *= 3;
    grid.width_px = coarse.cols;
    grid.height_px = coarse.rows;
    (void)ImportOrthoRaster(coarse_db.get(), scene.frame(), *MakeMatRaster(coarse, cv::Mat(), grid),
                            "coarse.tif", {});
    coarse_registrar = std::move(*OrthoRegistrar::Create(coarse_db.get(), scene.frame(), {}));
    for (int i = 0; i < 8; ++i) {
      const Rigid3d truth =
          testing::LookDownPose(-30 + 8.0 * i, 20 - 5.0 * i, 38 + i, 45.0 * i, (i % 3) * 6.0);
      truths.push_back(truth);
      cv::Mat frame = scene.Render(truth, testing::SceneCamera(), i);
      std::vector<uchar> jpeg;
      cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
      jpegs.emplace_back(jpeg.begin(), jpeg.end());
      frames.push_back(frame);
      OrthoPrior prior;
      prior.position_in_enu = truth.translation + Eigen::Vector3d(6, -4, 1);
      prior.horizontal_sigma_m = 5;
      prior.height_known = true;
      priors.push_back(prior);
    }
  }
  testing::SyntheticOrthoScene scene;
  std::unique_ptr<SqliteDatabase> db;
  std::unique_ptr<OrthoRegistrar> registrar;
  std::unique_ptr<SqliteDatabase> coarse_db;
  std::unique_ptr<OrthoRegistrar> coarse_registrar;
  std::vector<std::string> jpegs;
  std::vector<cv::Mat> frames;
  std::vector<OrthoPrior> priors;
  std::vector<Rigid3d> truths;
};

Fixture& GetFixture() {
  static Fixture* fixture = new Fixture;
  return *fixture;
}

double Median(std::vector<double> v, double q = 0.5) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

// Arg 0: GNSS-like prior without attitude (scaled keyframe, FLANN over the search region);
// Arg 1: with an attitude prior (rectified keyframe, guided matching); Arg 2: as 1 over the
// 0.3 m ortho (upsampled ortho crop). Counters are medians over keyframes (p95 for
// total_p95_ms) of the per-stage wall times in ms.
void BM_OrthoRegistration(benchmark::State& state) {
  Fixture& f = GetFixture();
  const bool with_attitude = state.range(0) >= 1;
  const OrthoRegistrar& registrar = state.range(0) == 2 ? *f.coarse_registrar : *f.registrar;
  const CameraModel camera = testing::SceneCamera();
  std::vector<OrthoPrior> priors = f.priors;
  if (with_attitude) {
    for (size_t i = 0; i < priors.size(); ++i) {
      priors[i].enu_from_cam = f.truths[i].rotation;
      priors[i].attitude_sigma_deg = 0.5;
    }
  }
  // Warm the tile cache as a running session would.
  for (size_t i = 0; i < f.jpegs.size(); ++i) {
    (void)registrar.RegisterEncoded(f.jpegs[i], camera, priors[i], {});
  }
  std::vector<double> stage[8];
  int64_t n = 0, ok = 0;
  for (auto _ : state) {
    const size_t i = static_cast<size_t>(n) % f.jpegs.size();
    auto r = registrar.RegisterEncoded(f.jpegs[i], camera, priors[i], {});
    if (r.ok()) {
      ok += r->success;
      const OrthoTimings& t = r->timings;
      const double values[8] = {t.decode_ms, t.map_ms,    t.features_ms, t.matching_ms,
                                t.model_ms,  t.verify_ms, t.pose_ms,     t.total_ms};
      for (int k = 0; k < 8; ++k) stage[k].push_back(values[k]);
    }
    ++n;
  }
  const char* names[8] = {"decode_ms", "map_ms",    "features_ms", "matching_ms",
                          "model_ms",  "verify_ms", "pose_ms",     "total_ms"};
  for (int k = 0; k < 8; ++k) state.counters[names[k]] = Median(stage[k]);
  state.counters["total_p95_ms"] = Median(stage[7], 0.95);
  state.counters["success"] = static_cast<double>(ok) / std::max<int64_t>(1, n);
}
BENCHMARK(BM_OrthoRegistration)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(3.0);

// A 4000x3000 photo (the "4000x3000 photos no slower than 1 s on one core"): the same
// lens scaled up (focal 3125 px), 40 m above the 0.1 m ortho with an attitude prior, JPEG decode
// included. Two photos, rendered once.
struct PhotoFixture {
  PhotoFixture() {
    Fixture& f = GetFixture();
    camera.K = cv::Matx33d(3125, 0, 1999.5, 0, 3125, 1499.5, 0, 0, 1);
    camera.dist = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
    camera.width = 4000;
    camera.height = 3000;
    for (int i = 0; i < 2; ++i) {
      const Rigid3d truth = testing::LookDownPose(-10 + 20.0 * i, 5 - 10.0 * i, 40, 30.0 + 90 * i, 4);
      const cv::Mat frame = f.scene.Render(truth, camera, 50 + i);
      std::vector<uchar> jpeg;
      cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
      jpegs.emplace_back(jpeg.begin(), jpeg.end());
      OrthoPrior prior;
      prior.position_in_enu = truth.translation + Eigen::Vector3d(4, -3, 1);
      prior.horizontal_sigma_m = 5;
      prior.height_known = true;
      prior.enu_from_cam = truth.rotation;
      prior.attitude_sigma_deg = 0.5;
      priors.push_back(prior);
    }
  }
  CameraModel camera;
  std::vector<std::string> jpegs;
  std::vector<OrthoPrior> priors;
};

void BM_OrthoRegistrationPhoto4000(benchmark::State& state) {
  static PhotoFixture* p = new PhotoFixture;
  Fixture& f = GetFixture();
  for (size_t i = 0; i < p->jpegs.size(); ++i) {
    (void)f.registrar->RegisterEncoded(p->jpegs[i], p->camera, p->priors[i], {});
  }
  std::vector<double> total, features;
  int64_t n = 0, ok = 0;
  for (auto _ : state) {
    const size_t i = static_cast<size_t>(n++) % p->jpegs.size();
    auto r = f.registrar->RegisterEncoded(p->jpegs[i], p->camera, p->priors[i], {});
    if (r.ok()) {
      ok += r->success;
      total.push_back(r->timings.total_ms);
      features.push_back(r->timings.features_ms);
    }
  }
  state.counters["total_ms"] = Median(total);
  state.counters["features_ms"] = Median(features);
  state.counters["success"] = static_cast<double>(ok) / std::max<int64_t>(1, n);
}
BENCHMARK(BM_OrthoRegistrationPhoto4000)->Unit(benchmark::kMillisecond)->MinTime(3.0);

// Feature extraction alone (the reference), full 1280x720 frame and the resampled frame
// the registrar extracts from (0.7 * ortho GSD / frame GSD, about 0.57 here).
void BM_FeatureExtraction(benchmark::State& state) {
  Fixture& f = GetFixture();
  const double scale = state.range(0) / 100.0;
  cv::Mat gray;
  cv::cvtColor(f.frames[0], gray, cv::COLOR_BGR2GRAY);
  if (scale < 1) cv::resize(gray, gray, cv::Size(), scale, scale, cv::INTER_AREA);
  FeatureOptions options;
  for (auto _ : state) {
    auto features = ExtractFeatures(gray, options);
    benchmark::DoNotOptimize(features);
  }
}
BENCHMARK(BM_FeatureExtraction)->Arg(100)->Arg(57)->Unit(benchmark::kMillisecond);

void BM_JpegDecode(benchmark::State& state) {
  Fixture& f = GetFixture();
  for (auto _ : state) {
    cv::Mat image = cv::imdecode(std::vector<uchar>(f.jpegs[0].begin(), f.jpegs[0].end()),
                                 cv::IMREAD_GRAYSCALE);
    benchmark::DoNotOptimize(image);
  }
}
BENCHMARK(BM_JpegDecode)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geoloc

BENCHMARK_MAIN();
