// Recognition on synthetic pairs with a known transform (affine and homography recovered within
// a pixel bound), the seed's edge-correlation guard calibrated on wrong pairs (true and false
// score distributions printed; the threshold must separate them), look-alike decoys (other
// regions of the same texture) refused, and the shortlist vote over many candidates.
#include "engine/localization/landmarks/landmark_recognizer.h"

#include <algorithm>
#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "engine/localization/landmarks/landmark_scene_test_util.h"

namespace geoloc {
namespace {

using testing::LandmarkScene;
using testing::MakeLandmarkScene;
using testing::MakeNadirView;
using testing::NadirView;

class LandmarkRecognizerTest : public ::testing::Test {
 protected:
  void SetUp() override { scene_ = MakeLandmarkScene(2000, 1600, 11); }

  LandmarkTemplate Template(const cv::Rect& rect, int64_t id) {
    cv::Mat image;
    LandmarkRecord record = scene_.Template(rect, "lm" + std::to_string(id), &image);
    record.id = id;
    auto t = MakeLandmarkTemplate(record, image, scene_.frame, options_.features);
    EXPECT_TRUE(t.ok()) << t.status();
    return *t;
  }
  // Max corner transfer error (query px) of a match against the truth.
  static double CornerError(const LandmarkMatch& m, const Eigen::Matrix3d& truth, cv::Size size) {
    double worst = 0;
    for (const Eigen::Vector2d c : {Eigen::Vector2d(0, 0), Eigen::Vector2d(size.width, 0),
                                    Eigen::Vector2d(size.width, size.height),
                                    Eigen::Vector2d(0, size.height)}) {
      const Eigen::Vector2d a = (m.query_from_template * c.homogeneous()).hnormalized();
      const Eigen::Vector2d b = (truth * c.homogeneous()).hnormalized();
      worst = std::max(worst, (a - b).norm());
    }
    return worst;
  }
  static Eigen::Matrix3d Shift(const cv::Rect& r) {
    Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
    s(0, 2) = r.x;
    s(1, 2) = r.y;
    return s;
  }

  LandmarkScene scene_;
  LandmarkRecognizerOptions options_;
};

TEST_F(LandmarkRecognizerTest, RecoversKnownAffine) {
  const cv::Rect rect(880, 700, 240, 200);
  const LandmarkTemplate t = Template(rect, 1);
  // A nadir view rotated 35 deg at 0.8 m/px: template -> query is a similarity (affine).
  const Eigen::Vector2d centre = scene_.EnuOfScenePx({1000, 800}) + Eigen::Vector2d(40, -25);
  const NadirView view = MakeNadirView(scene_, centre, 400, 35, 500);
  auto q = MakeLandmarkQuery(view.bgr, options_);
  ASSERT_TRUE(q.ok()) << q.status();
  auto m = RecognizeLandmark(*q, t, options_);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_TRUE(m->recognized()) << m->reason;
  const double err = CornerError(*m, view.query_from_scene * Shift(rect), rect.size());
  std::printf("affine: %d inliers of %d, edge %.3f, corner error measured %.2f px (bound 1.5)\n",
              m->inliers, m->matches, m->edge_correlation, err);
  EXPECT_LT(err, 1.5);
  EXPECT_LT(m->log_nfa, -20);
  // Seeded: the same query and template give the same answer, features included.
  for (int i = 0; i < 10; ++i) {
    auto q2 = MakeLandmarkQuery(view.bgr, options_);
    ASSERT_TRUE(q2.ok());
    auto again = RecognizeLandmark(*q2, t, options_);
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(q2->keypoints.size(), q->keypoints.size());
    EXPECT_EQ(again->status, m->status) << again->reason;
    EXPECT_EQ(again->inliers, m->inliers);
    EXPECT_EQ(again->edge_correlation, m->edge_correlation);  // the template is never modified
    EXPECT_LT((again->query_from_template - m->query_from_template).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST_F(LandmarkRecognizerTest, RecoversHomographyOption) {
  const cv::Rect rect(900, 720, 220, 200);
  const LandmarkTemplate t = Template(rect, 2);
  Eigen::Matrix3d truth;
  truth << 0.9, 0.25, -560, -0.2, 0.85, -420, 1.2e-4, -0.8e-4, 1;
  cv::Mat h(3, 3, CV_64F), warped;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) h.at<double>(r, c) = truth(r, c);
  }
  cv::warpPerspective(scene_.bgr, warped, h, cv::Size(640, 480), cv::INTER_AREA);
  LandmarkRecognizerOptions o = options_;
  o.model = LandmarkModel::kHomography;
  auto q = MakeLandmarkQuery(warped, o);
  ASSERT_TRUE(q.ok());
  auto m = RecognizeLandmark(*q, t, o);
  ASSERT_TRUE(m.ok());
  ASSERT_TRUE(m->recognized()) << m->reason;
  const double err = CornerError(*m, truth * Shift(rect), rect.size());
  std::printf("homography: corner error measured %.2f px (bound 2.0)\n", err);
  EXPECT_LT(err, 2.0);
}

// Seed 003's guard: the query warped into the template frame correlates (edges) with the true
// template and not with a wrong one at the same geometry. Scores over 8 true views (yaw, scale,
// radiometry) and 8 x 12 wrong templates (other regions of the same texture) calibrate the
// threshold; the default must lie between the two distributions.
TEST_F(LandmarkRecognizerTest, EdgeCorrelationSeparatesTrueFromWrongPairs) {
  const cv::Rect rect(880, 700, 240, 200);
  const cv::Mat true_template = [&] {
    cv::Mat g;
    cv::cvtColor(scene_.bgr(rect), g, cv::COLOR_BGR2GRAY);
    return g;
  }();
  std::vector<double> trues, falses;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector2d centre = scene_.EnuOfScenePx({1000 + 10 * k, 800 - 7 * k});
    NadirView view = MakeNadirView(scene_, centre, 350 + 30 * k, 45.0 * k, 500);
    if (k % 2 == 1) view.bgr = testing::OtherSensor(view.bgr, 0.6 + 0.1 * k, 1.0, 5, k);
    cv::Mat gray, warped, valid;
    cv::cvtColor(view.bgr, gray, cv::COLOR_BGR2GRAY);
    Eigen::Matrix3d qt = view.query_from_scene * Shift(rect);
    cv::Mat h(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) h.at<double>(r, c) = qt(r, c);
    }
    cv::warpPerspective(gray, warped, h, rect.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
    valid = cv::Mat(rect.size(), CV_8U, cv::Scalar(255));
    trues.push_back(LandmarkEdgeCorrelation(true_template, warped, valid, options_));
    for (int d = 0; d < 12; ++d) {
      const cv::Rect wrong(100 + 140 * d, (d % 2 == 0) ? 100 : 1250, 240, 200);
      cv::Mat wrong_gray;
      cv::cvtColor(scene_.bgr(wrong), wrong_gray, cv::COLOR_BGR2GRAY);
      falses.push_back(LandmarkEdgeCorrelation(wrong_gray, warped, valid, options_));
    }
  }
  std::sort(trues.begin(), trues.end());
  std::sort(falses.begin(), falses.end());
  std::printf("edge correlation: true n=%zu min %.3f median %.3f max %.3f; wrong n=%zu min %.3f "
              "median %.3f p99 %.3f max %.3f; threshold %.3f\n",
              trues.size(), trues.front(), trues[trues.size() / 2], trues.back(), falses.size(),
              falses.front(), falses[falses.size() / 2], falses[falses.size() * 99 / 100],
              falses.back(), options_.edge_threshold);
  EXPECT_GT(trues.front(), options_.edge_threshold);
  EXPECT_LT(falses.back(), options_.edge_threshold);
}

// Look-alike decoys: templates from other regions of the same texture, none in view; the
// recognizer must refuse every one, and recognize the true template among them.
TEST_F(LandmarkRecognizerTest, RefusesLookAlikeDecoys) {
  std::vector<LandmarkTemplate> candidates;
  for (int d = 0; d < 12; ++d) {
    candidates.push_back(Template(cv::Rect(100 + 140 * d, (d % 2 == 0) ? 60 : 1300, 240, 200),
                                  100 + d));
  }
  const Eigen::Vector2d centre = scene_.EnuOfScenePx({1000, 800});
  const NadirView view = MakeNadirView(scene_, centre, 400, -20, 500);
  auto q = MakeLandmarkQuery(testing::OtherSensor(view.bgr, 0.7, 0.8, 4, 3), options_);
  ASSERT_TRUE(q.ok());
  int refused = 0;
  for (const LandmarkTemplate& t : candidates) {
    auto m = RecognizeLandmark(*q, t, options_);
    ASSERT_TRUE(m.ok());
    EXPECT_FALSE(m->recognized()) << t.name << ": " << m->reason;
    refused += !m->recognized();
  }
  EXPECT_EQ(refused, 12);
  candidates.push_back(Template(cv::Rect(880, 700, 240, 200), 1));
  auto all = RecognizeLandmarks(*q, candidates, options_);
  ASSERT_TRUE(all.ok());
  ASSERT_FALSE(all->empty());
  EXPECT_TRUE(all->front().recognized()) << all->front().reason;
  EXPECT_EQ(all->front().landmark_id, 1);
  int recognized = 0;
  for (const LandmarkMatch& m : *all) recognized += m.recognized();
  EXPECT_EQ(recognized, 1);
  // The same shortlist vote through the FLANN tree (forced for these few rows) and through the
  // exact brute force: the true template first either way, and the tree is reproducible.
  LandmarkRecognizerOptions tree = options_;
  tree.index_min_rows = 1;
  const LandmarkDescriptorIndex index = BuildDescriptorIndex(candidates, tree);
  ASSERT_NE(index.tree, nullptr);
  EXPECT_EQ(index.padded.cols % 8, 0);
  EXPECT_EQ(index.padded.rows, index.descriptors.rows);
  auto by_tree = RecognizeLandmarks(*q, candidates, tree, &index);
  ASSERT_TRUE(by_tree.ok());
  ASSERT_FALSE(by_tree->empty());
  EXPECT_TRUE(by_tree->front().recognized());
  EXPECT_EQ(by_tree->front().landmark_id, 1);
  const LandmarkDescriptorIndex again = BuildDescriptorIndex(candidates, tree);
  auto by_tree_again = RecognizeLandmarks(*q, candidates, tree, &again);
  ASSERT_TRUE(by_tree_again.ok());
  ASSERT_EQ(by_tree_again->size(), by_tree->size());
  EXPECT_EQ(by_tree_again->front().query_from_template, by_tree->front().query_from_template);
  LandmarkRecognizerOptions exact = options_;
  exact.index_min_rows = 1 << 30;
  const LandmarkDescriptorIndex brute = BuildDescriptorIndex(candidates, exact);
  EXPECT_EQ(brute.tree, nullptr);
  auto by_brute = RecognizeLandmarks(*q, candidates, exact, &brute);
  ASSERT_TRUE(by_brute.ok());
  ASSERT_FALSE(by_brute->empty());
  EXPECT_EQ(by_brute->front().landmark_id, 1);
}

TEST_F(LandmarkRecognizerTest, OptionsValidate) {
  LandmarkRecognizerOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.edge_threshold = 1.5;
  EXPECT_FALSE(o.Validate().ok());
  o = LandmarkRecognizerOptions();
  o.usac_method = 12345;
  EXPECT_FALSE(o.Validate().ok());
  o = LandmarkRecognizerOptions();
  o.index_branching = 1;
  EXPECT_FALSE(o.Validate().ok());
  o = LandmarkRecognizerOptions();
  o.min_votes = -1;
  EXPECT_FALSE(o.Validate().ok());
  EXPECT_FALSE(MakeLandmarkQuery(cv::Mat(), LandmarkRecognizerOptions()).ok());
}

}  // namespace
}  // namespace geoloc
