// Street views loaded by area from a StreetViewSource (the server's footprint R*Tree path):
// nothing read at creation, a prior's cell loads only the views inside it, the cache keeps or
// drops cells under its memory cap, load errors reach the query, the global index is capped,
// the prefetch thread builds the neighbouring cell, and the verification's early exit and the
// vote-derived matches give the answers of the exhaustive variants.
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc::streetview {
namespace {

constexpr int kViews = 12;  // one every 40 m along y = 0: x = 0 .. 440 m

// An in-memory source that counts what is loaded and can fail one id.
class CountingSource final : public StreetViewSource {
 public:
  CountingSource() {
    VirtualViewOptions db;
    db.tilts_deg = {0};
    db.max_features_per_view = 500;
    for (int i = 0; i < kViews; ++i) {
      StreetViewEntry e;
      e.id = 100 + i;
      e.position_enu = cv::Point2d(40.0 * i, 0);
      e.features = *ExtractViewFeatures(testing::Facade(i), testing::TestK(), db);
      entries_[e.id] = e;
    }
  }
  absl::StatusOr<std::vector<int64_t>> IdsIn(const PlaceBox& b) override {
    std::vector<int64_t> ids;
    for (const auto& [id, e] : entries_) {
      // A footprint-like superset: 60 m beyond the box.
      if (e.position_enu.x >= b.min_east_m - 60 && e.position_enu.x <= b.max_east_m + 60 &&
          e.position_enu.y >= b.min_north_m - 60 && e.position_enu.y <= b.max_north_m + 60) {
        ids.push_back(id);
      }
    }
    return ids;
  }
  absl::StatusOr<StreetViewEntry> Load(int64_t id) override {
    ++loads;
    if (id == fail_id) return absl::DataLossError("corrupt feature blob");
    return entries_.at(id);
  }
  std::atomic<int> loads{0};
  std::atomic<int64_t> fail_id{0};

 private:
  std::map<int64_t, StreetViewEntry> entries_;
};

class PlaceRecognizerSourceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { source_ = new CountingSource; }
  static void TearDownTestSuite() {
    delete source_;
    source_ = nullptr;
  }
  void SetUp() override {
    source_->loads = 0;
    source_->fail_id = 0;
    options_.query_views.tilts_deg = {0};
    options_.query_views.max_features_per_view = 500;
  }
  static cv::Mat Query(int i) {
    return testing::QueryImage(testing::Facade(i), testing::AirGroundHomography(20, 6, 20),
                               50 + i);
  }
  static PlacePrior PriorAt(int i) { return PlacePrior{{40.0 * i + 3, 2}, 60}; }
  static CountingSource* source_;
  PlaceRecognizerOptions options_;
};
CountingSource* PlaceRecognizerSourceTest::source_ = nullptr;

TEST_F(PlaceRecognizerSourceTest, LoadsOnlyTheCellOfThePriorAndCachesIt) {
  auto r = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(source_->loads, 0);  // nothing at creation
  // Prior at x = 123: cell [100, 200) with its 100 m margin [0, 300]: views 0 .. 7 (x <= 280),
  // plus the source's 60 m superset (x = 320, 360) loaded and dropped by position.
  auto a = (*r)->Recognize(Query(3), testing::TestK(), PriorAt(3));
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(a->found);
  EXPECT_EQ(a->best()->id, 103);
  EXPECT_TRUE(a->index_built);
  EXPECT_EQ(source_->loads, 10);
  EXPECT_EQ(a->searched_images, 3);  // 80, 120, 160 m within 60 m of x = 123
  // Same cell again: no load, no build.
  auto b = (*r)->Recognize(Query(4), testing::TestK(), PriorAt(4));
  ASSERT_TRUE(b.ok() && b->found);
  EXPECT_EQ(b->best()->id, 104);
  EXPECT_FALSE(b->index_built);
  EXPECT_EQ(source_->loads, 10);
  const PlaceCacheStats st = (*r)->cache_stats();
  EXPECT_EQ(st.cells, 1u);
  EXPECT_EQ(st.builds, 1u);
  EXPECT_GT(st.bytes, 10u * 500 * 512);  // at least the float rows, twice
}

TEST_F(PlaceRecognizerSourceTest, MemoryCapEvictsTheLeastRecentlyUsedCell) {
  options_.max_cache_bytes = 1;  // room for the cell in use only
  auto r = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(r.ok());
  for (int i : {1, 6, 10, 1}) {  // cells x in [0,100), [200,300), [400,500), [0,100) again
    auto q = (*r)->Recognize(Query(i), testing::TestK(), PriorAt(i));
    ASSERT_TRUE(q.ok()) << q.status();
    ASSERT_TRUE(q->found) << i;
    EXPECT_EQ(q->best()->id, 100 + i);
    EXPECT_TRUE(q->index_built) << i;  // the first cell was evicted before its second use
  }
  const PlaceCacheStats st = (*r)->cache_stats();
  EXPECT_EQ(st.cells, 1u);
  EXPECT_EQ(st.builds, 4u);
  EXPECT_EQ(st.evictions, 3u);
}

TEST_F(PlaceRecognizerSourceTest, LoadErrorsReachTheQueryAndGlobalSearchIsCapped) {
  auto r = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(r.ok());
  source_->fail_id = 102;
  auto bad = (*r)->Recognize(Query(2), testing::TestK(), PriorAt(2));
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kDataLoss);
  source_->fail_id = 0;
  auto good = (*r)->Recognize(Query(2), testing::TestK(), PriorAt(2));  // not cached: rebuilt
  ASSERT_TRUE(good.ok() && good->found);
  EXPECT_EQ(good->best()->id, 102);
  // Without a prior the global index holds every view: refused above max_global_views.
  options_.max_global_views = kViews - 1;
  auto capped = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(capped.ok());
  EXPECT_EQ((*capped)->Recognize(Query(2), testing::TestK(), std::nullopt).status().code(),
            absl::StatusCode::kFailedPrecondition);
  options_.max_global_views = kViews;
  auto global = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(global.ok());
  auto g = (*global)->Recognize(Query(9), testing::TestK(), std::nullopt);
  ASSERT_TRUE(g.ok()) << g.status();
  ASSERT_TRUE(g->found);
  EXPECT_EQ(g->best()->id, 109);
  EXPECT_EQ(g->searched_images, kViews);
  // Bad options and a null source.
  EXPECT_EQ(PlaceRecognizer::CreateFromSource(nullptr, options_).status().code(),
            absl::StatusCode::kInvalidArgument);
  PlaceRecognizerOptions o = options_;
  o.max_cell_level = -1;
  EXPECT_EQ(PlaceRecognizer::CreateFromSource(source_, o).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(PlaceRecognizerSourceTest, PrefetchBuildsTheNeighbouringCell) {
  options_.prefetch_m = 50;
  auto r = PlaceRecognizer::CreateFromSource(source_, options_);
  ASSERT_TRUE(r.ok());
  // x = 163: 37 m from the east side of [100, 200): the cell [200, 300) is built behind.
  auto a = (*r)->Recognize(Query(4), testing::TestK(), PlacePrior{{163, 50}, 60});
  ASSERT_TRUE(a.ok() && a->found);
  EXPECT_TRUE(a->index_built);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while ((*r)->cache_stats().prefetched == 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ((*r)->cache_stats().prefetched, 1u);  // east only: 50 m from north and south
  auto b = (*r)->Recognize(Query(6), testing::TestK(), PriorAt(6));  // x = 243
  ASSERT_TRUE(b.ok() && b->found);
  EXPECT_EQ(b->best()->id, 106);
  EXPECT_FALSE(b->index_built);
}

TEST_F(PlaceRecognizerSourceTest, EarlyExitAndVoteMatchesKeepTheAnswer) {
  PlaceRecognizerOptions exhaustive = options_;
  exhaustive.early_exit = false;
  exhaustive.fine_match_from_votes = false;
  auto fast = PlaceRecognizer::CreateFromSource(source_, options_);
  auto slow = PlaceRecognizer::CreateFromSource(source_, exhaustive);
  ASSERT_TRUE(fast.ok() && slow.ok());
  for (int i : {0, 5, 11}) {
    auto f = (*fast)->Recognize(Query(i), testing::TestK(), std::nullopt);
    auto s = (*slow)->Recognize(Query(i), testing::TestK(), std::nullopt);
    ASSERT_TRUE(f.ok() && s.ok());
    ASSERT_TRUE(f->found && s->found) << i;
    EXPECT_EQ(f->best()->id, 100 + i);
    EXPECT_EQ(s->best()->id, 100 + i);
    EXPECT_EQ(s->verified, static_cast<int>(s->candidates.size()));
    EXPECT_LT(f->verified, s->verified) << i;  // the wrong candidates skipped
    // Vote-derived matches: a stricter ratio test, most of the exhaustive inliers kept.
    EXPECT_GE(f->best()->inliers, 0.6 * s->best()->inliers) << i;
  }
}

}  // namespace
}  // namespace geoloc::streetview
