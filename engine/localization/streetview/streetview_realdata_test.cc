// Real-data check of place recognition (issue 11): the 29 Lund street photos of the OpenSfM
// sample (../shared/data/opensfm_berlin_lund/lund, phone GPS along ~200 m). Leave-one-out: each
// photo is the query against the other 28; the answer is correct when its GPS position lies
// within kCorrectRadiusM of the query's (phone GPS is good to a few metres, the photos are
// ~7 m apart). The seed-000 recognizer (virtual views 0 / +-40 deg, FLANN, histogram voting,
// USAC) and the plain baseline (SIFT, ratio + mutual, RANSAC F, best by inliers, exhaustive)
// run on the same images; both figures are printed. Skipped when the data is absent.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/geodetic.h"
#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/plain_baseline.h"
#include "absl/strings/str_format.h"
#include "tests/eval/place_recognition_metrics.h"
#include "tests/testing/data_dir.h"

namespace geoloc::streetview {
namespace {

constexpr double kCorrectRadiusM = 15.0;

struct Photo {
  std::string file;
  GeodeticPoint gps;
  cv::Point2d enu;
  cv::Mat grey;
};

struct Score {
  int correct = 0, answered = 0;
  std::vector<double> distances;  // of answered queries
  double Median() const {
    if (distances.empty()) return 1e9;
    std::vector<double> d = distances;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    return d[d.size() / 2];
  }
};

TEST(StreetViewRealData, LundLeaveOneOutRetrieval) {
  auto dir = geoloc::testing::RealDataDir("opensfm_berlin_lund");
  if (!dir) GTEST_SKIP() << geoloc::testing::RealDataMissing("opensfm_berlin_lund");
  std::ifstream csv(*dir / "lund" / "images_exif.csv");
  ASSERT_TRUE(csv.good());
  std::string line;
  std::getline(csv, line);  // header
  std::vector<Photo> photos;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) f.push_back(c);
    ASSERT_GE(f.size(), 7u) << line;
    Photo p;
    p.file = f[1];
    p.gps = {std::stod(f[4]), std::stod(f[5]), std::stod(f[6])};
    photos.push_back(p);
  }
  ASSERT_EQ(photos.size(), 29u);
  std::sort(photos.begin(), photos.end(),
            [](const Photo& a, const Photo& b) { return a.file < b.file; });
  const LocalFrame frame(photos.front().gps);
  for (Photo& p : photos) {
    const Eigen::Vector3d e = frame.ToEnu(p.gps);
    p.enu = {e.x(), e.y()};
    cv::Mat image = cv::imread((*dir / "lund" / "images" / p.file).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(image.empty()) << p.file;
    cv::resize(image, p.grey, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  }
  // 4.3 mm lens, 35 mm equivalent 35 mm: f = 35 / 36 of the width.
  const double f = 35.0 / 36.0 * 640;
  const cv::Matx33d K(f, 0, 319.5, 0, f, 239.5, 0, 0, 1);

  PlaceRecognizerOptions options;
  options.query_views.max_features_per_view = 500;
  std::vector<StreetViewEntry> entries;
  std::vector<PlainEntry> plain;
  for (size_t i = 0; i < photos.size(); ++i) {
    auto vf = ExtractViewFeatures(photos[i].grey, K, options.query_views);
    ASSERT_TRUE(vf.ok()) << vf.status();
    entries.push_back({static_cast<int64_t>(i + 1), photos[i].enu, *vf});
    FeatureOptions fo;
    fo.max_features = 1500;  // as many as the engine's three views together
    auto sf = ExtractFeatures(photos[i].grey, fo);
    ASSERT_TRUE(sf.ok()) << sf.status();
    plain.push_back({static_cast<int64_t>(i + 1), *sf});
  }
  auto distance = [&](size_t a, int64_t id) {
    return cv::norm(photos[a].enu - photos[id - 1].enu);
  };
  Score engine, baseline;
  std::vector<eval::PlaceRecognitionRow> engine_rows, baseline_rows;  // seed 000's metrics
  double engine_ms = 0;
  for (size_t q = 0; q < photos.size(); ++q) {
    bool has_neighbour = false;
    for (size_t o = 0; o < photos.size(); ++o) {
      if (o != q && cv::norm(photos[o].enu - photos[q].enu) <= kCorrectRadiusM) {
        has_neighbour = true;
      }
    }
    EXPECT_TRUE(has_neighbour) << photos[q].file;
    std::vector<StreetViewEntry> others;
    for (size_t o = 0; o < entries.size(); ++o) {
      if (o != q) others.push_back(entries[o]);
    }
    auto recognizer = PlaceRecognizer::Create(std::move(others), options);
    ASSERT_TRUE(recognizer.ok()) << recognizer.status();
    auto r = (*recognizer)->RecognizeFeatures(entries[q].features, std::nullopt);
    ASSERT_TRUE(r.ok()) << r.status();
    engine_ms += r->search_ms + r->verify_ms;
    std::string engine_answer = "-";
    if (r->found) {
      const double d = distance(q, r->best()->id);
      ++engine.answered;
      engine.distances.push_back(d);
      if (d <= kCorrectRadiusM) ++engine.correct;
      engine_answer = absl::StrFormat("%s %.1fm %d inl", photos[r->best()->id - 1].file, d,
                                      r->best()->inliers);
      engine_rows.push_back({static_cast<int64_t>(q + 1), photos[r->best()->id - 1].file,
                             static_cast<double>(r->best()->inliers), d <= kCorrectRadiusM});
    } else {
      engine_rows.push_back({static_cast<int64_t>(q + 1), "", 0, false});
    }
    auto b = PlainRetrieve(plain[q].features, plain, PlainBaselineOptions(), plain[q].id);
    ASSERT_TRUE(b.ok()) << b.status();
    std::string baseline_answer = "-";
    if (b->best_id != 0) {
      const double d = distance(q, b->best_id);
      ++baseline.answered;
      baseline.distances.push_back(d);
      if (d <= kCorrectRadiusM) ++baseline.correct;
      baseline_answer =
          absl::StrFormat("%s %.1fm %d inl", photos[b->best_id - 1].file, d, b->best_inliers);
      baseline_rows.push_back({static_cast<int64_t>(q + 1), photos[b->best_id - 1].file,
                               static_cast<double>(b->best_inliers), d <= kCorrectRadiusM});
    } else {
      baseline_rows.push_back({static_cast<int64_t>(q + 1), "", 0, false});
    }
    std::printf("%s  engine: %-24s baseline: %s\n", photos[q].file.c_str(),
                engine_answer.c_str(), baseline_answer.c_str());
  }
  const double n = photos.size();
  std::printf(
      "Lund leave-one-out (%d queries, correct within %.0f m):\n"
      "  engine  : recall@1 %.3f (%d/%d answered), median distance %.1f m, search+verify "
      "%.0f ms/query\n"
      "  baseline: recall@1 %.3f (%d/%d answered), median distance %.1f m\n",
      static_cast<int>(n), kCorrectRadiusM, engine.correct / n, engine.answered,
      static_cast<int>(n), engine.Median(), engine_ms / n, baseline.correct / n,
      baseline.answered, static_cast<int>(n), baseline.Median());
  const eval::PlaceRecognitionMetrics em = eval::EvaluatePlaceRecognition(engine_rows);
  const eval::PlaceRecognitionMetrics bm = eval::EvaluatePlaceRecognition(baseline_rows);
  std::printf("  recall at 100%% precision (score = verified inliers): engine %.3f, baseline "
              "%.3f; average precision: engine %.3f, baseline %.3f\n",
              em.recall_at_full_precision, bm.recall_at_full_precision, em.average_precision,
              bm.average_precision);
  std::printf("  engine / baseline: recall@1 x%.2f, median distance x%.2f\n",
              baseline.correct > 0 ? static_cast<double>(engine.correct) / baseline.correct : 0.0,
              baseline.Median() > 0 ? engine.Median() / baseline.Median() : 0.0);
  // Measured (500 features per view, 1500 for the baseline; see the report): recall@1 about
  // 0.97 for the engine (16.jpg picks 15.jpg, 15.9 m away), 0.97-1.0 for the baseline, medians
  // 6-7 m. Bounds with margin.
  EXPECT_GE(engine.correct / n, 0.85);
  EXPECT_LE(engine.Median(), 10.0);
  EXPECT_EQ(engine.answered, static_cast<int>(n));
  EXPECT_GE(em.recall_at_full_precision, 0.5);
}

}  // namespace
}  // namespace geoloc::streetview
