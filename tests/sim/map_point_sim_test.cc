// Map points tracked across keyframes: on a street flight over a small world, points keep one
// id over several keyframes; every observation is the true projection of its scene point within
// the pixel noise; the VO position reprojects into each observing keyframe's VO pose within the
// noise when the VO has no pose noise (scale drift only), and within the VO's own pose noise
// otherwise; a VO reset ends every track.
#include "tests/sim/map_point_sim.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <gtest/gtest.h>

#include "tests/sim/trajectory.h"
#include "tests/sim/world.h"

namespace geoloc::sim {
namespace {

struct SimRun {
  std::vector<Rigid3d> truth;
  VoTrack vo;
  MapPointSimulator points;
};

class MapPointSimTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    WorldOptions wo;
    wo.size_m = 300;
    wo.gsd_m = 0.5;
    wo.streetview_spacing_m = 0;
    world_ = new World(GenerateWorld(wo).value());
    scene_ = new Scene(*world_, GroundStyle{}, wo.gsd_m, 100, /*texture=*/false);
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete world_;
  }

  SimRun Simulate(const VoOptions& vo_options, int frames, uint64_t seed) {
    ProfileInfo info;
    const std::vector<FlightPose> poses =
        MakeTrajectory(*world_, "street", seed, frames, &info).value();
    SimRun run{{}, {}, MapPointSimulator(camera_, MapPointOptions{}, Rng(seed + 100))};
    for (const FlightPose& p : poses) run.truth.push_back(p.enu_from_cam);
    Rng vo_rng(seed);
    run.vo = SimulateVo(run.truth, vo_options, vo_rng);
    for (size_t i = 0; i < poses.size(); ++i) {
      run.points.AddFrame(static_cast<int>(i), run.truth[i], run.vo.segment[i], *scene_);
    }
    run.points.Finish(run.vo, run.truth);
    return run;
  }

  // Reprojection residuals (px) of the VO positions in the observing keyframes' VO poses.
  std::vector<double> VoResiduals(const SimRun& run) const {
    std::vector<double> r;
    for (const MapPointObservationSim& o : run.points.observations()) {
      const SimMapPoint& mp = run.points.points()[o.point];
      if (mp.observations.size() < 2) continue;
      Eigen::Vector2d px;
      EXPECT_TRUE(camera_.Project(run.vo.vo_from_cam[o.frame].Inverse() * mp.in_vo, &px));
      r.push_back((px - o.pixel).norm());
    }
    return r;
  }

  static double Rms(const std::vector<double>& r) {
    double ss = 0;
    for (double x : r) ss += x * x;
    return r.empty() ? 0 : std::sqrt(ss / r.size());
  }

  const CameraModel camera_ = CameraModel::Default(640, 480);
  static World* world_;
  static Scene* scene_;
};

World* MapPointSimTest::world_ = nullptr;
Scene* MapPointSimTest::scene_ = nullptr;

TEST_F(MapPointSimTest, PointsKeepTheirIdAcrossKeyframes) {
  VoOptions vo;
  vo.resets_per_km = 0;
  const SimRun run = Simulate(vo, 40, 3);
  const MapPointOptions mo;
  // Per frame: each id at most once, about per_frame observations.
  std::map<int, std::set<uint64_t>> ids_per_frame;
  std::map<int, int> per_frame;
  for (const MapPointObservationSim& o : run.points.observations()) {
    EXPECT_TRUE(ids_per_frame[o.frame].insert(run.points.points()[o.point].id).second);
    ++per_frame[o.frame];
  }
  ASSERT_EQ(per_frame.size(), run.truth.size());
  for (const auto& [frame, n] : per_frame) {
    EXPECT_LE(n, mo.per_frame) << "frame " << frame;
    EXPECT_GE(n, mo.per_frame / 2) << "frame " << frame;
  }
  // Tracks: a good share of the observations belong to points seen in 3 or more keyframes,
  // and a track's keyframes are consecutive (a lost point is not found again).
  size_t tracked = 0, longest = 0;
  for (const SimMapPoint& mp : run.points.points()) {
    longest = std::max(longest, mp.observations.size());
    if (mp.observations.size() >= 3) tracked += mp.observations.size();
    for (size_t k = 1; k < mp.observations.size(); ++k) {
      EXPECT_EQ(run.points.observations()[mp.observations[k]].frame,
                run.points.observations()[mp.observations[k - 1]].frame + 1);
    }
  }
  const double share = static_cast<double>(tracked) / run.points.observations().size();
  std::printf("observations %zu, points %zu, in tracks of >= 3 keyframes %.1f %%, longest %zu\n",
              run.points.observations().size(), run.points.points().size(), 100 * share, longest);
  EXPECT_GT(share, 0.3);  // 8 m between keyframes 15 m above the street: points leave fast
  EXPECT_GE(longest, 5u);
  // Every observation is its scene point's true projection within the noise (5 sigma).
  std::vector<double> truth_residuals;
  for (const MapPointObservationSim& o : run.points.observations()) {
    Eigen::Vector2d px;
    ASSERT_TRUE(camera_.Project(run.truth[o.frame].Inverse() * run.points.points()[o.point].enu, &px));
    truth_residuals.push_back((px - o.pixel).norm());
  }
  const double sigma = mo.sigma_px;
  // The 2-D residual's RMS is sqrt(2) sigma.
  EXPECT_NEAR(Rms(truth_residuals), std::sqrt(2.0) * sigma, 0.1 * sigma);
  EXPECT_LT(*std::max_element(truth_residuals.begin(), truth_residuals.end()), 6 * sigma);
}

TEST_F(MapPointSimTest, VoPositionsReprojectWithinTheNoise) {
  // VO without pose noise (scale drift only): the triangulated VO positions reproject into
  // every observing keyframe within the pixel noise (fewer degrees of freedom than residuals).
  VoOptions exact;
  exact.scale_walk_pct_per_sqrt100m = 0;
  exact.rotation_walk_deg_per_sqrt100m = 0;
  exact.translation_noise = 0;
  const SimRun clean = Simulate(exact, 40, 5);
  const std::vector<double> r = VoResiduals(clean);
  ASSERT_GT(r.size(), 500u);
  const double sigma = MapPointOptions{}.sigma_px;
  std::printf("noise-free VO: %zu residuals, RMS %.3f px (sigma %.2f)\n", r.size(), Rms(r), sigma);
  EXPECT_LT(Rms(r), std::sqrt(2.0) * sigma);
  EXPECT_LT(*std::max_element(r.begin(), r.end()), 6 * sigma);
  // Default VO noise (rotation walk, 1 % translation noise per step): the residual grows by the
  // poses' own inconsistency between neighbouring keyframes, still a few pixels.
  const SimRun noisy = Simulate(VoOptions{}, 40, 5);
  const std::vector<double> rn = VoResiduals(noisy);
  std::vector<double> sorted = rn;
  std::sort(sorted.begin(), sorted.end());
  std::printf("default VO: RMS %.3f px, median %.3f px\n", Rms(rn), sorted[sorted.size() / 2]);
  EXPECT_LT(sorted[sorted.size() / 2], 3.0);
}

TEST_F(MapPointSimTest, ResetEndsTracksAndPointsLieInTheirSegment) {
  VoOptions vo;
  vo.resets_per_km = 8;  // a reset every ~125 m: several over 80 frames of 8 m
  const SimRun run = Simulate(vo, 80, 9);
  ASSERT_GE(run.vo.segments.size(), 2u);
  for (const SimMapPoint& mp : run.points.points()) {
    for (int oi : mp.observations) {
      EXPECT_EQ(run.vo.segment[run.points.observations()[oi].frame], mp.segment);
    }
  }
}

TEST_F(MapPointSimTest, SameSeedSamePoints) {
  const SimRun a = Simulate(VoOptions{}, 15, 11), b = Simulate(VoOptions{}, 15, 11);
  ASSERT_EQ(a.points.observations().size(), b.points.observations().size());
  for (size_t i = 0; i < a.points.observations().size(); ++i) {
    EXPECT_EQ(a.points.observations()[i].pixel, b.points.observations()[i].pixel);
  }
  for (size_t i = 0; i < a.points.points().size(); ++i) {
    EXPECT_EQ(a.points.points()[i].in_vo, b.points.points()[i].in_vo);
  }
}

}  // namespace
}  // namespace geoloc::sim
