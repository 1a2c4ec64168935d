// Plots: sizes, a known point's pixel colour, the orthophoto background georeferenced through
// GDAL (a two-colour GeoTIFF split at the origin's UTM easting), PNG written and read back.
#include "tests/eval/plots.h"
#include "tests/eval/eval_inputs.h"

#include <cmath>

#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>
#include <opencv2/imgcodecs.hpp>

#include "common/geo/crs_transform.h"
#include "tests/eval/eval_test_util.h"

namespace geoloc::eval {
namespace {

using testing_util::kOrigin;

bool NearColour(const cv::Vec3b& px, const cv::Scalar& c, int tol = 12) {
  for (int i = 0; i < 3; ++i) {
    if (std::abs(px[i] - static_cast<int>(c[i])) > tol) return false;
  }
  return true;
}

cv::Vec3b At(const cv::Mat& img, cv::Point2d p) {
  return img.at<cv::Vec3b>(static_cast<int>(std::floor(p.y)), static_cast<int>(std::floor(p.x)));
}

MapPlotData StraightFlight() {
  MapPlotData d;
  for (int i = 0; i <= 10; ++i) d.truth_path_en.emplace_back(10.0 * i, 0.0);
  PoseErrorRecord r;
  r.status = PoseStatus::kLocalized;
  r.estimated_enu = Eigen::Vector3d(50, 20, 50);
  d.estimates.push_back(r);
  r.status = PoseStatus::kPredicted;
  r.estimated_enu = Eigen::Vector3d(80, 20, 50);
  d.estimates.push_back(r);
  d.truth_objects_en.emplace_back(30, -12);
  d.objects_en.push_back({Eigen::Vector2d(20, -12), Eigen::Vector2d(30, -12)});
  return d;
}

TEST(PlotsTest, MapPlotHasExpectedSizeAndDrawsKnownPoints) {
  const LocalFrame frame(kOrigin);
  const MapPlot plot = PlotTrajectoryMap(StraightFlight(), {}, frame, 1000);
  // Extent 100 m x 12 m of content, 15 m margins, 60 m minimum -> 130 m x 60 m at 0.13 m/px.
  EXPECT_EQ(plot.image.cols, 1000);
  EXPECT_EQ(plot.image.rows, 462);
  EXPECT_EQ(plot.ortho_tiles, 0);
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({60, 0})), kTruthColour));
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({50, 20})), kLocalizedColour));
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({80, 20})), kPredictedColour));
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({30, -12})), kObjectTruthColour));
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({20, -12})), kObjectEstimateColour));
  // Background far from everything stays the plain light grey.
  EXPECT_TRUE(
      NearColour(At(plot.image, plot.view.ToPixel({70, -25})), cv::Scalar(235, 235, 235), 25));
}

// A GeoTIFF in UTM 32N, 200 m x 200 m at 0.5 m/px centred on the origin: red west of the
// origin's easting, blue east of it.
std::string WriteTwoColourGeoTiff(const std::string& dir) {
  auto utm = ToUtm(kOrigin);
  EXPECT_TRUE(utm.ok());
  const std::string path = dir + "/tile.tif";
  GDALAllRegister();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  GDALDataset* ds = driver->Create(path.c_str(), 400, 400, 3, GDT_Byte, nullptr);
  double gt[6] = {utm->easting_m - 100, 0.5, 0, utm->northing_m + 100, 0, -0.5};
  ds->SetGeoTransform(gt);
  OGRSpatialReference srs;
  srs.importFromEPSG(UtmEpsg(utm->zone, utm->northern));
  ds->SetSpatialRef(&srs);
  std::vector<uint8_t> band(400 * 400);
  for (int b = 1; b <= 3; ++b) {
    for (int y = 0; y < 400; ++y) {
      for (int x = 0; x < 400; ++x) {
        const bool west = x < 200;
        band[y * 400 + x] = (b == 1 && west) || (b == 3 && !west) ? 255 : 0;
      }
    }
    EXPECT_EQ(ds->GetRasterBand(b)->RasterIO(GF_Write, 0, 0, 400, 400, band.data(), 400, 400,
                                             GDT_Byte, 0, 0),
              CE_None);
  }
  GDALClose(ds);
  return path;
}

TEST(PlotsTest, OrthophotoBackgroundIsGeoreferenced) {
  const std::string dir = testing_util::MakeTempDir("ortho");
  const std::string tif = WriteTwoColourGeoTiff(dir);
  const LocalFrame frame(kOrigin);
  MapPlotData d;
  d.truth_path_en = {{-40, -40}, {40, 40}};  // view: -55..55 m both ways
  const MapPlot plot = PlotTrajectoryMap(d, {tif}, frame, 800);
  EXPECT_EQ(plot.ortho_tiles, 1);
  // Faded 70 % photo + 30 % white: red -> (77, 77, 255) BGR, blue -> (255, 77, 77).
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({-5, 10})), cv::Scalar(77, 77, 255)));
  EXPECT_TRUE(NearColour(At(plot.image, plot.view.ToPixel({5, 10})), cv::Scalar(255, 77, 77)));
  // The colour edge sits at east = 0 within a pixel or two (meridian convergence is tiny).
  const cv::Point2d edge = plot.view.ToPixel({0, 10});
  EXPECT_TRUE(NearColour(At(plot.image, edge + cv::Point2d(-3, 0)), cv::Scalar(77, 77, 255), 40));
  EXPECT_TRUE(NearColour(At(plot.image, edge + cv::Point2d(3, 0)), cv::Scalar(255, 77, 77), 40));
}

TEST(PlotsTest, MissingOrthoFallsBackToPlainBackground) {
  const LocalFrame frame(kOrigin);
  const MapPlot plot = PlotTrajectoryMap(StraightFlight(), {"/nonexistent/tile.tif"}, frame, 600);
  EXPECT_EQ(plot.ortho_tiles, 0);
  EXPECT_EQ(plot.image.cols, 600);
}

TEST(PlotsTest, ErrorPlotDrawsPointsAndWritesPng) {
  ErrorPlotSeries fused{"fused", {}, true};
  PoseErrorRecord r;
  r.status = PoseStatus::kLocalized;
  r.distance_flown_m = 100;
  r.horizontal_m = 5;
  fused.records.push_back(r);
  r.status = PoseStatus::kPredicted;
  r.distance_flown_m = 250;
  r.horizontal_m = 2;
  fused.records.push_back(r);
  const ErrorPlot plot = PlotErrorOverDistance({fused}, 1200, 600, {{150, 200}});
  // The denial band is shaded behind the series, outside it the background stays white.
  const cv::Point in_band = plot.ToPixel(175, 0.5 * plot.max_error_m + 0.37);
  EXPECT_TRUE(NearColour(plot.image.at<cv::Vec3b>(in_band.y, in_band.x), kDeniedColour));
  const cv::Point outside = plot.ToPixel(50, 0.5 * plot.max_error_m + 0.37);
  EXPECT_FALSE(NearColour(plot.image.at<cv::Vec3b>(outside.y, outside.x), kDeniedColour));
  EXPECT_EQ(plot.image.cols, 1200);
  EXPECT_EQ(plot.image.rows, 600);
  const cv::Point p = plot.ToPixel(100, 5);
  EXPECT_TRUE(NearColour(plot.image.at<cv::Vec3b>(p.y, p.x), kLocalizedColour));
  const cv::Point q = plot.ToPixel(250, 2);
  EXPECT_TRUE(NearColour(plot.image.at<cv::Vec3b>(q.y, q.x), kPredictedColour));

  const std::string path = testing_util::MakeTempDir("png") + "/error.png";
  ASSERT_TRUE(WritePng(path, plot.image).ok());
  const cv::Mat back = cv::imread(path);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(back.size(), plot.image.size());
  EXPECT_EQ(back.at<cv::Vec3b>(p.y, p.x), plot.image.at<cv::Vec3b>(p.y, p.x));
  EXPECT_FALSE(WritePng("/nonexistent/dir/x.png", plot.image).ok());
}

TEST(PlotsTest, NiceFloor) {
  EXPECT_DOUBLE_EQ(NiceFloor(37), 20);
  EXPECT_DOUBLE_EQ(NiceFloor(512), 500);
  EXPECT_DOUBLE_EQ(NiceFloor(0.17), 0.1);
}

}  // namespace
// Denial stretches: gaps between fixes over 5x the median interval (and 5 s), as distance flown
// along the truth, and a denial that lasts to the end of the flight.
TEST(GnssDenialStretches, GapsBecomeDistanceRanges) {
  const LocalFrame frame(GeodeticPoint{47.0, 8.0, 500.0});
  std::vector<TruthPose> truth;
  for (int i = 0; i < 100; ++i) {  // 2 m/s east, one pose a second
    TruthPose p;
    p.seq = i + 1;
    p.t = i;
    p.position = frame.ToGeodetic(Eigen::Vector3d(2.0 * i, 0, 0));
    truth.push_back(p);
  }
  std::vector<double> fixes;
  for (int i = 0; i <= 90; ++i) {
    if (i > 30 && i < 60) continue;  // denied between t = 30 and t = 60
    fixes.push_back(i);
  }
  const auto stretches = GnssDenialStretches(truth, fixes);
  ASSERT_EQ(stretches.size(), 2u);
  EXPECT_NEAR(stretches[0].first, 60, 1e-3);
  EXPECT_NEAR(stretches[0].second, 120, 1e-3);
  EXPECT_NEAR(stretches[1].first, 180, 1e-3);  // last fix at t = 90 ...
  EXPECT_NEAR(stretches[1].second, 198, 1e-3);  // ... to the end of the flight
  // Fixes every third keyframe are not denial; no fixes at all: nothing to say.
  std::vector<double> sparse;
  for (int i = 0; i < 100; i += 3) sparse.push_back(i);
  EXPECT_TRUE(GnssDenialStretches(truth, sparse).empty());
  EXPECT_TRUE(GnssDenialStretches(truth, {}).empty());
}

}  // namespace geoloc::eval
