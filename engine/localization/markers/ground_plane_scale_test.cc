// Ground-plane VO scale: the camera height over synthetic floor points (scaled, tilted, with
// clutter) against its truth, the claimed sigmas against a Monte Carlo, the joint scale / height
// smoother against a dense least-squares reference, the tilt vector round trip; bad input is
// an error.
#include "engine/localization/markers/ground_plane_scale.h"

#include <cmath>
#include <random>

#include <Eigen/Dense>

#include <gtest/gtest.h>

namespace geoloc {
namespace {

constexpr double kDeg = M_PI / 180;

// A floor seen from a camera at `height_m` metres, in a frame scaled by vo_per_metre and rotated
// by `rotation`: `n` points within 5 m of the foot point, `noise_m` metric noise, every fifth
// point clutter 0.1-0.8 m above the floor.
struct Floor {
  Eigen::Vector3d camera, up;
  std::vector<Eigen::Vector3d> points;
};
Floor MakeFloor(double height_m, double vo_per_metre, const Eigen::Quaterniond& rotation, int n, double noise_m,
                uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> u(-1, 1), clutter(0.1, 0.8);
  Floor f;
  const Eigen::Vector3d offset(3, -2, 0.5);
  f.camera = vo_per_metre * (rotation * Eigen::Vector3d(0.3, 0.8, height_m)) + offset;
  f.up = rotation * Eigen::Vector3d::UnitZ();
  while (static_cast<int>(f.points.size()) < n) {
    Eigen::Vector3d p(0.3 + 5 * u(rng), 0.8 + 5 * u(rng), 0);
    if (p.head<2>().norm() > 5) continue;
    if (f.points.size() % 5 == 4) p.z() = clutter(rng);
    p += noise_m * Eigen::Vector3d(g(rng), g(rng), g(rng));
    f.points.push_back(vo_per_metre * (rotation * p) + offset);
  }
  return f;
}

TEST(GroundPlaneScaleTest, MeasuresTheCameraHeightInVoUnits) {
  const double vo_per_metre = 0.37;
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const Floor f = MakeFloor(1.4, vo_per_metre, rotation, 300, 0.01, 5);
  // The reference normal 5 degrees off the floor's (a drifted VO): accepted.
  const Eigen::Vector3d reference = Eigen::AngleAxisd(5 * kDeg, f.up.unitOrthogonal()) * f.up;
  GroundPlaneScaleOptions options;
  auto h = MeasureGroundHeight(f.camera, f.points, reference, 1 / vo_per_metre * 1.1, options);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_GT(h->sigma_vo, 0);
  EXPECT_NEAR(h->height_vo, 1.4 * vo_per_metre, 4 * h->sigma_vo);
  EXPECT_LT(std::abs(h->height_vo / vo_per_metre - 1.4), 0.01);
  EXPECT_LT(std::acos(std::min(1.0, h->normal.dot(f.up))), 4 * h->normal_sigma_rad + 1e-9);
  EXPECT_GE(h->inliers, 200);  // the floor's 240 points, not the clutter
  EXPECT_LE(h->inliers, 250);

  // Its log-scale observation with a 1.4 m reference is log(metres per VO unit).
  auto o = GroundPlaneLogScale(12, *h, 1.4, options);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->keyframe, 12);
  EXPECT_NEAR(o->log_scale, std::log(1 / vo_per_metre), 0.01);
  EXPECT_NEAR(o->sigma, std::hypot(options.height_sigma_m / 1.4, h->sigma_vo / h->height_vo), 1e-12);
}

TEST(GroundPlaneScaleTest, ClaimedSigmasMatchAMonteCarlo) {
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()));
  const int trials = 300;
  double sum = 0, sum2 = 0, sigma_sum = 0, tilt2 = 0, normal_sigma_sum = 0;
  for (int t = 0; t < trials; ++t) {
    const Floor f = MakeFloor(1.4, 1.0, rotation, 150, 0.02, 100 + t);
    GroundPlaneScaleOptions options;
    options.inlier_threshold_m = 0.1;  // every floor point (no clutter cut in the tail)
    options.seed = t;
    auto h = MeasureGroundHeight(f.camera, f.points, f.up, 1.0, options);
    ASSERT_TRUE(h.ok()) << h.status();
    sum += h->height_vo;
    sum2 += h->height_vo * h->height_vo;
    sigma_sum += h->sigma_vo;
    const double tilt = std::acos(std::min(1.0, h->normal.dot(f.up)));
    tilt2 += tilt * tilt;
    normal_sigma_sum += h->normal_sigma_rad;
  }
  const double mean = sum / trials, std = std::sqrt(sum2 / trials - mean * mean);
  EXPECT_NEAR(mean, 1.4, 3 * std / std::sqrt(trials));
  EXPECT_NEAR(std, sigma_sum / trials, 0.2 * std);
  // The tilt (two axes, near-isotropic spread) against the claimed per-axis sigma.
  EXPECT_NEAR(std::sqrt(tilt2 / trials / 2), normal_sigma_sum / trials, 0.25 * normal_sigma_sum / trials);
}

TEST(GroundPlaneScaleTest, RefusesAWallACameraOnTheFloorAndBadInput) {
  const Floor f = MakeFloor(1.4, 1.0, Eigen::Quaterniond::Identity(), 200, 0.01, 9);
  // The reference normal horizontal: the floor is a wall to it.
  auto wall = MeasureGroundHeight(f.camera, f.points, Eigen::Vector3d::UnitX(), 1.0);
  EXPECT_EQ(wall.status().code(), absl::StatusCode::kFailedPrecondition);
  // A camera 0.1 m above the floor (min 0.3 m).
  const Floor low = MakeFloor(0.1, 1.0, Eigen::Quaterniond::Identity(), 200, 0.001, 9);
  EXPECT_EQ(MeasureGroundHeight(low.camera, low.points, low.up, 1.0).status().code(),
            absl::StatusCode::kFailedPrecondition);
  // Too few points.
  EXPECT_EQ(MeasureGroundHeight(f.camera, {f.points.begin(), f.points.begin() + 5}, f.up, 1.0).status().code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(MeasureGroundHeight(f.camera, f.points, f.up, 0.0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MeasureGroundHeight(f.camera, f.points, Eigen::Vector3d::Zero(), 1.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  GroundPlaneScaleOptions bad;
  bad.height_sigma_m = 0;
  EXPECT_EQ(MeasureGroundHeight(f.camera, f.points, f.up, 1.0, bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = {};
  bad.max_normal_angle_deg = 120;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(GroundPlaneLogScale(0, GroundHeight{}, 1.4).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MetricCameraHeight(Eigen::Vector3d(0, 1, 3), Eigen::Vector3d::Zero()).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(GroundPlaneScaleTest, MetricCameraHeightIsThePnPCentreAlongTheFloorNormal) {
  // Camera pitched 30 deg down over a floor 1.4 m below: a floor point at depth 2.8 along the
  // optical axis, the floor normal (up) in the camera frame.
  const double pitch = 30 * kDeg;
  const Eigen::Vector3d up_in_cam(0, -std::cos(pitch), std::sin(pitch));  // y down, z forward
  const Eigen::Vector3d marker = 1.4 / std::sin(pitch) * Eigen::Vector3d::UnitZ() + 0.3 * up_in_cam.unitOrthogonal();
  auto h = MetricCameraHeight(marker, 2 * up_in_cam);
  ASSERT_TRUE(h.ok());
  EXPECT_NEAR(*h, 1.4, 1e-12);
}

TEST(GroundPlaneScaleTest, FloorTiltVectorRoundTrip) {
  const Eigen::Vector3d reference = Eigen::Vector3d(0.1, -0.2, 1).normalized();
  const Eigen::Vector2d tilt(0.004, -0.007);
  const Eigen::Quaterniond c = FloorTiltRotation(tilt, reference);
  const Eigen::Vector3d floor_normal = c.inverse() * reference;  // what the drifted VO sees
  EXPECT_LT((FloorTiltVector(floor_normal, reference) - tilt).norm(), 1e-12);
  EXPECT_LT((c * floor_normal - reference).norm(), 1e-12);
  EXPECT_LT(FloorTiltVector(reference, reference).norm(), 1e-15);
}

// Dense reference: the same cost with every residual as an explicit row.
std::vector<double> DenseJointSolution(int n, const std::vector<LogScaleObservation>& marker,
                                       const std::vector<LogScaleObservation>& ground,
                                       const GroundScaleSmootherOptions& o, std::vector<double>* eta) {
  std::vector<Eigen::VectorXd> rows;
  std::vector<double> z, w;
  auto row = [&](std::vector<std::pair<int, double>> entries, double value, double weight) {
    Eigen::VectorXd r = Eigen::VectorXd::Zero(2 * n);
    for (const auto& [i, a] : entries) r(i) = a;
    rows.push_back(r), z.push_back(value), w.push_back(weight);
  };
  const double phi = std::exp(-1 / o.height_correlation_keyframes);
  const double s2 = o.height_sigma * o.height_sigma;
  row({{n, 1.0}}, 0, 1 / s2);  // x at 0..n-1, eta at n..2n-1 here
  for (int k = 1; k < n; ++k) {
    row({{k, 1.0}, {k - 1, -1.0}}, 0, 1 / (o.walk_sigma * o.walk_sigma));
    row({{n + k, 1.0}, {n + k - 1, -phi}}, 0, 1 / (s2 * (1 - phi * phi)));
  }
  for (const auto& m : marker) row({{m.keyframe, 1.0}}, m.log_scale, 1 / (m.sigma * m.sigma));
  for (const auto& g : ground) row({{g.keyframe, 1.0}, {n + g.keyframe, -1.0}}, g.log_scale, 1 / (g.sigma * g.sigma));
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(2 * n);
  for (size_t i = 0; i < rows.size(); ++i) {
    a += w[i] * rows[i] * rows[i].transpose();
    b += w[i] * z[i] * rows[i];
  }
  const Eigen::VectorXd u = a.ldlt().solve(b);
  eta->assign(u.data() + n, u.data() + 2 * n);
  return std::vector<double>(u.data(), u.data() + n);
}

TEST(GroundPlaneScaleTest, JointSmootherIsTheDenseLeastSquaresSolution) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 1);
  const int n = 60;
  std::vector<LogScaleObservation> marker, ground;
  for (int k : {2, 3, 5, 50, 52}) marker.push_back({k, 0.3 + 0.01 * g(rng), 0.01 + 0.005 * std::abs(g(rng))});
  for (int k = 0; k < n; k += 2) ground.push_back({k, 0.3 + 0.03 * g(rng), 0.02 + 0.01 * std::abs(g(rng))});
  GroundScaleSmootherOptions o;
  o.robust_rounds = 0;
  o.height_correlation_keyframes = 12;
  auto joint = SmoothLogScaleWithGroundHeight(n, marker, ground, o);
  ASSERT_TRUE(joint.ok()) << joint.status();
  std::vector<double> eta;
  const std::vector<double> x = DenseJointSolution(n, marker, ground, o, &eta);
  for (int k = 0; k < n; ++k) {
    EXPECT_NEAR(joint->log_scale[k], x[k], 1e-9) << k;
    EXPECT_NEAR(joint->log_height[k], eta[k], 1e-9) << k;
  }
}

TEST(GroundPlaneScaleTest, JointSmootherKeepsASlowHeightChangeApartFromTheScale) {
  // True log scale constant 0.2; the camera height 3 % lower over keyframes 40-80 (a slow
  // change, not a scale change); markers at both ends. The joint estimate stays nearer the
  // truth in the middle than the smoother that takes every ground observation as independent.
  const int n = 120;
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0, 1);
  std::vector<LogScaleObservation> marker, ground, all;
  for (int k = 0; k < 10; ++k) marker.push_back({k, 0.2 + 0.01 * g(rng), 0.01});
  for (int k = 110; k < 120; ++k) marker.push_back({k, 0.2 + 0.01 * g(rng), 0.01});
  for (int k = 0; k < n; ++k) {
    const double eta = (k >= 40 && k < 80) ? std::log(0.97) : 0.0;
    ground.push_back({k, 0.2 - eta + 0.02 * g(rng), 0.02});
  }
  GroundScaleSmootherOptions o;
  o.height_sigma = 0.02;
  auto joint = SmoothLogScaleWithGroundHeight(n, marker, ground, o);
  ASSERT_TRUE(joint.ok());
  all = marker;
  for (LogScaleObservation obs : ground) {
    obs.sigma = std::hypot(obs.sigma, o.height_sigma);
    all.push_back(obs);
  }
  auto independent = SmoothLogScale(n, all);
  ASSERT_TRUE(independent.ok());
  double joint_err = 0, independent_err = 0;
  for (int k = 40; k < 80; ++k) {
    joint_err += std::pow(joint->log_scale[k] - 0.2, 2);
    independent_err += std::pow((*independent)[k] - 0.2, 2);
  }
  EXPECT_LT(joint_err, 0.7 * independent_err);
  EXPECT_LT(std::sqrt(joint_err / 40), 0.02);
}

TEST(GroundPlaneScaleTest, JointSmootherRejectsBadInput) {
  const std::vector<LogScaleObservation> one = {{3, 0.1, 0.01}};
  EXPECT_EQ(SmoothLogScaleWithGroundHeight(10, {}, one).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SmoothLogScaleWithGroundHeight(0, one, {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SmoothLogScaleWithGroundHeight(10, one, {{10, 0.1, 0.01}}).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(SmoothLogScaleWithGroundHeight(10, one, {{2, 0.1, 0.0}}).status().code(),
            absl::StatusCode::kInvalidArgument);
  GroundScaleSmootherOptions bad;
  bad.height_correlation_keyframes = 0;
  EXPECT_EQ(SmoothLogScaleWithGroundHeight(10, one, {}, bad).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc
