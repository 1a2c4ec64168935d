// Tests of the reference store: exact round-trips of every reference kind and of features,
// input checks, counts, coverage, and the R*Tree footprint query against brute force.
#include <algorithm>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "db/sqlite_database.h"
#include "gtest/gtest.h"

namespace geoloc {
namespace {

std::string AllBytes() {
  std::string bytes;
  for (int i = 0; i < 256; ++i) bytes.push_back(static_cast<char>(i));
  return bytes + bytes;
}

void ExpectBoxEq(const EnuBox& a, const EnuBox& b) {
  EXPECT_EQ(a.min_east_m, b.min_east_m);
  EXPECT_EQ(a.min_north_m, b.min_north_m);
  EXPECT_EQ(a.max_east_m, b.max_east_m);
  EXPECT_EQ(a.max_north_m, b.max_north_m);
}

class ReferencesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok()) << db.status();
    db_ = std::move(*db);
  }
  static OrthoTileRecord Tile(const std::string& name, EnuBox box) {
    OrthoTileRecord tile;
    tile.name = name;
    tile.crs = "EPSG:32632";
    tile.footprint = box;
    return tile;
  }
  static MarkerRecord Marker(int marker_id, EnuBox box) {
    MarkerRecord marker;
    marker.dictionary = "DICT_4X4_50";
    marker.marker_id = marker_id;
    marker.size_m = 0.5;
    marker.latitude_deg = 45;
    marker.longitude_deg = 7;
    marker.footprint = box;
    return marker;
  }
  std::unique_ptr<SqliteDatabase> db_;
};

TEST_F(ReferencesTest, OrthoTileRoundTrip) {
  OrthoTileRecord tile = Tile("ortho.tif#3_4", {-12.25, -7.5, 100.125, 33.0});
  const double gt[6] = {396512.123456789, 0.1000000000001, 1e-9, 5000123.987654321, -2e-9,
                        -0.0999999999999};
  std::copy(gt, gt + 6, tile.geotransform);
  tile.width_px = 1024;
  tile.height_px = 768;
  tile.image_png = AllBytes();
  auto id = db_->InsertOrthoTile(tile);
  ASSERT_TRUE(id.ok()) << id.status();
  auto read = db_->GetOrthoTile(*id);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->id, *id);
  EXPECT_EQ(read->name, tile.name);
  EXPECT_EQ(read->crs, tile.crs);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(read->geotransform[i], gt[i]) << i;
  EXPECT_EQ(read->width_px, 1024);
  EXPECT_EQ(read->height_px, 768);
  EXPECT_EQ(read->image_png, tile.image_png);
  ExpectBoxEq(read->footprint, tile.footprint);

  // Names are unique; the failed insert leaves no footprint behind.
  EXPECT_EQ(db_->InsertOrthoTile(tile).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(db_->QueryFootprints({-1e9, -1e9, 1e9, 1e9}, ReferenceKind::kUnspecified, 10)->size(),
            1u);
  EXPECT_EQ(db_->GetOrthoTile(*id + 1).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(ReferencesTest, StreetViewRoundTrip) {
  StreetViewRecord view;
  view.name = "sv_0001.jpg";
  view.latitude_deg = 45.0712345678901;
  view.longitude_deg = 7.6854321098765;
  view.height_m = 291.25;
  const double q[4] = {0.5, -0.5, 0.5, -0.5};
  std::copy(q, q + 4, view.enu_from_cam_q);
  view.fx_px = 1400.5;
  view.fy_px = 1401.25;
  view.cx_px = 960.1;
  view.cy_px = 540.2;
  view.width_px = 1920;
  view.height_px = 1080;
  view.image_jpeg = AllBytes();
  view.footprint = {1, 2, 3, 4};
  auto id = db_->InsertStreetView(view);
  ASSERT_TRUE(id.ok()) << id.status();
  auto read = db_->GetStreetView(*id);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->name, view.name);
  EXPECT_EQ(read->latitude_deg, view.latitude_deg);
  EXPECT_EQ(read->longitude_deg, view.longitude_deg);
  EXPECT_EQ(read->height_m, view.height_m);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(read->enu_from_cam_q[i], q[i]);
  EXPECT_EQ(read->fx_px, 1400.5);
  EXPECT_EQ(read->fy_px, 1401.25);
  EXPECT_EQ(read->cx_px, 960.1);
  EXPECT_EQ(read->cy_px, 540.2);
  EXPECT_EQ(read->width_px, 1920);
  EXPECT_EQ(read->height_px, 1080);
  EXPECT_EQ(read->image_jpeg, view.image_jpeg);
  ExpectBoxEq(read->footprint, view.footprint);

  view.latitude_deg = 90.5;
  EXPECT_EQ(db_->InsertStreetView(view).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ReferencesTest, LandmarkWithGcpsRoundTrip) {
  LandmarkRecord landmark;
  landmark.name = "mole_antonelliana";
  landmark.image_png = AllBytes();
  for (int i = 0; i < 5; ++i) {
    landmark.gcps.push_back({10.5 * i, 20.25 * i, 45.069 + i * 1e-6, 7.693 - i * 1e-6,
                             240.0 + i});
  }
  landmark.footprint = {-5, -5, 5, 5};
  auto id = db_->InsertLandmark(landmark);
  ASSERT_TRUE(id.ok()) << id.status();
  auto read = db_->GetLandmark(*id);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->name, landmark.name);
  EXPECT_EQ(read->image_png, landmark.image_png);
  ASSERT_EQ(read->gcps.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(read->gcps[i].u_px, landmark.gcps[i].u_px);
    EXPECT_EQ(read->gcps[i].v_px, landmark.gcps[i].v_px);
    EXPECT_EQ(read->gcps[i].latitude_deg, landmark.gcps[i].latitude_deg);
    EXPECT_EQ(read->gcps[i].longitude_deg, landmark.gcps[i].longitude_deg);
    EXPECT_EQ(read->gcps[i].height_m, landmark.gcps[i].height_m);
  }
  ExpectBoxEq(read->footprint, landmark.footprint);

  landmark.gcps[2].longitude_deg = 181;
  EXPECT_EQ(db_->InsertLandmark(landmark).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(db_->CountReferences()->landmarks, 1u);
}

TEST_F(ReferencesTest, MarkerRoundTripAndUniqueness) {
  MarkerRecord marker = Marker(17, {-0.25, -0.25, 0.25, 0.25});
  marker.size_m = 0.175;
  marker.height_m = 250.5;
  const double q[4] = {0.7071067811865476, 0.7071067811865476, 0, 0};
  std::copy(q, q + 4, marker.enu_from_marker_q);
  auto id = db_->InsertMarker(marker);
  ASSERT_TRUE(id.ok()) << id.status();
  auto read = db_->GetMarker(*id);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->dictionary, "DICT_4X4_50");
  EXPECT_EQ(read->marker_id, 17);
  EXPECT_EQ(read->size_m, 0.175);
  EXPECT_EQ(read->latitude_deg, 45);
  EXPECT_EQ(read->longitude_deg, 7);
  EXPECT_EQ(read->height_m, 250.5);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(read->enu_from_marker_q[i], q[i]);
  ExpectBoxEq(read->footprint, marker.footprint);

  EXPECT_EQ(db_->InsertMarker(marker).status().code(), absl::StatusCode::kAlreadyExists);
  marker.dictionary = "DICT_5X5_100";
  EXPECT_TRUE(db_->InsertMarker(marker).ok());  // same id in another dictionary
  marker.marker_id = 3;
  marker.size_m = 0;
  EXPECT_EQ(db_->InsertMarker(marker).status().code(), absl::StatusCode::kInvalidArgument);
  marker.size_m = 1;
  marker.footprint = {1, 0, 0, 1};  // min_east > max_east
  EXPECT_EQ(db_->InsertMarker(marker).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(db_->CountReferences()->markers, 2u);
}

TEST_F(ReferencesTest, FeaturesRoundTripExactBlobs) {
  auto tile_id = db_->InsertOrthoTile(Tile("t", {0, 0, 1, 1}));
  ASSERT_TRUE(tile_id.ok());
  FeatureRecord features;
  features.kind = ReferenceKind::kOrthoTile;
  features.reference_id = *tile_id;
  features.detector = "SIFT";
  features.params = "{\"nfeatures\": 2000}";
  features.count = 32;
  features.descriptor_bytes = 128;
  std::mt19937 rng(7);
  for (int i = 0; i < 32 * 16; ++i) features.keypoints.push_back(static_cast<char>(rng()));
  for (int i = 0; i < 32 * 128; ++i) features.descriptors.push_back(static_cast<char>(rng()));
  ASSERT_TRUE(db_->InsertFeatures(features).ok());
  auto read = db_->GetFeatures(ReferenceKind::kOrthoTile, *tile_id, "SIFT");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->kind, ReferenceKind::kOrthoTile);
  EXPECT_EQ(read->reference_id, *tile_id);
  EXPECT_EQ(read->detector, "SIFT");
  EXPECT_EQ(read->params, features.params);
  EXPECT_EQ(read->count, 32);
  EXPECT_EQ(read->descriptor_bytes, 128);
  EXPECT_EQ(read->keypoints, features.keypoints);
  EXPECT_EQ(read->descriptors, features.descriptors);

  EXPECT_EQ(db_->InsertFeatures(features).code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(db_->GetFeatures(ReferenceKind::kOrthoTile, *tile_id, "ORB").status().code(),
            absl::StatusCode::kNotFound);
  FeatureRecord orb = features;
  orb.detector = "ORB";
  orb.descriptor_bytes = 32;  // descriptors blob no longer count * 32 bytes
  EXPECT_EQ(db_->InsertFeatures(orb).code(), absl::StatusCode::kInvalidArgument);
  orb.descriptors.resize(32 * 32);
  EXPECT_TRUE(db_->InsertFeatures(orb).ok());
  orb.keypoints.pop_back();
  EXPECT_EQ(db_->InsertFeatures(orb).code(), absl::StatusCode::kInvalidArgument);
  FeatureRecord orphan = features;
  orphan.reference_id = *tile_id + 100;
  EXPECT_EQ(db_->InsertFeatures(orphan).code(), absl::StatusCode::kNotFound);
  orphan.kind = ReferenceKind::kUnspecified;
  EXPECT_EQ(db_->InsertFeatures(orphan).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ReferencesTest, CountsAndCoveragePerKind) {
  EXPECT_TRUE(db_->CoveragePerKind()->empty());
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("a", {0, 0, 10, 10})).ok());
  ASSERT_TRUE(db_->InsertOrthoTile(Tile("b", {-20, 5, -10, 30})).ok());
  ASSERT_TRUE(db_->InsertMarker(Marker(1, {100, 200, 101, 201})).ok());
  ReferenceCounts counts = *db_->CountReferences();
  EXPECT_EQ(counts.ortho_tiles, 2u);
  EXPECT_EQ(counts.street_views, 0u);
  EXPECT_EQ(counts.landmarks, 0u);
  EXPECT_EQ(counts.markers, 1u);
  auto coverage = db_->CoveragePerKind();
  ASSERT_TRUE(coverage.ok()) << coverage.status();
  ASSERT_EQ(coverage->size(), 2u);
  EXPECT_EQ((*coverage)[0].kind, ReferenceKind::kOrthoTile);
  EXPECT_EQ((*coverage)[0].id, 0);
  EXPECT_EQ((*coverage)[0].name, "ortho_tiles");
  ExpectBoxEq((*coverage)[0].footprint, {-20, 0, 10, 30});
  EXPECT_EQ((*coverage)[1].kind, ReferenceKind::kMarker);
  EXPECT_EQ((*coverage)[1].name, "markers");
  ExpectBoxEq((*coverage)[1].footprint, {100, 200, 101, 201});
}

TEST_F(ReferencesTest, QueryFootprintsMatchesBruteForce) {
  struct Ref { ReferenceKind kind; int64_t id; std::string name; EnuBox box; };
  std::vector<Ref> refs;
  std::mt19937 rng(20240501);
  std::uniform_real_distribution<double> centre(-2000, 2000), half(0.1, 150);
  for (int i = 0; i < 200; ++i) {
    double e = centre(rng), n = centre(rng), he = half(rng), hn = half(rng);
    EnuBox box{e - he, n - hn, e + he, n + hn};
    ReferenceKind kind = static_cast<ReferenceKind>(1 + i % 4);
    std::string name = "ref" + std::to_string(i);
    absl::StatusOr<int64_t> id;
    switch (kind) {
      case ReferenceKind::kOrthoTile: id = db_->InsertOrthoTile(Tile(name, box)); break;
      case ReferenceKind::kStreetView: {
        StreetViewRecord view;
        view.name = name;
        view.footprint = box;
        id = db_->InsertStreetView(view);
        break;
      }
      case ReferenceKind::kLandmark: {
        LandmarkRecord landmark;
        landmark.name = name;
        landmark.footprint = box;
        id = db_->InsertLandmark(landmark);
        break;
      }
      default:
        id = db_->InsertMarker(Marker(i, box));
        name = "DICT_4X4_50:" + std::to_string(i);
    }
    ASSERT_TRUE(id.ok()) << id.status();
    refs.push_back({kind, *id, name, box});
  }
  auto intersects = [](const EnuBox& a, const EnuBox& b) {
    return a.max_east_m >= b.min_east_m && a.min_east_m <= b.max_east_m &&
           a.max_north_m >= b.min_north_m && a.min_north_m <= b.max_north_m;
  };
  for (int q = 0; q < 60; ++q) {
    double e = centre(rng), n = centre(rng), he = half(rng) * 3, hn = half(rng) * 3;
    EnuBox query{e - he, n - hn, e + he, n + hn};
    if (q % 10 == 0) {  // touching an edge exactly counts as intersecting
      const EnuBox& target = refs[q].box;
      query = {target.max_east_m, target.min_north_m, target.max_east_m + 50, target.max_north_m};
    }
    ReferenceKind kind = static_cast<ReferenceKind>(q % 5);  // 0 = all kinds
    std::vector<std::tuple<int, int64_t, std::string>> expected;
    for (const Ref& ref : refs) {
      if ((kind == ReferenceKind::kUnspecified || ref.kind == kind) &&
          intersects(ref.box, query)) {
        expected.emplace_back(static_cast<int>(ref.kind), ref.id, ref.name);
      }
    }
    std::sort(expected.begin(), expected.end());
    auto result = db_->QueryFootprints(query, kind, 1000);
    ASSERT_TRUE(result.ok()) << result.status();
    std::vector<std::tuple<int, int64_t, std::string>> got;
    for (const ReferenceFootprint& f : *result) {
      got.emplace_back(static_cast<int>(f.kind), f.id, f.name);
      const Ref& ref = *std::find_if(refs.begin(), refs.end(), [&](const Ref& r) {
        return r.kind == f.kind && r.id == f.id;
      });
      ExpectBoxEq(f.footprint, ref.box);
    }
    EXPECT_EQ(got, expected) << "query " << q;
    if (q % 10 == 0) EXPECT_FALSE(expected.empty());
    if (expected.size() > 2) {
      auto limited = db_->QueryFootprints(query, kind, 2);
      ASSERT_TRUE(limited.ok());
      ASSERT_EQ(limited->size(), 2u);
      EXPECT_EQ((*limited)[1].id, std::get<1>(expected[1]));
    }
  }
  EXPECT_TRUE(db_->QueryFootprints({-1e9, -1e9, 1e9, 1e9}, ReferenceKind::kUnspecified, 0)
                  ->empty());
  EXPECT_EQ(db_->QueryFootprints({-1e9, -1e9, 1e9, 1e9}, ReferenceKind::kUnspecified, 1000)
                ->size(),
            200u);
  EXPECT_EQ(db_->QueryFootprints({1, 0, 0, 1}, ReferenceKind::kUnspecified, 10).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(db_->QueryFootprints({0, 0, 1, 1}, static_cast<ReferenceKind>(9), 10).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc
