// Georeferencing through a recognized landmark against a known nadir view: per-point error of
// ten seeded random pixels across the frame, the UAV position (image centre) and the PnP pose;
// seed 003's experiment (a) in its form (a frame from "another sensor": gamma, colour mix, blur,
// noise; ten random points; error per point and its growth with the distance from the
// landmark); and the refusals (unrecognized match, collinear GCPs). Bounds ~1.5x measured.
#include "engine/localization/landmarks/landmark_georeferencer.h"

#include <algorithm>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "engine/localization/landmarks/landmark_scene_test_util.h"

namespace geoloc {
namespace {

using testing::LandmarkScene;
using testing::MakeLandmarkScene;
using testing::MakeNadirView;
using testing::NadirView;

class LandmarkGeoreferencerTest : public ::testing::Test {
 protected:
  void SetUp() override { scene_ = MakeLandmarkScene(2000, 1600, 21); }

  LandmarkTemplate Template(const cv::Rect& rect) {
    cv::Mat image;
    LandmarkRecord record = scene_.Template(rect, "lm", &image);
    record.id = 7;
    auto t = MakeLandmarkTemplate(record, image, scene_.frame, recognizer_.features);
    EXPECT_TRUE(t.ok()) << t.status();
    return *t;
  }
  struct PointError {
    double u, v, error_m, distance_px, sigma_m;
  };
  // Ten seeded random pixels across the frame: georeference error vs the view's truth.
  std::vector<PointError> TenPoints(const FrameGeoreference& g, const NadirView& view,
                                    const Eigen::Vector2d& landmark_px, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, view.camera.width - 1),
        v(0, view.camera.height - 1);
    std::vector<PointError> out;
    for (int i = 0; i < 10; ++i) {
      PointError p{u(rng), v(rng), 0, 0, 0};
      p.error_m = (g.EnuAt(p.u, p.v).head<2>() - view.GroundOf(p.u, p.v)).norm();
      p.distance_px = (Eigen::Vector2d(p.u, p.v) - landmark_px).norm();
      p.sigma_m = std::sqrt(g.CovarianceAt(p.u, p.v)(0, 0));
      out.push_back(p);
    }
    return out;
  }
  absl::StatusOr<FrameGeoreference> Run(const LandmarkTemplate& t, const cv::Mat& image,
                                        const CameraModel* camera, LandmarkMatch* match) {
    auto q = MakeLandmarkQuery(image, recognizer_);
    if (!q.ok()) return q.status();
    auto m = RecognizeLandmark(*q, t, recognizer_);
    if (!m.ok()) return m.status();
    *match = *m;
    return GeoreferenceFrame(*m, t, image.size(), options_, camera);
  }

  LandmarkScene scene_;
  LandmarkRecognizerOptions recognizer_;
  LandmarkGeoreferenceOptions options_;
};

TEST_F(LandmarkGeoreferencerTest, PerPointErrorAgainstKnownTransform) {
  const cv::Rect rect(900, 700, 240, 220);
  const LandmarkTemplate t = Template(rect);
  // 1 m/px nadir view (f 500 px at 500 m), heading 30 deg, landmark near the centre.
  const Eigen::Vector2d centre = scene_.EnuOfScenePx({1010, 800});
  const NadirView view = MakeNadirView(scene_, centre, 500, 30, 500);
  LandmarkMatch match;
  auto g = Run(t, view.bgr, &view.camera, &match);
  ASSERT_TRUE(g.ok()) << g.status() << " " << match.reason;
  const Eigen::Vector2d lm_px = (match.query_from_template *
                                 Eigen::Vector2d(rect.width / 2.0, rect.height / 2.0).homogeneous())
                                    .hnormalized();
  double worst = 0;
  for (const PointError& p : TenPoints(*g, view, lm_px, 5)) worst = std::max(worst, p.error_m);
  const double centre_err = (g->centre_enu - centre).norm();
  std::printf("known transform: worst of 10 points measured %.2f m (bound 0.75), UAV centre "
              "measured %.2f m (bound 0.5), centre sigma %.2f m\n",
              worst, centre_err, std::sqrt(g->centre_covariance(0, 0)));
  EXPECT_LT(worst, 0.75);
  EXPECT_LT(centre_err, 0.5);
  EXPECT_GE(std::sqrt(g->centre_covariance(0, 0)), 0.5 * t.gsd_m - 1e-9);  // the GSD floor
  // Corners: the frame's outline on the ground.
  const double w = view.camera.width - 1.0, h = view.camera.height - 1.0;
  EXPECT_LT((g->corners_enu[2] - view.GroundOf(w, h)).norm(), 1.0);
  // WGS84 of a pixel goes through the map frame.
  const GeodeticPoint geo = g->GeodeticAt(w / 2, h / 2, scene_.frame);
  const Eigen::Vector3d back = scene_.frame.ToEnu(geo);
  EXPECT_LT((back.head<2>() - g->centre_enu).norm(), 1e-6);
  // 6-DoF pose by PnP on the inliers (intrinsics known, flat ground at up 0).
  ASSERT_TRUE(g->pose.has_value());
  const Eigen::Vector3d cam = g->pose->enu_from_cam.translation;
  std::printf("PnP: camera error measured %.2f m horizontal (bound 2.5), %.2f m vertical "
              "(bound 3.0)\n",
              (cam.head<2>() - view.centre_enu.head<2>()).norm(),
              std::abs(cam.z() - view.centre_enu.z()));
  EXPECT_LT((cam.head<2>() - view.centre_enu.head<2>()).norm(), 2.5);
  EXPECT_LT(std::abs(cam.z() - view.centre_enu.z()), 3.0);
}

// Seed 003 experiment (a), in its form: the template is cut from the "satellite" image at 1 m/px;
// the frame comes from another sensor (gamma 0.55, colour mix, blur 1.2 px, noise 6/255) at
// 1.2 m/px with the landmark off-centre; ten random points across the frame.
TEST_F(LandmarkGeoreferencerTest, AnotherSensorTenRandomPoints) {
  const cv::Rect rect(700, 600, 200, 200);
  const LandmarkTemplate t = Template(rect);
  const Eigen::Vector2d centre = scene_.EnuOfScenePx({1000, 820});
  NadirView view = MakeNadirView(scene_, centre, 600, -15, 500);
  view.bgr = testing::OtherSensor(view.bgr, 0.55, 1.2, 6, 99);
  LandmarkMatch match;
  auto g = Run(t, view.bgr, nullptr, &match);
  ASSERT_TRUE(g.ok()) << g.status() << " " << match.reason;
  const Eigen::Vector2d lm_px = (match.query_from_template *
                                 Eigen::Vector2d(rect.width / 2.0, rect.height / 2.0).homogeneous())
                                    .hnormalized();
  std::printf("another sensor: %d inliers, edge %.3f, landmark at query (%.0f, %.0f)\n",
              match.inliers, match.edge_correlation, lm_px.x(), lm_px.y());
  std::vector<PointError> points = TenPoints(*g, view, lm_px, 2016);
  std::sort(points.begin(), points.end(),
            [](const PointError& a, const PointError& b) { return a.distance_px < b.distance_px; });
  double worst = 0, sum = 0;
  for (const PointError& p : points) {
    std::printf("  query (%4.0f, %4.0f)  %5.0f px from landmark  error %.2f m  sigma %.2f m\n",
                p.u, p.v, p.distance_px, p.error_m, p.sigma_m);
    worst = std::max(worst, p.error_m);
    sum += p.error_m;
  }
  double near = 0, far = 0;
  for (int i = 0; i < 5; ++i) {
    near += points[i].error_m / 5;
    far += points[9 - i].error_m / 5;
  }
  std::printf("another sensor: mean %.2f m (bound 4.0), worst measured %.2f m (bound 7.8); "
              "5 nearest %.2f m, 5 farthest %.2f m (seed Table 1: 3.9-38.9 m)\n",
              sum / points.size(), worst, near, far);
  EXPECT_LT(worst, 7.8);
  EXPECT_LT(sum / points.size(), 4.0);
  EXPECT_GT(far, near);  // the error grows away from the landmark, as in the seed
  // Inside the landmark's footprint (issue goal: <= 2 m at ~1 m/px).
  double inside = 0;
  for (int i = 0; i <= 4; ++i) {
    for (int j = 0; j <= 4; ++j) {
      const Eigen::Vector2d tp(i * (rect.width - 1) / 4.0, j * (rect.height - 1) / 4.0);
      const Eigen::Vector2d qp = (match.query_from_template * tp.homogeneous()).hnormalized();
      inside = std::max(inside, (g->EnuAt(qp.x(), qp.y()).head<2>() -
                                 view.GroundOf(qp.x(), qp.y())).norm());
    }
  }
  std::printf("another sensor: worst of 25 points inside the footprint measured %.2f m "
              "(bound 2.0, the issue's goal)\n", inside);
  EXPECT_LT(inside, 2.0);
  // The predicted uncertainty grows away from the landmark (extrapolation of the fits).
  EXPECT_GT(points.back().sigma_m, points.front().sigma_m);
}

TEST_F(LandmarkGeoreferencerTest, RefusesUnrecognizedMatchAndCollinearGcps) {
  const LandmarkTemplate t = Template(cv::Rect(900, 700, 200, 200));
  LandmarkMatch refused;
  refused.status = LandmarkStatus::kLowEdgeCorrelation;
  refused.reason = "edge correlation 0.05 < 0.2";
  EXPECT_EQ(GeoreferenceFrame(refused, t, {640, 480}, options_).status().code(),
            absl::StatusCode::kInvalidArgument);
  cv::Mat image;
  LandmarkRecord record = scene_.Template(cv::Rect(900, 700, 200, 200), "line", &image);
  for (size_t i = 0; i < record.gcps.size(); ++i) {
    record.gcps[i].u_px = 20.0 * i;
    record.gcps[i].v_px = 10.0 * i;
  }
  auto bad = MakeLandmarkTemplate(record, image, scene_.frame, recognizer_.features);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("collinear"), std::string::npos) << bad.status();
}

}  // namespace
}  // namespace geoloc
