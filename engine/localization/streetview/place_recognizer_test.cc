// Place recognition on synthetic facades: each query is one database facade seen from a camera
// raised 12 m and pitched down 45 deg (air-ground), darker and noisy; the recognizer must return
// that facade, in global mode and with a geographic prior, and the prior must prune.
#include "engine/localization/streetview/place_recognizer.h"

#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "engine/localization/streetview/plain_baseline.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc::streetview {
namespace {

constexpr int kImages = 10;

class PlaceRecognizerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    VirtualViewOptions db_views;  // the database with the same three views
    for (int i = 0; i < kImages; ++i) {
      StreetViewEntry e;
      e.id = 100 + i;
      e.position_enu = cv::Point2d(40.0 * i, 0);  // one every 40 m along a street
      auto f = ExtractViewFeatures(testing::Facade(i), testing::TestK(), db_views);
      ASSERT_TRUE(f.ok()) << f.status();
      e.features = *f;
      entries_->push_back(e);
    }
    auto r = PlaceRecognizer::Create(*entries_, PlaceRecognizerOptions());
    ASSERT_TRUE(r.ok()) << r.status();
    recognizer_ = r->release();
  }
  static void TearDownTestSuite() {
    delete recognizer_;
    recognizer_ = nullptr;
  }
  static cv::Mat Query(int i) {
    return testing::QueryImage(testing::Facade(i), testing::AirGroundHomography(20, 12, 45),
                               1000 + i);
  }
  static std::vector<StreetViewEntry>* entries_;
  static PlaceRecognizer* recognizer_;
};
std::vector<StreetViewEntry>* PlaceRecognizerTest::entries_ = new std::vector<StreetViewEntry>;
PlaceRecognizer* PlaceRecognizerTest::recognizer_ = nullptr;

TEST_F(PlaceRecognizerTest, GlobalModeRetrievesTheRightFacade) {
  for (int i : {0, 3, 7}) {
    auto r = recognizer_->Recognize(Query(i), testing::TestK(), std::nullopt);
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_TRUE(r->found) << "query " << i;
    EXPECT_EQ(r->best()->id, 100 + i);
    EXPECT_GE(r->best()->inliers, 40);
    EXPECT_EQ(r->searched_images, kImages);
    ASSERT_LE(r->candidates.size(), 5u);
    // Verified correspondences obey the true homography (reference -> query).
    const cv::Matx33d H = testing::AirGroundHomography(20, 12, 45);
    int close = 0;
    for (size_t k = 0; k < r->best()->query_px.size(); ++k) {
      const cv::Point2f& p = r->best()->reference_px[k];
      const cv::Vec3d q = H * cv::Vec3d(p.x, p.y, 1);
      if (cv::norm(cv::Point2d(q[0] / q[2], q[1] / q[2]) -
                   cv::Point2d(r->best()->query_px[k])) < 3.0) {
        ++close;
      }
    }
    EXPECT_GE(close, 0.9 * r->best()->inliers);
    // The runner-up (a different facade) is not verified.
    if (r->candidates.size() > 1) EXPECT_LT(r->candidates[1].inliers, 20);
  }
}

TEST_F(PlaceRecognizerTest, HistogramVotingPutsTheRightFacadeFirst) {
  PlaceRecognizerOptions o;
  o.candidates = 1;  // only the histogram's top image is verified
  auto one = PlaceRecognizer::Create(*entries_, o);
  ASSERT_TRUE(one.ok());
  auto r = (*one)->Recognize(Query(5), testing::TestK(), std::nullopt);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->candidates.size(), 1u);
  EXPECT_EQ(r->candidates[0].id, 105);
  EXPECT_TRUE(r->found);
}

TEST_F(PlaceRecognizerTest, PriorModeSearchesOnlyInsideTheRadius) {
  // Around the right facade: found, with only the images inside 50 m searched.
  auto near = recognizer_->Recognize(Query(4), testing::TestK(), PlacePrior{{165, 0}, 50});
  ASSERT_TRUE(near.ok()) << near.status();
  EXPECT_EQ(near->searched_images, 3);  // 120, 160 and 200 m
  ASSERT_TRUE(near->found);
  EXPECT_EQ(near->best()->id, 104);
  // A prior far from it: the facade is never a candidate and nothing wrong is verified.
  auto far = recognizer_->Recognize(Query(4), testing::TestK(), PlacePrior{{360, 0}, 50});
  ASSERT_TRUE(far.ok());
  for (const PlaceCandidate& c : far->candidates) EXPECT_NE(c.id, 104);
  EXPECT_FALSE(far->found);
  // Excluded: the same.
  auto excluded = recognizer_->Recognize(Query(4), testing::TestK(), std::nullopt, 104);
  ASSERT_TRUE(excluded.ok());
  EXPECT_FALSE(excluded->found);
  EXPECT_EQ(excluded->searched_images, kImages - 1);
  // A prior wider than the cell margin uses the global index and still prunes.
  auto wide = recognizer_->Recognize(Query(4), testing::TestK(), PlacePrior{{160, 0}, 300});
  ASSERT_TRUE(wide.ok());
  ASSERT_TRUE(wide->found);
  EXPECT_EQ(wide->best()->id, 104);
}

TEST_F(PlaceRecognizerTest, DeterministicAndRejectsBadInput) {
  auto a = recognizer_->Recognize(Query(2), testing::TestK(), std::nullopt);
  auto b = recognizer_->Recognize(Query(2), testing::TestK(), std::nullopt);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->candidates.size(), b->candidates.size());
  for (size_t i = 0; i < a->candidates.size(); ++i) {
    EXPECT_EQ(a->candidates[i].id, b->candidates[i].id);
    EXPECT_EQ(a->candidates[i].inliers, b->candidates[i].inliers);
    EXPECT_EQ(a->candidates[i].votes, b->candidates[i].votes);
  }
  EXPECT_EQ(recognizer_->Recognize(Query(2), testing::TestK(), PlacePrior{{0, 0}, 0})
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<StreetViewEntry> dup = {(*entries_)[0], (*entries_)[0]};
  EXPECT_EQ(PlaceRecognizer::Create(dup, PlaceRecognizerOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);
  PlaceRecognizerOptions bad;
  bad.candidates = 0;
  EXPECT_EQ(PlaceRecognizer::Create(*entries_, bad).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// At a steep air-ground angle the virtual views verify more of the right facade than the
// original view alone (the reason seed 000 simulates them).
TEST_F(PlaceRecognizerTest, VirtualViewsHelpAtASteepAngle) {
  const cv::Mat query = testing::QueryImage(testing::Facade(6),
                                            testing::AirGroundHomography(20, 18, 60), 77);
  auto with_views = recognizer_->Recognize(query, testing::TestK(), std::nullopt);
  PlaceRecognizerOptions o;
  o.query_views.tilts_deg = {0};
  auto plain = PlaceRecognizer::Create(*entries_, o);
  ASSERT_TRUE(plain.ok());
  auto without = (*plain)->Recognize(query, testing::TestK(), std::nullopt);
  ASSERT_TRUE(with_views.ok() && without.ok());
  auto inliers_of = [](const PlaceRecognition& r) {
    for (const PlaceCandidate& c : r.candidates) {
      if (c.id == 106) return c.inliers;
    }
    return 0;
  };
  std::printf("steep query: inliers with views %d, without %d\n", inliers_of(*with_views),
              inliers_of(*without));
  ASSERT_TRUE(with_views->found);
  EXPECT_EQ(with_views->best()->id, 106);
  EXPECT_GT(inliers_of(*with_views), inliers_of(*without));
}

TEST_F(PlaceRecognizerTest, PlainBaselineFindsTheEasyCase) {
  std::vector<PlainEntry> db;
  FeatureOptions fo;
  for (int i = 0; i < 4; ++i) {
    auto f = ExtractFeatures(testing::Facade(i), fo);
    ASSERT_TRUE(f.ok());
    db.push_back({100 + i, *f});
  }
  // A mild viewpoint change (2 m up, 8 deg down) is within plain SIFT's reach.
  auto q = ExtractFeatures(
      testing::QueryImage(testing::Facade(2), testing::AirGroundHomography(20, 2, 8), 5), fo);
  ASSERT_TRUE(q.ok());
  auto r = PlainRetrieve(*q, db, PlainBaselineOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->best_id, 102);
  EXPECT_GE(r->best_inliers, 40);
}

// split_votes: a query whose features are half generic (the same detail in five database
// images, e.g. road marks) and half distinctive (one image): counting one vote per image puts a
// generic image first; splitting each feature's vote among the images it votes for puts the
// distinctive one first.
TEST(PlaceRecognizerVotingTest, SplitVotesFavourDistinctiveFeatures) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 120);
  auto random_rows = [&](int n) {
    cv::Mat m(n, 128, CV_8U);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < 128; ++c) m.at<uchar>(r, c) = static_cast<uchar>(byte(rng));
    return m;
  };
  auto noisy = [&](const cv::Mat& m) {
    cv::Mat out = m.clone();
    std::uniform_int_distribution<int> d(-3, 3);
    for (int r = 0; r < out.rows; ++r)
      for (int c = 0; c < 128; ++c)
        out.at<uchar>(r, c) = cv::saturate_cast<uchar>(out.at<uchar>(r, c) + d(rng));
    return out;
  };
  auto features = [](const cv::Mat& rows) {
    ViewFeatures f;
    f.descriptors = rows;
    f.views = {VirtualView{}};
    for (int r = 0; r < rows.rows; ++r) {
      f.keypoints.emplace_back(cv::Point2f(static_cast<float>(r % 40) * 10, static_cast<float>(r / 40) * 10), 4.f);
      f.view.push_back(0);
    }
    return f;
  };
  const cv::Mat distinct = random_rows(30), generic = random_rows(60);
  std::vector<StreetViewEntry> db;
  StreetViewEntry one;
  one.id = 1;
  one.features = features(distinct);
  db.push_back(one);
  for (int i = 2; i <= 6; ++i) {
    StreetViewEntry e;
    e.id = i;
    e.position_enu = cv::Point2d(10.0 * i, 0);
    cv::Mat rows;
    cv::vconcat(noisy(generic), random_rows(30), rows);
    e.features = features(rows);
    db.push_back(e);
  }
  cv::Mat query_rows;
  cv::vconcat(noisy(distinct), noisy(generic), query_rows);
  const ViewFeatures query = features(query_rows);
  for (bool split : {false, true}) {
    PlaceRecognizerOptions o;
    o.split_votes = split;
    o.candidates = 6;
    o.early_exit = false;
    auto r = PlaceRecognizer::Create(db, o);
    ASSERT_TRUE(r.ok()) << r.status();
    auto rec = (*r)->RecognizeFeatures(query, std::nullopt);
    ASSERT_TRUE(rec.ok()) << rec.status();
    ASSERT_EQ(rec->candidates.size(), 6u);
    int votes_one = 0, votes_generic = 0;
    for (const PlaceCandidate& c : rec->candidates) {
      if (c.id == 1) votes_one = c.votes;
      else votes_generic = std::max(votes_generic, c.votes);
    }
    // Counting: up to 60 votes for a generic image against 30; split: at most 60 / 5 = 12 plus
    // the near-misses of the distinctive features.
    EXPECT_GE(votes_one, 28) << split;
    if (split) {
      EXPECT_LT(votes_generic, 20);
      EXPECT_GT(votes_one, votes_generic);
    } else {
      EXPECT_GT(votes_generic, votes_one);
    }
  }
}

}  // namespace
}  // namespace geoloc::streetview
