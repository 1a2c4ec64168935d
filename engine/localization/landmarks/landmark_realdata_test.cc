// Real-data check (orthority_aerial_testdata/ngi): templates cut from a 5 m ortho of frame 0184
// (orthorectified on the 24 m DEM with its exterior orientation; GCPs from the ortho's
// geotransform with DEM heights + EGM96) are recognized in the overlapping raw frame 0182 and
// its georeference is scored against 0182's exterior orientation (ground truth: the ray of each
// pixel on the DEM). Templates from the part of 0184 that 0182 does not see must be refused.
// Bounds ~1.5x measured. Skipped (not passed) when the data is absent.
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "engine/localization/landmarks/landmark_georeferencer.h"
#include "common/geo/crs_transform.h"
#include "tests/testing/data_dir.h"
#include "tools/geoid.h"
#include "tools/orthorectify.h"
#include "tools/posed_frame.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

LandmarkRecognizerOptions Options() { return LandmarkRecognizerOptions(); }

// The NGI DEM (orthometric, world CRS) as ENU ground heights of the map frame.
class NgiTerrain : public Terrain {
 public:
  NgiTerrain(const DemGrid& dem, const LocalFrame& frame, const std::string& crs, double offset)
      : dem_(dem), frame_(frame), to_world_(*CrsTransform::Create("EPSG:4979", crs)),
        offset_(offset) {}
  std::optional<double> UpAt(double east_m, double north_m) const override {
    // Two passes: the up of the point changes its geodetic position by millimetres only.
    double up = 0;
    for (int pass = 0; pass < 2; ++pass) {
      const GeodeticPoint g = frame_.ToGeodetic({east_m, north_m, up});
      auto w = to_world_.Forward({g.longitude_deg, g.latitude_deg, g.height_m});
      if (!w.ok()) return std::nullopt;
      const double* gt = dem_.grid.geotransform;
      const double z = dem_.HeightAtPixel((w->x() - gt[0]) / gt[1], (w->y() - gt[3]) / gt[5]);
      if (!std::isfinite(z)) return std::nullopt;
      up = frame_.ToEnu(frame_.ToGeodetic({east_m, north_m, up})).z() +
           (z + offset_ - g.height_m);
    }
    return up;
  }

 private:
  const DemGrid& dem_;
  const LocalFrame& frame_;
  CrsTransform to_world_;
  double offset_;
};

TEST(LandmarkRealData, NgiTemplatesFrom0184RecognizedIn0182) {
  auto dir = testing::RealDataDir("orthority_aerial_testdata");
  if (!dir) GTEST_SKIP() << testing::RealDataMissing("orthority_aerial_testdata");
  const fs::path data = *dir;
  auto cameras = ReadInteriorParams((data / "ngi/config.yaml").string());
  auto poses = ReadExteriorParams((data / "io/ngi_xyz_opk.csv").string(), "");
  auto dem = ReadDem((data / "ngi/dem.tif").string());
  auto geoid = Geoid::Load();
  ASSERT_TRUE(cameras.ok() && poses.ok() && dem.ok() && geoid.ok());
  const CameraModel& camera = cameras->begin()->second;
  auto pose_of = [&](const std::string& name) {
    for (const PosedFrame& p : *poses) {
      if (p.name == name) return p;
    }
    ADD_FAILURE() << name;
    return poses->front();
  };
  const PosedFrame ref = pose_of("3324c_2015_1004_05_0184_RGB");
  const PosedFrame qry = pose_of("3324c_2015_1004_05_0182_RGB");
  const cv::Mat ref_image = cv::imread((data / "ngi" / (ref.name + ".tif")).string());
  const cv::Mat query = cv::imread((data / "ngi" / (qry.name + ".tif")).string());
  ASSERT_FALSE(ref_image.empty() || query.empty());
  OrthorectifyOptions ortho_options;
  ortho_options.gsd_m = 5;
  auto ortho = Orthorectify(ref_image, camera, ref, *dem, ortho_options);
  ASSERT_TRUE(ortho.ok()) << ortho.status();
  // Map frame at the reference camera, ellipsoidal heights (EGM96 offset as realdata_eval).
  GeodeticPoint origin = *WorldToGeodetic(ref.world_crs, ref.world_from_cam.translation, 0);
  const double offset = (*geoid)->UndulationM(origin.latitude_deg, origin.longitude_deg);
  origin.height_m = dem->heights.at<float>(dem->heights.rows / 2, dem->heights.cols / 2) + offset;
  const LocalFrame frame(origin);
  const double* gt = ortho->grid.geotransform;
  auto world_to_enu = [&](const Eigen::Vector3d& w) {
    return frame.ToEnu(*WorldToGeodetic(ref.world_crs, w, offset));
  };
  auto truth_enu = [&](double u, double v) -> std::optional<Eigen::Vector3d> {
    auto w = GroundPointOfPixel(camera, qry, *dem, u, v);
    if (!w) return std::nullopt;
    return world_to_enu(*w);
  };
  // Template centres: query pixels along the column that sees the middle of the overlap.
  auto ortho_px = [&](const Eigen::Vector3d& w) {
    return Eigen::Vector2d((w.x() - gt[0]) / gt[1] - 0.5, (w.y() - gt[3]) / gt[5] - 0.5);
  };
  auto make_template = [&](const Eigen::Vector2d& c, int side, int64_t id) -> std::optional<LandmarkTemplate> {
    const cv::Rect rect(int(c.x()) - side / 2, int(c.y()) - side / 2, side, side);
    if ((rect & cv::Rect(0, 0, ortho->bgr.cols, ortho->bgr.rows)) != rect) return std::nullopt;
    if (cv::countNonZero(ortho->valid(rect)) < 0.99 * rect.area()) return std::nullopt;
    LandmarkRecord record;
    record.id = id;
    record.name = "ngi0184_" + std::to_string(id);
    for (const auto& [u, v] : std::vector<std::pair<double, double>>{
             {0, 0}, {side - 1.0, 0}, {side - 1.0, side - 1.0}, {0, side - 1.0},
             {side / 2.0, side / 2.0}}) {
      const double col = rect.x + u + 0.5, row = rect.y + v + 0.5;
      const double x = gt[0] + col * gt[1], y = gt[3] + row * gt[5];
      const double z = dem->HeightAtPixel(
          (x - dem->grid.geotransform[0]) / dem->grid.geotransform[1],
          (y - dem->grid.geotransform[3]) / dem->grid.geotransform[5]);
      const GeodeticPoint g = *WorldToGeodetic(ref.world_crs, {x, y, z}, offset);
      record.gcps.push_back({u, v, g.latitude_deg, g.longitude_deg, g.height_m});
    }
    auto t = MakeLandmarkTemplate(record, ortho->bgr(rect), frame, Options().features);
    EXPECT_TRUE(t.ok()) << t.status();
    if (!t.ok()) return std::nullopt;
    return *t;
  };
  // The overlap: query columns whose ground the ortho holds.
  std::vector<LandmarkTemplate> inside, outside;
  const int side = 200;  // 1 km at 5 m/px (160 px templates hold too few AKAZE points here)
  for (double v : {250.0, 576.0, 900.0}) {
    int best_u = -1;
    double best_margin = -1;
    for (int u = 0; u < query.cols; u += 8) {
      auto w = GroundPointOfPixel(camera, qry, *dem, u, v);
      if (!w) continue;
      const Eigen::Vector2d p = ortho_px(*w);
      const double margin = std::min({p.x(), p.y(), ortho->bgr.cols - p.x(), ortho->bgr.rows - p.y()});
      // Prefer the query column farthest inside the ortho that still leaves the template in view.
      const double in_query = std::min<double>(u, query.cols - u);
      const double score = std::min(margin, in_query * 6.3 / 5.0);
      if (score > best_margin) {
        best_margin = score;
        best_u = u;
      }
    }
    if (best_u < 0) continue;
    const Eigen::Vector2d c = ortho_px(*GroundPointOfPixel(camera, qry, *dem, best_u, v));
    if (auto t = make_template(c, side, static_cast<int64_t>(inside.size() + 1))) {
      inside.push_back(*t);
    }
    // A decoy from the part of 0184 that 0182 never sees (same strip, 2.6 km further west).
    const Eigen::Vector2d far(ortho->bgr.cols - c.x(), c.y());
    if (auto t = make_template(far, side, 100 + static_cast<int64_t>(outside.size()))) {
      bool seen = false;
      for (int u = 0; u < query.cols && !seen; u += 16) {
        for (int vv = 0; vv < query.rows && !seen; vv += 16) {
          auto w = GroundPointOfPixel(camera, qry, *dem, u, vv);
          seen = w && (ortho_px(*w) - far).norm() < side;
        }
      }
      if (!seen) outside.push_back(*t);
    }
  }
  std::printf("templates: %zu in the overlap, %zu decoys outside the query's view\n",
              inside.size(), outside.size());
  ASSERT_GE(inside.size(), 2u);
  const LandmarkRecognizerOptions options = Options();
  auto q = MakeLandmarkQuery(query, options);
  ASSERT_TRUE(q.ok());
  for (const LandmarkTemplate& t : outside) {
    auto m = RecognizeLandmark(*q, t, options);
    ASSERT_TRUE(m.ok());
    std::printf("decoy %s: %s (%s)\n", t.name.c_str(), LandmarkStatusName(m->status),
                m->reason.c_str());
    EXPECT_FALSE(m->recognized()) << t.name;
  }
  int recognized = 0;
  const Rigid3d truth_cam = *EnuFromCam(qry, frame, offset);
  for (const LandmarkTemplate& t : inside) {
    auto m = RecognizeLandmark(*q, t, options);
    ASSERT_TRUE(m.ok());
    std::printf("%s: %s (%s), %zu template keypoints\n", t.name.c_str(),
                LandmarkStatusName(m->status), m->reason.c_str(), t.keypoints.size());
    if (!m->recognized()) continue;
    double low = 1e9, high = -1e9;
    for (const auto& e : t.gcp_enu) {
      low = std::min(low, e.z());
      high = std::max(high, e.z());
    }
    std::printf("  relief under the GCPs %.0f m, inlier rms %.2f px\n", high - low,
                m->inlier_rms_px);
    ++recognized;
    // PnP with the attitude an IMU gives (the truth; 0.5 deg sigma): from 5 km a 1 km patch
    // alone ties tilt and position loosely.
    LandmarkGeoreferenceOptions georef;
    georef.pose.prior_enu_from_cam = truth_cam.rotation;
    const NgiTerrain terrain(*dem, frame, ref.world_crs, offset);
    auto g = GeoreferenceFrame(*m, t, query.size(), georef, &camera, &terrain);
    ASSERT_TRUE(g.ok()) << g.status();
    // Inside the template (its 5 x 5 grid mapped into the query) and ten random frame points.
    double inside_worst = 0;
    for (int i = 0; i <= 4; ++i) {
      for (int j = 0; j <= 4; ++j) {
        const Eigen::Vector2d tp(i * (side - 1) / 4.0, j * (side - 1) / 4.0);
        const Eigen::Vector2d qp = (m->query_from_template * tp.homogeneous()).hnormalized();
        auto truth = truth_enu(qp.x(), qp.y());
        if (!truth) continue;
        inside_worst = std::max(inside_worst, (g->EnuAt(qp.x(), qp.y()) - *truth).head<2>().norm());
      }
    }
    std::mt19937 rng(12);
    std::uniform_real_distribution<double> ru(0, query.cols - 1), rv(0, query.rows - 1);
    double frame_worst = 0, frame_sum = 0;
    for (int k = 0; k < 10; ++k) {
      const double u = ru(rng), v = rv(rng);
      auto truth = truth_enu(u, v);
      if (!truth) continue;
      const double e = (g->EnuAt(u, v) - *truth).head<2>().norm();
      frame_worst = std::max(frame_worst, e);
      frame_sum += e / 10;
    }
    auto centre = truth_enu((query.cols - 1) / 2.0, (query.rows - 1) / 2.0);
    ASSERT_TRUE(centre.has_value());
    const double centre_err = (g->centre_enu - centre->head<2>()).norm();
    const double uav_err = (g->centre_enu - truth_cam.translation.head<2>()).norm();
    // Measured 42.8 / 82.3 m inside the templates, 301 / 642 m worst over the frame, 37 / 329 m
    // at the image centre: the 2-D affine of the seed cannot follow 190-220 m of relief seen
    // from 5 km off-nadir (relief displacement), nor the frame beyond the landmark.
    std::printf("  %s: template points worst %.1f m (bound 125), 10 frame points mean %.1f m "
                "worst %.1f m (bound 965), image-centre ground %.1f m (bound 495), UAV "
                "(nadir centre vs camera) %.1f m, sigma %.1f m\n",
                t.name.c_str(), inside_worst, frame_sum, frame_worst, centre_err, uav_err,
                std::sqrt(g->centre_covariance(0, 0)));
    EXPECT_LT(inside_worst, 125.0);
    EXPECT_LT(frame_worst, 965.0);
    EXPECT_LT(centre_err, 495.0);
    ASSERT_TRUE(g->pose.has_value()) << "PnP failed";
    {
      const double cam_err = (g->pose->enu_from_cam.translation - truth_cam.translation).norm();
      // Measured 41.0 / 34.5 m (0.7-0.8 % of the altitude) on the DEM with the IMU attitude.
      std::printf("  %s: PnP camera error %.1f m (bound 62) at %.0f m above ground (%zu inliers, "
                  "rms %.2f px, tilt off the prior %.2f deg)\n", t.name.c_str(),
                  cam_err, truth_cam.translation.z() - t.ground_up_m, g->pose->inliers.size(),
                  g->pose->rms_px, g->pose->tilt_deviation_rad * 180 / M_PI);
      EXPECT_LT(cam_err, 62.0);
    }
  }
  std::printf("recognized %d of %zu overlap templates (measured 2 of 3)\n", recognized,
              inside.size());
  EXPECT_GE(recognized, 2);
}

}  // namespace
}  // namespace geoloc
