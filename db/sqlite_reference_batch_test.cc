// Tests of ReferenceBatch (atomic multi-insert with rollback, nested inserts, delete by prefix)
// and DEM tiles (round trip, input checks, range query).
#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "db/sqlite_database.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

OrthoTileRecord Tile(const std::string& name, double east) {
  OrthoTileRecord tile;
  tile.name = name;
  tile.crs = "EPSG:32632";
  tile.width_px = 2;
  tile.height_px = 2;
  tile.image_png = "png";
  tile.footprint = {east, 0, east + 10, 10};
  return tile;
}

DemTileRecord Dem(const std::string& name, EnuBox box, int w = 3, int h = 2) {
  DemTileRecord tile;
  tile.name = name;
  tile.crs = "EPSG:32632";
  tile.width_px = w;
  tile.height_px = h;
  std::vector<float> heights(w * h);
  for (int i = 0; i < w * h; ++i) heights[i] = 400.25f + i;
  heights[1] = std::nanf("");
  tile.heights.assign(reinterpret_cast<const char*>(heights.data()), heights.size() * 4);
  tile.footprint = box;
  return tile;
}

FeatureRecord Features(int64_t reference_id) {
  FeatureRecord features;
  features.kind = ReferenceKind::kOrthoTile;
  features.reference_id = reference_id;
  features.detector = "SIFT";
  features.count = 1;
  features.keypoints = std::string(16, '\1');
  features.descriptors = std::string(128, '\2');
  features.descriptor_bytes = 128;
  return features;
}

class ReferenceBatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok()) << db.status();
    db_ = std::move(*db);
  }
  uint64_t OrthoCount() { return db_->CountReferences()->ortho_tiles; }
  std::unique_ptr<SqliteDatabase> db_;
};

TEST_F(ReferenceBatchTest, CommitWritesEverything) {
  auto batch = db_->BeginReferenceBatch();
  ASSERT_TRUE(batch.ok()) << batch.status();
  auto a = (*batch)->InsertOrthoTile(Tile("f.tif/r0_c0", 0));
  auto b = (*batch)->InsertOrthoTile(Tile("f.tif/r0_c1", 10));
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE((*batch)->InsertFeatures(Features(*a)).ok());
  ASSERT_TRUE((*batch)->InsertDemTile(Dem("dem.tif/r0_c0", {0, 0, 20, 10})).ok());
  ASSERT_TRUE((*batch)->Commit().ok());
  EXPECT_FALSE((*batch)->InsertOrthoTile(Tile("late", 0)).ok());  // committed: closed
  batch->reset();
  EXPECT_EQ(OrthoCount(), 2u);
  EXPECT_EQ(db_->CountReferences()->dem_tiles, 1u);
  EXPECT_TRUE(db_->GetFeatures(ReferenceKind::kOrthoTile, *a, "SIFT").ok());
  auto found = db_->QueryFootprints({5, 5, 15, 6}, ReferenceKind::kOrthoTile, 10);
  ASSERT_TRUE(found.ok());
  EXPECT_EQ(found->size(), 2u);
}

TEST_F(ReferenceBatchTest, DestroyWithoutCommitRollsBackAll) {
  {
    auto batch = db_->BeginReferenceBatch();
    ASSERT_TRUE(batch.ok());
    ASSERT_TRUE((*batch)->InsertOrthoTile(Tile("f.tif/r0_c0", 0)).ok());
    ASSERT_TRUE((*batch)->InsertDemTile(Dem("dem.tif/r0_c0", {0, 0, 20, 10})).ok());
  }
  EXPECT_EQ(OrthoCount(), 0u);
  EXPECT_EQ(db_->CountReferences()->dem_tiles, 0u);
  EXPECT_TRUE(
      db_->QueryFootprints({-100, -100, 100, 100}, ReferenceKind::kUnspecified, 10)->empty());
}

TEST_F(ReferenceBatchTest, FailedInsertInsideBatchKeepsEarlierRowsOfTheBatch) {
  auto batch = db_->BeginReferenceBatch();
  ASSERT_TRUE(batch.ok());
  ASSERT_TRUE((*batch)->InsertOrthoTile(Tile("a", 0)).ok());
  // Duplicate name: the nested savepoint rolls back only this insert.
  auto duplicate = (*batch)->InsertOrthoTile(Tile("a", 50));
  EXPECT_EQ(duplicate.status().code(), absl::StatusCode::kAlreadyExists);
  ASSERT_TRUE((*batch)->InsertOrthoTile(Tile("b", 20)).ok());
  ASSERT_TRUE((*batch)->Commit().ok());
  batch->reset();
  EXPECT_EQ(OrthoCount(), 2u);
  // The footprint of the failed insert never reached the index.
  EXPECT_TRUE(db_->QueryFootprints({49, 0, 61, 10}, ReferenceKind::kOrthoTile, 10)->empty());
}

TEST_F(ReferenceBatchTest, DeleteByPrefixRemovesTilesFootprintsAndFeatures) {
  auto first = db_->InsertOrthoTile(Tile("f.tif/r0_c0", 0));
  ASSERT_TRUE(first.ok());
  ASSERT_TRUE(db_->InsertFeatures(Features(*first)).ok());
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("f.tif/r0_c1", 10)).ok());
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("f_tif/r0_c0", 20)).ok());  // '_' is not a wildcard
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("g.tif/r0_c0", 30)).ok());
  auto batch = db_->BeginReferenceBatch();
  ASSERT_TRUE(batch.ok());
  auto deleted = (*batch)->DeleteOrthoTilesByPrefix("f.tif/");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 2);
  EXPECT_FALSE((*batch)->DeleteOrthoTilesByPrefix("").ok());
  ASSERT_TRUE((*batch)->Commit().ok());
  batch->reset();
  EXPECT_EQ(OrthoCount(), 2u);
  EXPECT_EQ(db_->GetFeatures(ReferenceKind::kOrthoTile, *first, "SIFT").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_TRUE(db_->QueryFootprints({0, 0, 15, 10}, ReferenceKind::kOrthoTile, 10)->empty());
}

TEST_F(ReferenceBatchTest, OtherThreadsWaitForTheBatch) {
  auto batch = db_->BeginReferenceBatch();
  ASSERT_TRUE(batch.ok());
  ASSERT_TRUE((*batch)->InsertOrthoTile(Tile("a", 0)).ok());
  uint64_t seen = 99;
  std::thread reader([&] { seen = OrthoCount(); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE((*batch)->Commit().ok());  // releases the lock; the reader sees the commit
  reader.join();
  EXPECT_EQ(seen, 1u);
}

TEST_F(ReferenceBatchTest, DemTileRoundTripAndRangeQuery) {
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("unrelated", 0)).ok());
  auto batch = db_->BeginReferenceBatch();
  ASSERT_TRUE(batch.ok());
  DemTileRecord dem = Dem("dem.tif/r0_c0", {-10.5, -20.25, 30, 40});
  const double gt[6] = {396512.5, 2, 0, 5000123.25, 0, -2};
  std::copy(gt, gt + 6, dem.geotransform);
  ASSERT_TRUE((*batch)->InsertDemTile(dem).ok());
  ASSERT_TRUE((*batch)->InsertDemTile(Dem("dem.tif/r0_c1", {30, -20.25, 70, 40})).ok());
  EXPECT_EQ((*batch)->InsertDemTile(dem).status().code(), absl::StatusCode::kAlreadyExists);
  DemTileRecord short_blob = Dem("bad", {0, 0, 1, 1});
  short_blob.heights.pop_back();
  EXPECT_EQ((*batch)->InsertDemTile(short_blob).status().code(),
            absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE((*batch)->Commit().ok());
  batch->reset();

  auto west = db_->QueryDemTiles({-100, -100, 0, 0}, 10);
  ASSERT_TRUE(west.ok()) << west.status();
  ASSERT_EQ(west->size(), 1u);
  const DemTileRecord& got = (*west)[0];
  EXPECT_EQ(got.name, dem.name);
  EXPECT_EQ(got.crs, dem.crs);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(got.geotransform[i], gt[i]);
  EXPECT_EQ(got.width_px, 3);
  EXPECT_EQ(got.height_px, 2);
  EXPECT_EQ(got.heights, dem.heights);  // NaN bytes preserved
  EXPECT_EQ(got.footprint.min_north_m, -20.25);
  EXPECT_EQ(db_->QueryDemTiles({29, 0, 31, 1}, 10)->size(), 2u);  // touching counts
  EXPECT_EQ(db_->QueryDemTiles({29, 0, 31, 1}, 1)->size(), 1u);
  EXPECT_TRUE(db_->QueryDemTiles({100, 100, 200, 200}, 10)->empty());
  EXPECT_FALSE(db_->QueryDemTiles({1, 0, 0, 1}, 10).ok());
}

TEST_F(ReferenceBatchTest, ReadOnlyStoreRefusesBatch) {
  const std::string path = ::testing::TempDir() + "/batch_read_only.sqlite";
  std::remove(path.c_str());
  {
    DatabaseOptions create;
    create.create_if_missing = true;
    ASSERT_TRUE(SqliteDatabase::Open(path, create).ok());
  }
  DatabaseOptions read_only;
  read_only.read_only = true;
  auto db = SqliteDatabase::Open(path, read_only);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ((*db)->BeginReferenceBatch().status().code(), absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace geoloc
