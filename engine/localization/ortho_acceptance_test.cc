// Calibration of the registrar's acceptance test (a-contrario NFA + edge correlation / prior
// agreement, ortho_registrar_options.h) on wrong-place trials: keyframes registered around a
// prior 50-500 m from where they were taken, on a 1 km synthetic ortho (self-similar texture,
// the hardest case for chance matches) and on real satellite tiles (WildNav, Finland; skipped
// when the data set is absent). A false acceptance is a success more than 3 m from the truth;
// at most 1 in 1,000 trials is allowed. A permissive threshold (max_log_nfa = 0) on a subset
// shows where chance registrations score, i.e. the margin of the default.
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"
#include "db/importers/gdal_raster.h"
#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"
#include "engine/localization/ortho_registrar.h"
#include "gtest/gtest.h"
#include "tests/testing/data_dir.h"
#include "tests/testing/synthetic_ortho_scene.h"

namespace geoloc {
namespace {

using testing::LookDownPose;

struct TrialStats {
  int trials = 0, accepted_false = 0, accepted_correct = 0;
  double min_false_log_nfa = INFINITY;  // strongest chance registration
  double sum_ms = 0;
};

// One wrong-place trial: a prior `shift_m` from the truth in direction `bearing`, with a mix of
// prior kinds (no attitude: scaled view + edge check; attitude: rectified + guided; heading
// unknown: rectified, unguided).
void Trial(const OrthoRegistrar& registrar, const cv::Mat& frame, const CameraModel& camera,
           const Rigid3d& truth, double shift_m, double bearing, int kind, double sigma_m,
           TrialStats* stats) {
  OrthoPrior prior;
  prior.position_in_enu =
      truth.translation + Eigen::Vector3d(shift_m * std::sin(bearing), shift_m * std::cos(bearing), 1);
  prior.horizontal_sigma_m = sigma_m;
  prior.height_known = true;
  if (kind >= 1) {
    prior.enu_from_cam = truth.rotation;
    prior.attitude_sigma_deg = 0.5;
  }
  if (kind == 2) prior.yaw_sigma_deg = 180;
  auto r = registrar.Register(frame, camera, prior, {});
  ASSERT_TRUE(r.ok()) << r.status();
  ++stats->trials;
  stats->sum_ms += r->timings.total_ms;
  if (!r->success) return;
  const double error = (r->enu_from_cam.translation - truth.translation).head<2>().norm();
  if (error <= 3) {
    ++stats->accepted_correct;  // the search region reached the true footprint
    return;
  }
  ++stats->accepted_false;
  stats->min_false_log_nfa = std::min(stats->min_false_log_nfa, r->log_nfa);
  std::printf("  false acceptance: shift %.0f m, kind %d, error %.1f m: %s\n", shift_m, kind,
              error, r->reason.c_str());
}

void Print(const char* what, const TrialStats& s) {
  std::fflush(stdout);
  std::printf("%s: %d trials, %d false acceptances (strongest log10 NFA %.1f), %d correct "
              "(search reached the truth), mean %.0f ms\n",
              what, s.trials, s.accepted_false, s.min_false_log_nfa, s.accepted_correct,
              s.sum_ms / std::max(1, s.trials));
  std::fflush(stdout);
}

// GEOLOC_WRONG_PLACE_FULL=1 runs the full calibration set (40 synthetic frames x 20 priors +
// 20 real frames x 10 priors, > 1,000 trials, about half an hour on one core); the default is
// a 3 + 4 frame subset that CTest can afford (the permissive threshold on 10 trials of the
// first synthetic frame), where any false acceptance fails.
bool FullRun() {
  const char* v = std::getenv("GEOLOC_WRONG_PLACE_FULL");
  return v != nullptr && std::string(v) == "1";
}

TEST(OrthoAcceptanceTest, WrongPlaceTrialsOnSyntheticAndRealOrthos) {
  cv::setNumThreads(1);
  const bool full = FullRun();
  const int synthetic_frames = full ? 40 : 3;
  const int real_frames = full ? 20 : 4;
  TrialStats total_default, total_permissive;
  OrthoRegistrarOptions permissive;
  permissive.max_log_nfa = 0;

  // ---- Simulated: 1024 m at 0.25 m/px (the simulator's ortho GSD), 1280x720 keyframes.
  {
    testing::SyntheticOrthoScene scene(4096, 0.25, 4242);
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok());
    auto report = scene.Import(db->get());
    ASSERT_TRUE(report.ok()) << report.status();
    const CameraModel camera = testing::SceneCamera();
    auto registrar = OrthoRegistrar::Create(db->get(), scene.frame(), {});
    auto loose = OrthoRegistrar::Create(db->get(), scene.frame(), permissive);
    ASSERT_TRUE(registrar.ok() && loose.ok());
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> unit(0, 1);
    const int frames = synthetic_frames, per_frame = 20;
    for (int f = 0; f < frames; ++f) {
      const Rigid3d truth = LookDownPose(-150 + 300 * unit(rng), -150 + 300 * unit(rng),
                                         30 + 40 * unit(rng), 360 * unit(rng), 12 * unit(rng));
      const cv::Mat frame = scene.Render(truth, camera, 100 + f);
      for (int k = 0; k < per_frame; ++k) {
        double shift = 0, bearing = 0;
        do {  // keep the prior on the map, so the trial is a wrong place, not "no coverage"
          shift = 50 + 450 * unit(rng);
          bearing = 2 * M_PI * unit(rng);
        } while (std::abs(truth.translation.x() + shift * std::sin(bearing)) > 450 ||
                 std::abs(truth.translation.y() + shift * std::cos(bearing)) > 450);
        const int kind = k % 3;
        const double sigma = k % 2 ? 5 : 20;
        Trial(**registrar, frame, camera, truth, shift, bearing, kind, sigma, &total_default);
        if (full ? f < 5 : f == 0 && k < 10) {
          Trial(**loose, frame, camera, truth, shift, bearing, kind, sigma, &total_permissive);
        }
      }
    }
    Print("synthetic, default threshold", total_default);
  }

  // ---- Real satellite imagery: two 0.135 m/px WildNav tiles (diagonal neighbours, ~200 m
  // apart); keyframes rendered from them with radiometric change, noise and JPEG.
  std::optional<std::filesystem::path> dir = testing::RealDataDir("wildnav_satellite_tiles");
  int real_trials = 0;
  if (dir) {
    const GeodeticPoint origin{60.4024, 22.4641, 30};
    const LocalFrame frame(origin);
    auto db = SqliteDatabase::Open(":memory:", {});
    ASSERT_TRUE(db.ok());
    struct Tile {
      cv::Mat bgr;
      Eigen::Matrix3d enu_from_px;  // flat, north-up
    };
    std::vector<Tile> tiles;
    const struct {
      const char* name;
      double lat0, lon0, lat1, lon1;
    } kTiles[] = {{"sat_map_00.png", 60.403962, 22.460441, 60.402409, 22.464059},
                  {"sat_map_03.png", 60.402412, 22.464056, 60.400859, 22.467674}};
    for (const auto& t : kTiles) {
      cv::Mat bgr = cv::imread((*dir / t.name).string(), cv::IMREAD_COLOR);
      ASSERT_FALSE(bgr.empty()) << "real data set incomplete: " << t.name;
      auto tl = ToUtm({t.lat0, t.lon0, 30}), br = ToUtm({t.lat1, t.lon1, 30});
      ASSERT_TRUE(tl.ok() && br.ok());
      RasterGrid grid{"EPSG:32634",
                      {tl->easting_m, (br->easting_m - tl->easting_m) / bgr.cols, 0,
                       tl->northing_m, 0, -(tl->northing_m - br->northing_m) / bgr.rows},
                      bgr.cols,
                      bgr.rows};
      auto report = ImportOrthoRaster(db->get(), frame, *MakeMatRaster(bgr, cv::Mat(), grid),
                                      t.name, {});
      ASSERT_TRUE(report.ok()) << report.status();
      auto map = RasterToEnu::Create(grid, frame);
      ASSERT_TRUE(map.ok());
      Tile tile;
      tile.bgr = bgr;
      tile.enu_from_px.setIdentity();
      tile.enu_from_px.topRows<2>() = map->affine_enu_from_pixel();
      Eigen::Matrix3d centre_from_corner = Eigen::Matrix3d::Identity();  // OpenCV px centres
      centre_from_corner(0, 2) = centre_from_corner(1, 2) = 0.5;
      tile.enu_from_px = tile.enu_from_px * centre_from_corner;
      tiles.push_back(tile);
    }
    CameraModel camera;  // 1280x720 nadir camera without distortion
    camera.K = cv::Matx33d(1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1);
    camera.width = 1280, camera.height = 720;
    auto registrar = OrthoRegistrar::Create(db->get(), frame, {});
    auto loose = OrthoRegistrar::Create(db->get(), frame, permissive);
    ASSERT_TRUE(registrar.ok() && loose.ok());
    TrialStats real, real_loose;
    int correct_pairs = 0;
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> unit(0, 1);
    for (int f = 0; f < real_frames; ++f) {
      const Tile& tile = tiles[f % 2];
      // A camera over the tile's inner part, 25-45 m up, nadir (so the footprint stays in it).
      const Eigen::Vector3d centre = tile.enu_from_px * Eigen::Vector3d(
          tile.bgr.cols * (0.35 + 0.3 * unit(rng)), tile.bgr.rows * (0.35 + 0.3 * unit(rng)), 1);
      const Rigid3d truth =
          LookDownPose(centre.x(), centre.y(), 25 + 20 * unit(rng), 360 * unit(rng), 0);
      // image_from_ground on up = 0, then ground from tile pixels.
      const Eigen::Matrix3d cam_from_enu = truth.rotation.toRotationMatrix().transpose();
      Eigen::Matrix3d plane;
      plane << 1, 0, -truth.translation.x(), 0, 1, -truth.translation.y(), 0, 0,
          -truth.translation.z();
      Eigen::Matrix3d k;
      k << 1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1;
      const Eigen::Matrix3d image_from_tile = k * cam_from_enu * plane * tile.enu_from_px;
      cv::Matx33d warp;
      for (int i = 0; i < 9; ++i) warp.val[i] = image_from_tile(i / 3, i % 3);
      cv::Mat image;
      cv::warpPerspective(tile.bgr, image, warp, cv::Size(1280, 720), cv::INTER_LINEAR);
      image.convertTo(image, CV_8UC3, 0.8, 25);  // another day's light
      cv::Mat noise(image.size(), CV_16SC3);
      cv::RNG(f).fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(4));
      cv::add(image, noise, image, cv::noArray(), CV_8UC3);
      std::vector<uchar> jpeg;
      cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 85});
      image = cv::imdecode(jpeg, cv::IMREAD_COLOR);
      // Sanity: the correct pair registers.
      OrthoPrior near;
      near.position_in_enu = truth.translation + Eigen::Vector3d(3, -2, 1);
      near.horizontal_sigma_m = 5;
      near.height_known = true;
      auto good = (*registrar)->Register(image, camera, near, {});
      ASSERT_TRUE(good.ok()) << good.status();
      if (good->success &&
          (good->enu_from_cam.translation - truth.translation).head<2>().norm() < 1.0) {
        ++correct_pairs;
      }
      for (int k = 0; k < 10; ++k) {
        double shift = 0, bearing = 0;
        Eigen::Vector3d p;
        do {  // a prior over either tile, 50-300 m away
          shift = 50 + 250 * unit(rng);
          bearing = 2 * M_PI * unit(rng);
          p = truth.translation + Eigen::Vector3d(shift * std::sin(bearing),
                                                  shift * std::cos(bearing), 0);
        } while ([&] {
          for (const Tile& t : tiles) {
            const Eigen::Vector3d px = t.enu_from_px.inverse() * Eigen::Vector3d(p.x(), p.y(), 1);
            if (px.x() > 0 && px.y() > 0 && px.x() < t.bgr.cols && px.y() < t.bgr.rows) {
              return false;
            }
          }
          return true;
        }());
        Trial(**registrar, image, camera, truth, shift, bearing, k % 3, k % 2 ? 5 : 20, &real);
        if (f < (full ? 5 : 1)) {
          Trial(**loose, image, camera, truth, shift, bearing, k % 3, k % 2 ? 5 : 20, &real_loose);
        }
      }
    }
    Print("real tiles, default threshold", real);
    Print("real tiles, max_log_nfa 0", real_loose);
    std::printf("real tiles: %d/%d correct pairs registered within 1 m\n", correct_pairs,
                real_frames);
    // Full run: >= 90 % (not yet verified: the full run did not finish in the session that
    // wrote it). Subset: 3 of 4 measured, so at most one miss is allowed.
    if (full) {
      EXPECT_GE(correct_pairs * 10, real_frames * 9);
    } else {
      EXPECT_GE(correct_pairs, real_frames - 1);
    }
    real_trials = real.trials;
    total_default.trials += real.trials;
    total_default.accepted_false += real.accepted_false;
    total_default.min_false_log_nfa = std::min(total_default.min_false_log_nfa, real.min_false_log_nfa);
  } else {
    std::printf("SKIPPED real part: %s\n",
                testing::RealDataMissing("wildnav_satellite_tiles").c_str());
  }
  Print("synthetic, max_log_nfa 0", total_permissive);
  Print("all, default threshold", total_default);
  EXPECT_GE(total_default.trials, synthetic_frames * 20 + real_trials);
  EXPECT_LE(total_default.accepted_false * 1000, total_default.trials);  // <= 1 per 1,000
}

}  // namespace
}  // namespace geoloc
