// The evaluator's pictures (OpenCV drawing, written as PNG): true vs estimated trajectory,
// objects and markers over the orthophoto crop with legend, scale bar and north arrow; and
// horizontal error against distance flown, one colour per pose status.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "tests/eval/eval_inputs.h"
#include "tests/eval/map_view.h"
#include "tests/eval/trajectory_metrics.h"

namespace geoloc::eval {

// BGR colours shared by the plots (and asserted by the tests).
inline const cv::Scalar kTruthColour(40, 200, 40);
inline const cv::Scalar kLocalizedColour(230, 110, 20);
inline const cv::Scalar kPredictedColour(0, 140, 255);
inline const cv::Scalar kDeniedColour(250, 228, 200);  // GNSS-denial bands (light blue)
inline const cv::Scalar kOtherColour(150, 150, 150);
inline const cv::Scalar kObjectTruthColour(0, 230, 255);
inline const cv::Scalar kObjectEstimateColour(40, 40, 230);
inline const cv::Scalar kMarkerTruthColour(255, 255, 255);
inline const cv::Scalar kMarkerEstimateColour(230, 0, 230);
cv::Scalar StatusColour(PoseStatus status);

struct MapPlotData {
  std::vector<Eigen::Vector2d> truth_path_en;  // every ground-truth frame
  std::vector<PoseErrorRecord> estimates;      // fused keyframes with positions
  std::vector<Eigen::Vector2d> truth_objects_en;
  std::vector<std::pair<Eigen::Vector2d, std::optional<Eigen::Vector2d>>> objects_en;  // est, truth
  std::vector<Eigen::Vector2d> truth_markers_en;
  std::vector<Eigen::Vector2d> estimated_markers_en;
  std::string title;
};

struct MapPlot {
  cv::Mat image;  // CV_8UC3
  MapView view;
  int ortho_tiles = 0;  // tiles drawn as background (0: plain background)
};

// Draws the map plot; the view fits the truth path, truth objects and markers (estimates
// far outside are clipped). Orthophoto tiles that fail are skipped (plain background).
MapPlot PlotTrajectoryMap(const MapPlotData& data, const std::vector<std::string>& ortho_paths,
                          const LocalFrame& frame, int max_side_px = 1400);

struct ErrorPlotSeries {
  std::string name;  // e.g. "fused", "live"
  std::vector<PoseErrorRecord> records;
  bool filled = true;  // filled dots (fused) or rings (live)
};

struct ErrorPlot {
  cv::Mat image;
  cv::Rect plot_area;  // pixel rectangle of the axes
  double max_distance_m = 1, max_error_m = 1;
  // Pixel of (distance, error) in the axes.
  cv::Point ToPixel(double distance_m, double error_m) const;
};

// `shaded` distance ranges (m) are drawn as grey bands behind the series, labelled "GNSS denied"
// in the legend (GnssDenialStretches).
ErrorPlot PlotErrorOverDistance(const std::vector<ErrorPlotSeries>& series, int width_px = 1200,
                                int height_px = 600,
                                const std::vector<std::pair<double, double>>& shaded = {});

// cv::imwrite with error handling; INTERNAL when OpenCV cannot write the file.
absl::Status WritePng(const std::string& path, const cv::Mat& image);

// "Nice" round value (1, 2 or 5 x 10^k) not above `value`.
double NiceFloor(double value);

}  // namespace geoloc::eval
