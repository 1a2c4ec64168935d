// Street view in the VO frame: synthetic facade points seen by a keyframe (its VO map points,
// in a VO frame of unknown scale / rotation / origin) and by a street view 10 m lower and 8 m
// aside; 25 % wrong correspondences. The PnP pose must equal the truth mapped into VO.
#include "engine/localization/streetview/street_view_pnp.h"

#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace geoloc::streetview {
namespace {

const cv::Matx33d kK(500, 0, 320, 0, 500, 240, 0, 0, 1);

bool Project(const Rigid3d& world_from_cam, const Eigen::Vector3d& x, cv::Point2f* px) {
  const Eigen::Vector3d c = world_from_cam.Inverse() * x;
  if (c.z() < 0.5) return false;
  *px = cv::Point2f(static_cast<float>(kK(0, 0) * c.x() / c.z() + kK(0, 2)),
                    static_cast<float>(kK(1, 1) * c.y() / c.z() + kK(1, 2)));
  return px->x >= 0 && px->x < 640 && px->y >= 0 && px->y < 480;
}

TEST(StreetViewPnp, RecoversTheStreetViewPoseInTheVoFrame) {
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0, 0.3);
  std::uniform_real_distribution<double> u(0, 1);
  // World (ENU): facades at north 25 and 32 m; cameras look north.
  const Eigen::Matrix3d look_north = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
  const Rigid3d enu_from_kf(
      Eigen::Quaterniond(look_north * Eigen::AngleAxisd(-0.35, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d(2, 0, 12));
  const Rigid3d enu_from_sv(Eigen::Quaterniond(look_north), Eigen::Vector3d(-6, 3, 2));
  // VO frame: scale 0.37, rotated, shifted.
  const double s = 0.37;
  const Eigen::Matrix3d R_vo = Eigen::AngleAxisd(0.8, Eigen::Vector3d(0.2, 1, 0.3).normalized())
                                   .toRotationMatrix();
  const Eigen::Vector3d t_vo(4, -1, 7);
  auto to_vo = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return s * (R_vo * x) + t_vo; };

  std::vector<MapPointObservation> map_points;
  std::vector<cv::Point2f> kf_px, sv_px;
  for (int i = 0; i < 400; ++i) {
    const double north = i % 2 == 0 ? 25 : 32;
    const Eigen::Vector3d x(-20 + 40 * u(rng), north, 0.5 + 18 * u(rng));
    cv::Point2f a, b;
    if (!Project(enu_from_kf, x, &a) || !Project(enu_from_sv, x, &b)) continue;
    map_points.push_back({static_cast<uint64_t>(i + 1), to_vo(x), a});
    const cv::Point2f kf(a.x + noise(rng), a.y + noise(rng));
    cv::Point2f sv(b.x + noise(rng), b.y + noise(rng));
    if (u(rng) < 0.25) sv = cv::Point2f(640 * u(rng), 480 * u(rng));  // a wrong match
    kf_px.push_back(kf);
    sv_px.push_back(sv);
  }
  ASSERT_GT(map_points.size(), 100u);
  // Map points the recognizer never matched, and correspondences without a map point.
  for (int i = 0; i < 50; ++i) {
    map_points.push_back({9000u + i, Eigen::Vector3d(u(rng), u(rng), 5 + u(rng)),
                          cv::Point2f(640 * u(rng), 480 * u(rng))});
    kf_px.emplace_back(640 * u(rng), 480 * u(rng));
    sv_px.emplace_back(640 * u(rng), 480 * u(rng));
  }
  auto r = LocateStreetViewInVo(kf_px, sv_px, map_points, kK, StreetViewPnpOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_GT(r->inliers, 0.6 * r->associated);
  EXPECT_LT(r->rms_px, 1.0);
  const Eigen::Vector3d expected_position = to_vo(enu_from_sv.translation);
  EXPECT_LT((r->vo_from_sv.translation - expected_position).norm(), 0.05 * s * 10)
      << r->vo_from_sv.translation.transpose() << " vs " << expected_position.transpose();
  const Eigen::Matrix3d expected_rotation = R_vo * enu_from_sv.rotation.toRotationMatrix();
  const double angle = Eigen::AngleAxisd(r->vo_from_sv.rotation.toRotationMatrix() *
                                         expected_rotation.transpose())
                           .angle();
  EXPECT_LT(angle * 180 / M_PI, 0.5);
}

// Sparse map points (a VO's 80 corners per keyframe, none at the recognizer's keypoints): the
// keyframe's pose from its map points, each correspondence's depth from the map points around
// it (two facades at 25 and 32 m: the pixels near the edge between them are refused), then the
// street view's pose, compared with the truth mapped into VO.
TEST(StreetViewPnp, InterpolatedDepthsFromSparseMapPoints) {
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0, 0.3);
  std::uniform_real_distribution<double> u(0, 1);
  const Eigen::Matrix3d look_north = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished();
  const Rigid3d enu_from_kf(
      Eigen::Quaterniond(look_north * Eigen::AngleAxisd(-0.35, Eigen::Vector3d::UnitX())),
      Eigen::Vector3d(2, 0, 12));
  const Rigid3d enu_from_sv(Eigen::Quaterniond(look_north), Eigen::Vector3d(-6, 3, 2));
  const double s = 2.6;
  const Eigen::Matrix3d R_vo = Eigen::AngleAxisd(-1.1, Eigen::Vector3d(0.7, 0.1, 0.3).normalized())
                                   .toRotationMatrix();
  const Eigen::Vector3d t_vo(-3, 8, 1);
  auto to_vo = [&](const Eigen::Vector3d& x) -> Eigen::Vector3d { return s * (R_vo * x) + t_vo; };
  // The scene: facade x in [-20, 0] at north 25 m, x in [0, 20] at north 32 m (a depth edge).
  auto scene_point = [&](double x, double z) {
    return Eigen::Vector3d(x, x < 0 ? 25.0 : 32.0, z);
  };
  std::vector<MapPointObservation> map_points;
  for (int i = 0; map_points.size() < 80 && i < 2000; ++i) {
    const Eigen::Vector3d x = scene_point(-20 + 40 * u(rng), 0.5 + 18 * u(rng));
    cv::Point2f a;
    if (!Project(enu_from_kf, x, &a)) continue;
    map_points.push_back({static_cast<uint64_t>(i + 1), to_vo(x),
                          cv::Point2f(a.x + noise(rng), a.y + noise(rng))});
  }
  std::vector<cv::Point2f> kf_px, sv_px;
  for (int i = 0; kf_px.size() < 300 && i < 5000; ++i) {
    const Eigen::Vector3d x = scene_point(-20 + 40 * u(rng), 0.5 + 18 * u(rng));
    cv::Point2f a, b;
    if (!Project(enu_from_kf, x, &a) || !Project(enu_from_sv, x, &b)) continue;
    kf_px.emplace_back(a.x + noise(rng), a.y + noise(rng));
    sv_px.emplace_back(b.x + noise(rng), b.y + noise(rng));
    if (u(rng) < 0.2) sv_px.back() = cv::Point2f(640 * u(rng), 480 * u(rng));  // wrong match
  }
  auto kf = LocateKeyframeInVo(map_points, kK, StreetViewPnpOptions());
  ASSERT_TRUE(kf.ok()) << kf.status();
  EXPECT_LT((kf->vo_from_sv.translation - to_vo(enu_from_kf.translation)).norm(), 0.05 * s);
  // Exact association finds (almost) nothing; interpolation finds most.
  EXPECT_FALSE(LocateStreetViewInVo(kf_px, sv_px, map_points, kK, StreetViewPnpOptions()).ok());
  auto r = LocateStreetViewInVoInterpolated(kf_px, sv_px, map_points, kK, kf->vo_from_sv, kK,
                                            StreetViewPnpOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  std::printf("associated %d of %zu, inliers %d, rms %.2f px, position error %.3f m\n",
              r->associated, kf_px.size(), r->inliers, r->rms_px,
              (r->vo_from_sv.translation - to_vo(enu_from_sv.translation)).norm() / s);
  EXPECT_GT(r->associated, 150);
  EXPECT_LT(r->associated, static_cast<int>(kf_px.size()));  // the edge's pixels refused
  EXPECT_LT((r->vo_from_sv.translation - to_vo(enu_from_sv.translation)).norm() / s, 0.15);
  const Eigen::Matrix3d expected_rotation = R_vo * enu_from_sv.rotation.toRotationMatrix();
  EXPECT_LT(Eigen::AngleAxisd(r->vo_from_sv.rotation.toRotationMatrix() *
                              expected_rotation.transpose())
                    .angle() * 180 / M_PI,
            0.5);
  // Same input, same output (seeded USAC).
  auto again = LocateStreetViewInVoInterpolated(kf_px, sv_px, map_points, kK, kf->vo_from_sv, kK,
                                                StreetViewPnpOptions());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->vo_from_sv.translation, r->vo_from_sv.translation);
}

TEST(StreetViewPnp, RefusesTooFewAssociationsAndBadInput) {
  std::vector<MapPointObservation> map_points = {{1, {0, 0, 5}, {100, 100}}};
  std::vector<cv::Point2f> a = {{100, 100}}, b = {{50, 50}};
  EXPECT_EQ(LocateStreetViewInVo(a, b, map_points, kK, StreetViewPnpOptions()).status().code(),
            absl::StatusCode::kNotFound);
  b.push_back({1, 1});
  EXPECT_EQ(LocateStreetViewInVo(a, b, map_points, kK, StreetViewPnpOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(LocateStreetViewInVo(a, {{1, 1}}, map_points, cv::Matx33d::zeros(),
                                 StreetViewPnpOptions())
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc::streetview
