// Map growth (issue 14 item 6): the ortho engine's map lookups on maps of 1,000, 10,000 and
// 100,000 tiles. Each map is a real SQLite file (schema, R*Tree footprints) holding a city-size
// grid of 100 m tiles (100,000 tiles: 31.6 km square), every tile the same small JPEG so the
// file stays small (~2 KB a tile); they are built once into GEOLOC_BENCH_DIR (default
// geoloc-map-scale in the system's temporary directory) and reused.
//   BM_QueryFootprints/N  the registrar's footprint query: a 600 m box at a random place
//   BM_TilesCold/N        OrthoTileCache::Tiles over a 300 m box at a random place with a
//                         64-tile cache (a session moving across the map: mostly misses),
//                         image decode included, features extracted from the tiny tile
//   BM_OpenMap/N          opening the store and reading its counts (what server start-up does
//                         with the map before it serves)
// The goal: query latency at 100,000 at most 2x that at 1,000. Server RSS at start with each
// map: tests/bench/map_scale.sh.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/geo/crs_transform.h"
#include "db/sqlite_database.h"
#include "engine/localization/ortho_tile_cache.h"

namespace geoloc {
namespace {

constexpr double kTileM = 100;
constexpr int kTilePx = 64;

std::string BenchDir() {
  const char* d = std::getenv("GEOLOC_BENCH_DIR");
  if (d && *d) return d;
  return (std::filesystem::temp_directory_path() / "geoloc-map-scale").string();
}

int GridSide(int tiles) { return static_cast<int>(std::ceil(std::sqrt(tiles))); }

std::string MapPath(int tiles) { return BenchDir() + "/map_" + std::to_string(tiles) + ".sqlite"; }

// Builds (once) a map of `tiles` tiles in a square grid centred on the ENU origin.
void EnsureMap(int tiles) {
  const std::string path = MapPath(tiles);
  if (std::filesystem::exists(path)) return;
  std::filesystem::create_directories(BenchDir());
  const std::string building = path + ".building";
  std::filesystem::remove(building);
  DatabaseOptions create;
  create.create_if_missing = true;
  auto db = SqliteDatabase::Open(building, create);
  if (!db.ok()) {
    std::fprintf(stderr, "%s: %s\n", building.c_str(), db.status().ToString().c_str());
    std::abort();
  }
  MapMeta meta;
  meta.origin_latitude_deg = 47.3769;
  meta.origin_longitude_deg = 8.5417;
  meta.origin_height_m = 455;
  meta.crs = "EPSG:32632";
  if (!(*db)->InitMap(meta).ok()) std::abort();
  cv::Mat texture(kTilePx, kTilePx, CV_8UC1);
  cv::randu(texture, 0, 255);
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", texture, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
  const std::string bytes(jpeg.begin(), jpeg.end());
  const int side = GridSide(tiles);
  const double half = 0.5 * side * kTileM;
  auto utm = ToUtm({meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  if (!utm.ok()) std::abort();
  const UtmPoint origin_utm = *utm;
  auto batch = (*db)->BeginReferenceBatch();
  if (!batch.ok()) std::abort();
  for (int i = 0; i < tiles; ++i) {
    const int r = i / side, c = i % side;
    OrthoTileRecord t;
    t.name = "scale_" + std::to_string(i);
    t.crs = "EPSG:32632";
    t.width_px = t.height_px = kTilePx;
    t.footprint = {-half + c * kTileM, half - (r + 1) * kTileM, -half + (c + 1) * kTileM,
                   half - r * kTileM};
    // UTM georeference: the origin's easting / northing plus the ENU offsets (grid convergence
    // and scale ignored: a benchmark's tiles need only decode and place).
    const double gsd = kTileM / kTilePx;
    t.geotransform[0] = origin_utm.easting_m + t.footprint.min_east_m;
    t.geotransform[1] = gsd;
    t.geotransform[2] = 0;
    t.geotransform[3] = origin_utm.northing_m + t.footprint.max_north_m;
    t.geotransform[4] = 0;
    t.geotransform[5] = -gsd;
    t.image_png = bytes;
    if (auto id = (*batch)->InsertOrthoTile(t); !id.ok()) {
      std::fprintf(stderr, "insert %s: %s\n", t.name.c_str(), id.status().ToString().c_str());
      std::abort();
    }
  }
  if (!(*batch)->Commit().ok()) std::abort();
  db->reset();
  std::filesystem::rename(building, path);
}

EnuBox RandomBox(std::mt19937& rng, int tiles, double size_m) {
  const double half = 0.5 * GridSide(tiles) * kTileM - size_m;
  std::uniform_real_distribution<double> u(-half, half);
  const double x = u(rng), y = u(rng);
  return {x - 0.5 * size_m, y - 0.5 * size_m, x + 0.5 * size_m, y + 0.5 * size_m};
}

void BM_QueryFootprints(benchmark::State& state) {
  const int tiles = static_cast<int>(state.range(0));
  EnsureMap(tiles);
  auto db = SqliteDatabase::Open(MapPath(tiles), {});
  if (!db.ok()) {
    state.SkipWithError(std::string(db.status().message()).c_str());
    return;
  }
  std::mt19937 rng(7);
  size_t found = 0;
  for (auto _ : state) {
    auto rows = (*db)->QueryFootprints(RandomBox(rng, tiles, 600), ReferenceKind::kOrthoTile, 64);
    if (!rows.ok()) std::abort();
    found += rows->size();
  }
  state.counters["tiles_per_query"] = static_cast<double>(found) / state.iterations();
}
BENCHMARK(BM_QueryFootprints)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond);

void BM_TilesCold(benchmark::State& state) {
  const int tiles = static_cast<int>(state.range(0));
  EnsureMap(tiles);
  auto db = SqliteDatabase::Open(MapPath(tiles), {});
  if (!db.ok()) {
    state.SkipWithError(std::string(db.status().message()).c_str());
    return;
  }
  OrthoTileCacheOptions options;
  options.capacity_tiles = 64;
  OrthoTileCache cache(db->get(), LocalFrame({47.3769, 8.5417, 455}), options);
  std::mt19937 rng(11);
  size_t loaded = 0;
  for (auto _ : state) {
    const EnuBox box = RandomBox(rng, tiles, 300);
    const Eigen::Vector2d centre(0.5 * (box.min_east_m + box.max_east_m),
                                 0.5 * (box.min_north_m + box.max_north_m));
    auto got = cache.Tiles(box, centre, 64);
    if (!got.ok()) {
      state.SkipWithError(std::string(got.status().message()).c_str());
      return;
    }
    loaded += got->size();
  }
  state.counters["tiles_per_query"] = static_cast<double>(loaded) / state.iterations();
  state.counters["miss_fraction"] =
      static_cast<double>(cache.misses()) / std::max<uint64_t>(1, cache.hits() + cache.misses());
}
BENCHMARK(BM_TilesCold)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);

void BM_OpenMap(benchmark::State& state) {
  const int tiles = static_cast<int>(state.range(0));
  EnsureMap(tiles);
  for (auto _ : state) {
    DatabaseOptions read_only;
    read_only.read_only = true;
    auto db = SqliteDatabase::Open(MapPath(tiles), read_only);
    if (!db.ok()) std::abort();
    auto counts = (*db)->CountReferences();
    if (!counts.ok() || counts->ortho_tiles != static_cast<uint64_t>(tiles)) std::abort();
  }
}
BENCHMARK(BM_OpenMap)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace geoloc

BENCHMARK_MAIN();
