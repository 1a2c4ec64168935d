// Templates from the map: landmarks imported into a real SQLite store come back through the
// ReferenceStore interface with their stored AKAZE features and GCPs in ENU (the prior's
// footprint box selects only the landmarks under it; no prior gives all), and a template loaded
// this way is recognized and georeferences a view to the truth.
#include "engine/localization/landmarks/landmark_template.h"

#include <gtest/gtest.h>

#include "db/importers/landmark_importer.h"
#include "db/sqlite_database.h"
#include "engine/localization/landmarks/landmark_georeferencer.h"
#include "engine/localization/landmarks/landmark_scene_test_util.h"

namespace geoloc {
namespace {

TEST(LandmarkTemplate, LoadFromStoreByPriorAndRecognize) {
  const testing::LandmarkScene scene = testing::MakeLandmarkScene(2000, 1600, 31);
  auto db = SqliteDatabase::Open(":memory:", {});
  ASSERT_TRUE(db.ok());
  MapMeta meta;
  meta.origin_latitude_deg = scene.frame.origin().latitude_deg;
  meta.origin_longitude_deg = scene.frame.origin().longitude_deg;
  meta.origin_height_m = scene.frame.origin().height_m;
  meta.crs = "EPSG:32735";
  ASSERT_TRUE((*db)->InitMap(meta).ok());
  const cv::Rect rects[3] = {{900, 700, 240, 200}, {100, 100, 240, 200}, {1600, 1300, 240, 200}};
  for (int i = 0; i < 3; ++i) {
    cv::Mat image;
    const LandmarkRecord r = scene.Template(rects[i], "lm" + std::to_string(i), &image);
    auto report = ImportLandmark(db->get(), scene.frame, image, cv::Mat(), r.gcps, r.name,
                                 LandmarkImportOptions());
    ASSERT_TRUE(report.ok()) << report.status();
  }
  LandmarkRecognizerOptions options;
  auto all = LoadLandmarkTemplates(db->get(), std::nullopt, 100, options.features);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->size(), 3u);
  // Prior: 150 m around the first landmark's centre.
  const Eigen::Vector2d c = scene.EnuOfScenePx({1020, 800});
  auto near = LoadLandmarkTemplates(
      db->get(), EnuBox{c.x() - 150, c.y() - 150, c.x() + 150, c.y() + 150}, 100,
      options.features);
  ASSERT_TRUE(near.ok());
  ASSERT_EQ(near->size(), 1u);
  const LandmarkTemplate& t = near->front();
  EXPECT_EQ(t.name, "lm0");
  EXPECT_GT(t.keypoints.size(), 50u);
  EXPECT_EQ(t.descriptors.rows, static_cast<int>(t.keypoints.size()));
  EXPECT_NEAR(t.gsd_m, 1.0, 1e-3);
  EXPECT_LT((t.gcp_enu[4].head<2>() - scene.EnuOfScenePx({1019.5, 799.5})).norm(), 1e-3);
  const testing::NadirView view = testing::MakeNadirView(scene, c, 450, 60, 500);
  auto q = MakeLandmarkQuery(view.bgr, options);
  ASSERT_TRUE(q.ok());
  auto matches = RecognizeLandmarks(*q, *all, options);
  ASSERT_TRUE(matches.ok());
  ASSERT_TRUE(matches->front().recognized()) << matches->front().reason;
  EXPECT_EQ(matches->front().name, "lm0");
  // Verification stops at a sure recognition; without the early exit the other is refused.
  LandmarkRecognizerOptions every = options;
  every.accept_edge_correlation = 2;
  auto all_verified = RecognizeLandmarks(*q, *all, every);
  ASSERT_TRUE(all_verified.ok());
  ASSERT_EQ(all_verified->size(), 3u);
  EXPECT_EQ(all_verified->front().name, "lm0");
  EXPECT_FALSE((*all_verified)[1].recognized());
  EXPECT_FALSE((*all_verified)[2].recognized());
  const LandmarkTemplate& chosen = (*all)[0].name == "lm0" ? (*all)[0] : t;
  auto g = GeoreferenceFrame(matches->front(), chosen, view.bgr.size(),
                             LandmarkGeoreferenceOptions());
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_LT((g->centre_enu - c).norm(), 0.6);
}

}  // namespace
}  // namespace geoloc
