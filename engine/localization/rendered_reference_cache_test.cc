// RenderedReferenceCache: cells are reused, gathered features lie in the region and equal the
// cells' own renders, and levels quantise the GSD within 9 %.
#include "engine/localization/rendered_reference_cache.h"

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include "db/sqlite_database.h"
#include "gtest/gtest.h"
#include "tests/testing/synthetic_ortho_scene.h"

namespace geoloc {
namespace {

class RenderedReferenceCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = std::move(*SqliteDatabase::Open(":memory:", {}));
    ASSERT_TRUE(scene_.Import(db_.get()).ok());
    tiles_ = std::make_unique<OrthoTileCache>(db_.get(), scene_.frame(), OrthoTileCacheOptions{});
    options_.features.max_features = 800;
  }
  testing::SyntheticOrthoScene scene_{768, 0.2, 7};  // 153.6 m square at 0.2 m
  std::unique_ptr<SqliteDatabase> db_;
  std::unique_ptr<OrthoTileCache> tiles_;
  RenderedReferenceCacheOptions options_;
};

// The tile cache's byte cap: the least recently used tiles go first, the bytes held stay under
// the cap, and an evicted tile is a miss (loaded again, identical) when asked for again.
TEST_F(RenderedReferenceCacheTest, TileCacheKeepsUnderItsByteCap) {
  const EnuBox all{-1000, -1000, 1000, 1000};
  auto every = tiles_->Tiles(all, Eigen::Vector2d::Zero(), 1000);
  ASSERT_TRUE(every.ok()) << every.status();
  ASSERT_GE(every->size(), 3u) << "the scene needs several tiles for this test";
  size_t largest = 0;
  for (const auto& t : *every) largest = std::max(largest, t->bytes());
  EXPECT_EQ(tiles_->cached_tiles(), every->size());  // 1 GiB default: all kept

  OrthoTileCacheOptions capped;
  capped.capacity_bytes = 2 * largest + 1;  // room for two tiles at least
  OrthoTileCache cache(db_.get(), scene_.frame(), capped);
  for (const auto& t : *every) {
    // One tile per query, each near its own centre.
    const EnuBox box{t->centre.x() - 1, t->centre.y() - 1, t->centre.x() + 1, t->centre.y() + 1};
    auto got = cache.Tiles(box, t->centre, 1);
    ASSERT_TRUE(got.ok()) << got.status();
    ASSERT_EQ(got->size(), 1u);
    EXPECT_LE(cache.cached_bytes(), capped.capacity_bytes);
  }
  EXPECT_EQ(cache.misses(), every->size());
  EXPECT_LT(cache.cached_tiles(), every->size());  // some were evicted
  EXPECT_GE(cache.cached_tiles(), 2u);             // two of the largest fit
  // The first tile was evicted long ago: asking again loads it again, the same tile.
  const auto& first = every->front();
  const EnuBox box{first->centre.x() - 1, first->centre.y() - 1, first->centre.x() + 1,
                   first->centre.y() + 1};
  auto again = cache.Tiles(box, first->centre, 1);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(cache.misses(), every->size() + 1);
  EXPECT_EQ((*again)[0]->id, first->id);
  EXPECT_EQ(cv::norm((*again)[0]->descriptors, first->descriptors, cv::NORM_INF), 0);
  EXPECT_LE(cache.cached_bytes(), capped.capacity_bytes);
}

TEST_F(RenderedReferenceCacheTest, LevelsQuantiseWithinNinePercent) {
  for (double g = 0.01; g < 10; g *= 1.07) {
    const double level = RenderedReferenceCache::LevelGsd(g);
    EXPECT_LE(std::abs(std::log2(level / g)), 0.125 + 1e-9) << g;
    EXPECT_DOUBLE_EQ(RenderedReferenceCache::LevelGsd(level), level);
  }
}

TEST_F(RenderedReferenceCacheTest, ReusesCellsAndKeepsTheRegion) {
  RenderedReferenceCache cache(tiles_.get(), options_);
  const double gsd = RenderedReferenceCache::LevelGsd(0.07);  // about 3x finer than the ortho
  const EnuBox region{-30, -25, 35, 20};
  auto first = cache.Gather(region, gsd);
  ASSERT_TRUE(first.ok()) << first.status();
  const uint64_t renders = cache.renders();
  EXPECT_GE(renders, 1u);
  EXPECT_GT(first->enu.size(), 200u);
  ASSERT_EQ(first->descriptors.rows, static_cast<int>(first->enu.size()));
  for (const Eigen::Vector2d& e : first->enu) {
    EXPECT_TRUE(e.x() >= region.min_east_m && e.x() <= region.max_east_m &&
                e.y() >= region.min_north_m && e.y() <= region.max_north_m);
  }
  // Same region again: no new render, identical features.
  auto second = cache.Gather(region, gsd);
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(cache.renders(), renders);
  EXPECT_GE(cache.hits(), renders);
  ASSERT_EQ(second->enu.size(), first->enu.size());
  EXPECT_EQ(cv::norm(first->descriptors, second->descriptors, cv::NORM_INF), 0);
  // A region shifted by a few metres renders at most the cells it newly touches.
  auto shifted = cache.Gather({-26, -25, 39, 20}, gsd);
  ASSERT_TRUE(shifted.ok());
  EXPECT_LE(cache.renders(), renders + 2);
}

TEST_F(RenderedReferenceCacheTest, WithoutCachingEveryCallRendersTheSameFeatures) {
  options_.capacity_cells = 0;
  RenderedReferenceCache uncached(tiles_.get(), options_);
  RenderedReferenceCacheOptions cached_options = options_;
  cached_options.capacity_cells = 16;
  RenderedReferenceCache cached(tiles_.get(), cached_options);
  const double gsd = RenderedReferenceCache::LevelGsd(0.1);
  const EnuBox region{-10, -10, 10, 10};
  auto a = uncached.Gather(region, gsd);
  auto b = uncached.Gather(region, gsd);
  auto c = cached.Gather(region, gsd);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(uncached.renders(), 2 * cached.renders());
  ASSERT_EQ(a->enu.size(), c->enu.size());
  ASSERT_EQ(b->enu.size(), c->enu.size());
  for (size_t i = 0; i < a->enu.size(); ++i) EXPECT_EQ(a->enu[i], c->enu[i]);
}

// Cells keep 8-bit SIFT; Gather's RootSIFT rows equal a direct render with RootSIFT of one cell
// (RenderedReference over the cell's grid), bit for bit, at a quarter of the float bytes.
TEST_F(RenderedReferenceCacheTest, CompactCellsGatherTheSameRootSiftRows) {
  RenderedReferenceCache cache(tiles_.get(), options_);
  const double gsd = RenderedReferenceCache::LevelGsd(0.1);
  const double side = options_.cell_px * gsd, margin = options_.margin_px * gsd;
  // Exactly cell (0, 0)'s core: the gathered features are that cell's.
  const EnuBox core{0, 0, side - 1e-6, side - 1e-6};
  auto gathered = cache.Gather(core, gsd);
  ASSERT_TRUE(gathered.ok()) << gathered.status();
  ASSERT_GT(gathered->enu.size(), 100u);
  EXPECT_EQ(gathered->descriptors.type(), CV_32FC1);
  EXPECT_EQ(cache.renders(), 1u);

  auto tiles = tiles_->Tiles({-margin, -margin, side + margin, side + margin},
                             Eigen::Vector2d(0.5 * side, 0.5 * side), options_.max_tiles_per_cell);
  ASSERT_TRUE(tiles.ok());
  EnuGrid grid;
  grid.min_east_m = -margin;
  grid.max_north_m = side + margin;
  grid.gsd_m = gsd;
  grid.width = grid.height = options_.cell_px + 2 * options_.margin_px;
  auto direct = RenderedReference(*tiles, grid, options_.features, /*root_sift=*/true);
  ASSERT_TRUE(direct.ok());
  std::vector<int> inside;
  for (int i = 0; i < static_cast<int>(direct->enu.size()); ++i) {
    const Eigen::Vector2d& e = direct->enu[i];
    if (e.x() >= core.min_east_m && e.x() <= core.max_east_m && e.y() >= core.min_north_m &&
        e.y() <= core.max_north_m) {
      inside.push_back(i);
    }
  }
  ASSERT_EQ(inside.size(), gathered->enu.size());
  for (size_t k = 0; k < inside.size(); ++k) {
    EXPECT_EQ(gathered->enu[k], direct->enu[inside[k]]);
    EXPECT_EQ(cv::norm(gathered->descriptors.row(static_cast<int>(k)),
                       direct->descriptors.row(inside[k]), cv::NORM_INF),
              0)
        << k;
  }
  // 128 bytes + a position a feature, not 512 + 16.
  EXPECT_LT(cache.cached_bytes(), gathered->enu.size() * (128 + 16) + 4096);
  EXPECT_GE(cache.cached_bytes(), gathered->enu.size() * (128 + 16));
}

// Callers asking for the same cells at once share one render per cell and get the same rows.
TEST_F(RenderedReferenceCacheTest, ConcurrentCallersShareRenders) {
  RenderedReferenceCache cache(tiles_.get(), options_);
  const double gsd = RenderedReferenceCache::LevelGsd(0.07);
  const EnuBox region{-30, -25, 35, 20};
  constexpr int kThreads = 4;
  std::vector<absl::StatusOr<ReferenceSet>> results(kThreads,
                                                    absl::UnknownError("not run"));
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] { results[t] = cache.Gather(region, gsd); });
  }
  for (std::thread& t : threads) t.join();
  RenderedReferenceCacheOptions single = options_;
  RenderedReferenceCache alone(tiles_.get(), single);
  auto reference = alone.Gather(region, gsd);
  ASSERT_TRUE(reference.ok());
  // Every cell rendered once, whoever asked first; the others hit or waited.
  EXPECT_EQ(cache.renders(), alone.renders());
  EXPECT_EQ(cache.hits() + cache.shared_renders(), (kThreads - 1) * alone.renders());
  for (const auto& r : results) {
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_EQ(r->enu.size(), reference->enu.size());
    EXPECT_EQ(cv::norm(r->descriptors, reference->descriptors, cv::NORM_INF), 0);
  }
}

// The byte cap: cells go least recently used first and the bytes held stay under it.
TEST_F(RenderedReferenceCacheTest, KeepsUnderItsByteCap) {
  const double gsd = RenderedReferenceCache::LevelGsd(0.1);
  RenderedReferenceCache probe(tiles_.get(), options_);
  ASSERT_TRUE(probe.Gather({-20, -20, 20, 20}, gsd).ok());
  ASSERT_GE(probe.cached_cells(), 4u);
  const size_t per_cell = probe.cached_bytes() / probe.cached_cells();
  RenderedReferenceCacheOptions capped = options_;
  capped.capacity_bytes = 2 * per_cell;
  RenderedReferenceCache cache(tiles_.get(), capped);
  auto a = cache.Gather({-20, -20, 20, 20}, gsd);
  ASSERT_TRUE(a.ok());
  EXPECT_LT(cache.cached_cells(), probe.cached_cells());
  EXPECT_GE(cache.cached_cells(), 1u);
  EXPECT_LE(cache.cached_bytes(), std::max(capped.capacity_bytes, 2 * per_cell + per_cell / 2));
  // Evicted cells render again, the same features.
  auto b = cache.Gather({-20, -20, 20, 20}, gsd);
  ASSERT_TRUE(b.ok());
  EXPECT_GT(cache.renders(), probe.renders());
  ASSERT_EQ(a->enu.size(), b->enu.size());
  EXPECT_EQ(cv::norm(a->descriptors, b->descriptors, cv::NORM_INF), 0);
}

TEST_F(RenderedReferenceCacheTest, RefusesEmptyRegionsAndBadOptions) {
  RenderedReferenceCache cache(tiles_.get(), options_);
  EXPECT_FALSE(cache.Gather({5, 5, 5, 9}, 0.1).ok());
  EXPECT_FALSE(cache.Gather({0, 0, 5, 5}, 0).ok());
  options_.cell_px = 8;
  RenderedReferenceCache bad(tiles_.get(), options_);
  EXPECT_EQ(bad.Gather({0, 0, 5, 5}, 0.1).status().code(), absl::StatusCode::kInvalidArgument);
  // Off the map: no tiles, no features, no error.
  auto off = cache.Gather({5000, 5000, 5050, 5050}, 0.1);
  ASSERT_TRUE(off.ok());
  EXPECT_TRUE(off->enu.empty());
}

}  // namespace
}  // namespace geoloc
