// Plane alignment: RANSAC plane on noisy floor points with outliers, the seed's U against the
// rotation between two vectors, and removal of an injected tilt of the origin marker's PnP.
#include "engine/localization/markers/plane_alignment.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace geoloc {
namespace {

// Floor points (z = 0 in the world) within `radius` of the origin, noise sigma, plus a fraction
// of outliers (clutter up to 0.5 above the floor), in a frame `frame_from_world`.
std::vector<Eigen::Vector3d> FloorPoints(int count, double radius, double sigma,
                                         double outlier_fraction, const Rigid3d& frame_from_world,
                                         std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1, 1), h(0.05, 0.5);
  std::normal_distribution<double> noise(0, sigma);
  std::vector<Eigen::Vector3d> out;
  while (static_cast<int>(out.size()) < count) {
    Eigen::Vector3d p(radius * u(rng), radius * u(rng), noise(rng));
    if (p.head<2>().norm() > radius) continue;
    if (out.size() < outlier_fraction * count) p.z() = h(rng);
    out.push_back(frame_from_world * p);
  }
  return out;
}

TEST(PlaneAlignmentTest, RansacPlaneFindsTheFloorDespiteClutter) {
  std::mt19937_64 rng(4);
  const Rigid3d frame_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())),
      Eigen::Vector3d(2, -1, 5));
  const auto points = FloorPoints(300, 1.0, 0.005, 0.3, frame_from_world, rng);
  PlaneFitOptions options;
  options.inlier_threshold = 0.02;
  auto plane = FitPlaneRansac(points, options);
  ASSERT_TRUE(plane.ok()) << plane.status();
  const Eigen::Vector3d truth = frame_from_world.rotation * Eigen::Vector3d::UnitZ();
  const double angle_deg = std::acos(std::min(1.0, std::abs(plane->normal.dot(truth)))) * 180 / M_PI;
  std::printf("measured plane normal error %.3f deg (bound 0.5), rms %.4f (bound 0.0075)\n",
              angle_deg, plane->rms);
  EXPECT_LT(angle_deg, 0.5);
  EXPECT_LT(plane->rms, 0.0075);
  EXPECT_GE(static_cast<int>(plane->inliers.size()), 205);  // 210 floor points minus tails
  EXPECT_LE(static_cast<int>(plane->inliers.size()), 230);
  // Same seed, same plane; too few points, an error.
  auto again = FitPlaneRansac(points, options);
  EXPECT_EQ(again->normal, plane->normal);
  EXPECT_EQ(FitPlaneRansac({points.begin(), points.begin() + 5}, options).status().code(),
            absl::StatusCode::kFailedPrecondition);
  PlaneFitOptions bad;
  bad.min_inliers = 2;
  EXPECT_EQ(FitPlaneRansac(points, bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(PlaneAlignmentTest, SeedRotationUTakesAOntoB) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0, 1);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d a = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    const Eigen::Vector3d b = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    const Eigen::Matrix3d u = NormalAlignmentRotation(a, b);
    EXPECT_LT((u * a - b).norm(), 1e-9);
    EXPECT_LT((u * u.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(u.determinant(), 1.0, 1e-9);
    // The minimal rotation: equal to the quaternion between the two vectors.
    const Eigen::Matrix3d ref = Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
    EXPECT_LT((u - ref).norm(), 1e-9);
  }
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  EXPECT_LT((NormalAlignmentRotation(z, z) - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT((NormalAlignmentRotation(z, -z) * z + z).norm(), 1e-9);
}

// The origin marker's PnP is tilted by 4 degrees; the target 15.7 m away then sits about 1.1 m
// off the floor in the local frame. Plane alignment on the map points within 1 m removes it.
TEST(PlaneAlignmentTest, RemovesAnInjectedTiltOfTheOriginMarker) {
  const Eigen::Vector3d target_in_world(0.532, 15.70, 0);  // seed 002's target, on the floor
  double worst_before = 0, worst_after = 0;
  for (int trial = 0; trial < 20; ++trial) {
    std::mt19937_64 rng(50 + trial);
    std::uniform_real_distribution<double> angle(0, 2 * M_PI);
    // VO frame: an arbitrary rigid motion of the world (marker frame = world at the origin).
    const Rigid3d vo_from_world(
        Eigen::Quaterniond(Eigen::AngleAxisd(angle(rng), Eigen::Vector3d(1, -1, 2).normalized())),
        Eigen::Vector3d(1, 2, 3));
    const auto points = FloorPoints(400, 2.5, 0.004, 0.2, vo_from_world, rng);
    const double azimuth = angle(rng);
    const Eigen::Vector3d tilt_axis(std::cos(azimuth), std::sin(azimuth), 0);
    const Rigid3d world_from_marker_est(
        Eigen::Quaterniond(Eigen::AngleAxisd(4 * M_PI / 180, tilt_axis)), Eigen::Vector3d::Zero());
    const Rigid3d vo_from_marker_est = vo_from_world * world_from_marker_est;
    PlaneAlignmentOptions options;
    options.radius = 1.0;
    options.plane.seed = trial;
    auto aligned = AlignMarkerToPlane(vo_from_marker_est, points, options);
    ASSERT_TRUE(aligned.ok()) << aligned.status();
    EXPECT_NEAR(aligned->correction_deg, 4.0, 0.3);
    EXPECT_LT(aligned->local_points, 400 * 0.25);  // only the points within 1 m
    // The target in the marker (local) frame, before and after: its height above the floor.
    const Eigen::Vector3d target_vo = vo_from_world * target_in_world;
    const double before = (vo_from_marker_est.Inverse() * target_vo).z();
    const double after = (aligned->frame_from_marker.Inverse() * target_vo).z();
    worst_before = std::max(worst_before, std::abs(before));
    worst_after = std::max(worst_after, std::abs(after));
  }
  std::printf("measured target height error: before %.3f m, after %.3f m (bound 0.08)\n",
              worst_before, worst_after);
  EXPECT_GT(worst_before, 0.5);
  EXPECT_LT(worst_after, 0.08);
}

TEST(PlaneAlignmentTest, RefusesAWildCorrection) {
  std::mt19937_64 rng(2);
  const auto points = FloorPoints(200, 1.0, 0.003, 0, Rigid3d(), rng);
  // Marker claimed vertical (a wall marker) over a floor: 90 degrees off.
  const Rigid3d wall(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX())),
                     Eigen::Vector3d::Zero());
  EXPECT_EQ(AlignMarkerToPlane(wall, points).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(AlignMarkerToPlane(Rigid3d(), points).ok());
}

}  // namespace
}  // namespace geoloc
