// Map and error-over-distance plots.
#include "tests/eval/plots.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"

namespace geoloc::eval {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kBlack(0, 0, 0), kWhite(255, 255, 255);

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.55,
          const cv::Scalar& colour = kBlack, int thickness = 1) {
  cv::putText(img, s, at, kFont, scale, colour, thickness, cv::LINE_AA);
}

// Text with a white halo so it reads on the orthophoto.
void HaloText(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.55) {
  Text(img, s, at, scale, kWhite, 4);
  Text(img, s, at, scale, kBlack, 1);
}

cv::Point Fixed(const cv::Point2d& p) {  // 4-bit sub-pixel coordinates for cv drawing
  return {static_cast<int>(std::lround(p.x * 16)), static_cast<int>(std::lround(p.y * 16))};
}

void Line(cv::Mat& img, cv::Point2d a, cv::Point2d b, const cv::Scalar& c, int thickness) {
  cv::line(img, Fixed(a), Fixed(b), c, thickness, cv::LINE_AA, 4);
}

void Dot(cv::Mat& img, cv::Point2d p, int radius, const cv::Scalar& c, int thickness = cv::FILLED) {
  cv::circle(img, Fixed(p), radius * 16, c, thickness, cv::LINE_AA, 4);
}

void Cross(cv::Mat& img, cv::Point2d p, int r, const cv::Scalar& c, int thickness) {
  Line(img, p + cv::Point2d(-r, -r), p + cv::Point2d(r, r), c, thickness);
  Line(img, p + cv::Point2d(-r, r), p + cv::Point2d(r, -r), c, thickness);
}

void Square(cv::Mat& img, cv::Point2d p, int r, const cv::Scalar& fill) {
  const cv::Point c(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  cv::rectangle(img, c - cv::Point(r, r), c + cv::Point(r, r), fill, cv::FILLED);
  cv::rectangle(img, c - cv::Point(r, r), c + cv::Point(r, r), kBlack, 1);
}

void Diamond(cv::Mat& img, cv::Point2d p, int r, const cv::Scalar& fill) {
  const cv::Point c(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  std::vector<cv::Point> pts{c + cv::Point(0, -r), c + cv::Point(r, 0), c + cv::Point(0, r),
                             c + cv::Point(-r, 0)};
  cv::fillConvexPoly(img, pts, fill, cv::LINE_AA);
  cv::polylines(img, pts, true, kBlack, 1, cv::LINE_AA);
}

enum class Symbol { kLine, kDot, kRing, kCross, kSquare, kDiamond, kPlus };
struct LegendEntry {
  Symbol symbol;
  cv::Scalar colour;
  std::string label;
};

void DrawLegend(cv::Mat& img, cv::Point top_left, const std::vector<LegendEntry>& entries) {
  if (entries.empty()) return;
  int text_w = 0;
  for (const auto& e : entries) {
    int base = 0;
    text_w = std::max(text_w, cv::getTextSize(e.label, kFont, 0.5, 1, &base).width);
  }
  const int row_h = 22, w = 50 + text_w + 12, h = row_h * static_cast<int>(entries.size()) + 10;
  cv::Rect box(top_left, cv::Size(w, h));
  box &= cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat roi = img(box);
  cv::addWeighted(roi, 0.15, cv::Mat(roi.size(), roi.type(), kWhite), 0.85, 0, roi);
  cv::rectangle(img, box, kBlack, 1);
  for (size_t i = 0; i < entries.size(); ++i) {
    const auto& e = entries[i];
    const cv::Point2d s(top_left.x + 25, top_left.y + 16 + row_h * static_cast<int>(i));
    switch (e.symbol) {
      case Symbol::kLine:
        Line(img, s - cv::Point2d(14, 0), s + cv::Point2d(14, 0), kBlack, 5);
        Line(img, s - cv::Point2d(14, 0), s + cv::Point2d(14, 0), e.colour, 3);
        break;
      case Symbol::kDot:
        Dot(img, s, 5, e.colour);
        break;
      case Symbol::kRing:
        Dot(img, s, 5, e.colour, 2);
        break;
      case Symbol::kCross:
        Cross(img, s, 6, e.colour, 2);
        break;
      case Symbol::kSquare:
        Square(img, s, 5, e.colour);
        break;
      case Symbol::kDiamond:
        Diamond(img, s, 6, e.colour);
        break;
      case Symbol::kPlus:
        Line(img, s - cv::Point2d(7, 0), s + cv::Point2d(7, 0), e.colour, 2);
        Line(img, s - cv::Point2d(0, 7), s + cv::Point2d(0, 7), e.colour, 2);
        break;
    }
    Text(img, e.label, cv::Point(top_left.x + 50, static_cast<int>(s.y) + 5), 0.5);
  }
}

void DrawScaleBar(cv::Mat& img, const MapView& view) {
  const double width_m = view.width_px * view.metres_per_px;
  const double length_m = NiceFloor(0.25 * width_m);
  const int length_px = static_cast<int>(std::lround(length_m / view.metres_per_px));
  const cv::Point origin(20, img.rows - 25);
  cv::rectangle(img, origin + cv::Point(-6, -26), origin + cv::Point(length_px + 6, 10), kWhite,
                cv::FILLED);
  cv::rectangle(img, origin, origin + cv::Point(length_px / 2, 7), kBlack, cv::FILLED);
  cv::rectangle(img, origin + cv::Point(length_px / 2, 0), origin + cv::Point(length_px, 7), kBlack,
                1);
  cv::rectangle(img, origin, origin + cv::Point(length_px, 7), kBlack, 1);
  Text(img, "0", origin + cv::Point(-3, -6), 0.45);
  const std::string label = length_m >= 1000 ? absl::StrFormat("%g km", length_m / 1000)
                                             : absl::StrFormat("%g m", length_m);
  Text(img, label, origin + cv::Point(length_px - 12, -6), 0.45);
}

void DrawNorthArrow(cv::Mat& img) {
  const cv::Point tip(img.cols - 35, 25), base(img.cols - 35, 70);
  cv::arrowedLine(img, base, tip, kWhite, 6, cv::LINE_AA, 0, 0.35);
  cv::arrowedLine(img, base, tip, kBlack, 2, cv::LINE_AA, 0, 0.35);
  HaloText(img, "N", cv::Point(img.cols - 42, 90), 0.6);
}

}  // namespace

double NiceFloor(double value) {
  if (!(value > 0)) return 1;
  const double p = std::pow(10.0, std::floor(std::log10(value)));
  for (double m : {5.0, 2.0, 1.0}) {
    if (m * p <= value) return m * p;
  }
  return p;
}

cv::Scalar StatusColour(PoseStatus status) {
  switch (status) {
    case PoseStatus::kLocalized:
      return kLocalizedColour;
    case PoseStatus::kPredicted:
      return kPredictedColour;
    default:
      return kOtherColour;
  }
}

MapPlot PlotTrajectoryMap(const MapPlotData& data, const std::vector<std::string>& ortho_paths,
                          const LocalFrame& frame, int max_side_px) {
  std::vector<Eigen::Vector2d> extent = data.truth_path_en;
  extent.insert(extent.end(), data.truth_objects_en.begin(), data.truth_objects_en.end());
  extent.insert(extent.end(), data.truth_markers_en.begin(), data.truth_markers_en.end());
  if (extent.empty()) {
    for (const auto& r : data.estimates) extent.push_back(r.estimated_enu.head<2>());
  }
  MapPlot plot;
  plot.view = FitMapView(extent, max_side_px);
  const MapView& v = plot.view;
  plot.image = cv::Mat(v.height_px, v.width_px, CV_8UC3, cv::Scalar(235, 235, 235));
  if (!ortho_paths.empty()) {
    auto tiles = RenderOrthoBackground(ortho_paths, frame, v, plot.image);
    plot.ortho_tiles = tiles.ok() ? *tiles : 0;
  }
  cv::Mat& img = plot.image;
  if (plot.ortho_tiles > 0) {  // fade the photo so the overlay reads
    cv::addWeighted(img, 0.7, cv::Mat(img.size(), img.type(), kWhite), 0.3, 0, img);
  } else {  // plain background: a light grid at the scale-bar step
    const double step = NiceFloor(0.25 * v.width_px * v.metres_per_px);
    for (double e = std::ceil(v.min_east_m / step) * step;
         e < v.min_east_m + v.width_px * v.metres_per_px; e += step) {
      const int x = static_cast<int>(v.ToPixel({e, 0}).x);
      cv::line(img, {x, 0}, {x, img.rows}, cv::Scalar(215, 215, 215), 1);
    }
    for (double n = std::floor(v.max_north_m / step) * step;
         n > v.max_north_m - v.height_px * v.metres_per_px; n -= step) {
      const int y = static_cast<int>(v.ToPixel({0, n}).y);
      cv::line(img, {0, y}, {img.cols, y}, cv::Scalar(215, 215, 215), 1);
    }
  }
  // Truth path: green with a dark outline.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 1; i < data.truth_path_en.size(); ++i) {
      Line(img, v.ToPixel(data.truth_path_en[i - 1]), v.ToPixel(data.truth_path_en[i]),
           pass == 0 ? kBlack : kTruthColour, pass == 0 ? 6 : 4);
    }
  }
  if (!data.truth_path_en.empty()) {
    Dot(img, v.ToPixel(data.truth_path_en.front()), 7, kTruthColour);
    Dot(img, v.ToPixel(data.truth_path_en.front()), 7, kBlack, 1);
    HaloText(img, "start", Fixed(v.ToPixel(data.truth_path_en.front())) / 16 + cv::Point(10, -8),
             0.5);
  }
  // Estimates: thin line plus a dot per keyframe in its status colour.
  for (size_t i = 1; i < data.estimates.size(); ++i) {
    Line(img, v.ToPixel(data.estimates[i - 1].estimated_enu.head<2>()),
         v.ToPixel(data.estimates[i].estimated_enu.head<2>()),
         StatusColour(data.estimates[i].status), 2);
  }
  for (const auto& r : data.estimates) {
    Dot(img, v.ToPixel(r.estimated_enu.head<2>()), 3, StatusColour(r.status));
  }
  // Objects: true as yellow squares, estimates as red crosses joined to their truth.
  for (const auto& [est, truth] : data.objects_en) {
    if (truth) Line(img, v.ToPixel(est), v.ToPixel(*truth), kObjectEstimateColour, 1);
  }
  for (const auto& t : data.truth_objects_en) Square(img, v.ToPixel(t), 5, kObjectTruthColour);
  for (const auto& [est, truth] : data.objects_en) {
    Cross(img, v.ToPixel(est), 6, kWhite, 4);
    Cross(img, v.ToPixel(est), 6, kObjectEstimateColour, 2);
  }
  for (const auto& t : data.truth_markers_en) Diamond(img, v.ToPixel(t), 7, kMarkerTruthColour);
  for (const auto& e : data.estimated_markers_en) {
    const cv::Point2d p = v.ToPixel(e);
    Line(img, p - cv::Point2d(8, 0), p + cv::Point2d(8, 0), kMarkerEstimateColour, 2);
    Line(img, p - cv::Point2d(0, 8), p + cv::Point2d(0, 8), kMarkerEstimateColour, 2);
  }
  std::vector<LegendEntry> legend{{Symbol::kLine, kTruthColour, "true trajectory"}};
  bool has_loc = false, has_pred = false, has_other = false;
  for (const auto& r : data.estimates) {
    has_loc |= r.status == PoseStatus::kLocalized;
    has_pred |= r.status == PoseStatus::kPredicted;
    has_other |= r.status != PoseStatus::kLocalized && r.status != PoseStatus::kPredicted;
  }
  if (has_loc) legend.push_back({Symbol::kDot, kLocalizedColour, "estimate: LOCALIZED"});
  if (has_pred) legend.push_back({Symbol::kDot, kPredictedColour, "estimate: PREDICTED"});
  if (has_other) legend.push_back({Symbol::kDot, kOtherColour, "estimate: other status"});
  if (!data.truth_objects_en.empty())
    legend.push_back({Symbol::kSquare, kObjectTruthColour, "true object"});
  if (!data.objects_en.empty())
    legend.push_back({Symbol::kCross, kObjectEstimateColour, "estimated object"});
  if (!data.truth_markers_en.empty())
    legend.push_back({Symbol::kDiamond, kMarkerTruthColour, "true marker"});
  if (!data.estimated_markers_en.empty())
    legend.push_back({Symbol::kPlus, kMarkerEstimateColour, "estimated marker"});
  int title_h = 0;
  if (!data.title.empty()) {
    HaloText(img, data.title, cv::Point(12, 26), 0.65);
    title_h = 24;
  }
  DrawLegend(img, cv::Point(10, 12 + title_h), legend);
  DrawScaleBar(img, v);
  DrawNorthArrow(img);
  HaloText(img, plot.ortho_tiles > 0 ? "background: orthophoto" : "background: none (no GeoTIFF)",
           cv::Point(img.cols - 300, img.rows - 12), 0.45);
  return plot;
}

cv::Point ErrorPlot::ToPixel(double distance_m, double error_m) const {
  const double fx = distance_m / max_distance_m, fy = std::min(error_m / max_error_m, 1.0);
  return {plot_area.x + static_cast<int>(std::lround(fx * plot_area.width)),
          plot_area.y + plot_area.height - static_cast<int>(std::lround(fy * plot_area.height))};
}

ErrorPlot PlotErrorOverDistance(const std::vector<ErrorPlotSeries>& series, int width_px,
                                int height_px,
                                const std::vector<std::pair<double, double>>& shaded) {
  ErrorPlot plot;
  plot.image = cv::Mat(height_px, width_px, CV_8UC3, kWhite);
  plot.plot_area = cv::Rect(80, 50, width_px - 80 - 230, height_px - 110);  // legend on the right
  std::vector<double> errors;
  for (const auto& s : series) {
    for (const auto& r : s.records) {
      plot.max_distance_m = std::max(plot.max_distance_m, r.distance_flown_m);
      errors.push_back(r.horizontal_m);
    }
  }
  // The y range covers the 98th percentile; larger errors are pinned to the top edge.
  if (!errors.empty()) {
    std::sort(errors.begin(), errors.end());
    const double p98 = errors[static_cast<size_t>(0.98 * (errors.size() - 1))];
    plot.max_error_m = std::max(1.0, 1.1 * p98);
  }
  const double x_step = NiceFloor(plot.max_distance_m / 5),
               y_step = NiceFloor(plot.max_error_m / 5);
  plot.max_distance_m = std::ceil(plot.max_distance_m / x_step) * x_step;
  plot.max_error_m = std::ceil(plot.max_error_m / y_step) * y_step;
  cv::Mat& img = plot.image;
  const cv::Rect& a = plot.plot_area;
  const bool km = plot.max_distance_m >= 5000;
  for (const auto& [from_m, to_m] : shaded) {  // behind the grid and the series
    const int x0 = std::clamp(plot.ToPixel(from_m, 0).x, a.x, a.x + a.width);
    const int x1 = std::clamp(plot.ToPixel(to_m, 0).x, a.x, a.x + a.width);
    if (x1 > x0) cv::rectangle(img, cv::Rect(x0, a.y, x1 - x0, a.height), kDeniedColour, cv::FILLED);
  }
  for (double x = 0; x <= plot.max_distance_m + 1e-9; x += x_step) {
    const cv::Point p = plot.ToPixel(x, 0);
    cv::line(img, {p.x, a.y}, {p.x, a.y + a.height}, cv::Scalar(225, 225, 225), 1);
    const std::string label = absl::StrFormat("%g", km ? x / 1000 : x);
    int base = 0;
    const int w = cv::getTextSize(label, kFont, 0.45, 1, &base).width;
    Text(img, label, {p.x - w / 2, a.y + a.height + 20}, 0.45);
  }
  for (double y = 0; y <= plot.max_error_m + 1e-9; y += y_step) {
    const cv::Point p = plot.ToPixel(0, y);
    cv::line(img, {a.x, p.y}, {a.x + a.width, p.y}, cv::Scalar(225, 225, 225), 1);
    Text(img, absl::StrFormat("%g", y), {a.x - 55, p.y + 5}, 0.45);
  }
  cv::rectangle(img, a, kBlack, 1);
  Text(img, km ? "distance flown [km]" : "distance flown [m]",
       {a.x + a.width / 2 - 80, height_px - 18}, 0.55);
  Text(img, "horizontal error [m]", {10, 32}, 0.55);
  Text(img, "Horizontal position error vs distance flown", {a.x + a.width / 2 - 210, 30}, 0.65);
  // Rings (live) first so the filled fused dots stay visible on top; legend in series order.
  std::vector<const ErrorPlotSeries*> order;
  for (const auto& s : series)
    if (!s.filled) order.push_back(&s);
  for (const auto& s : series)
    if (s.filled) order.push_back(&s);
  std::map<const ErrorPlotSeries*, std::vector<LegendEntry>> entries;
  for (const ErrorPlotSeries* sp : order) {
    const ErrorPlotSeries& s = *sp;
    if (s.records.empty()) continue;
    // Thin connecting line, then markers per status.
    for (size_t i = 1; s.filled && i < s.records.size(); ++i) {
      cv::line(img, plot.ToPixel(s.records[i - 1].distance_flown_m, s.records[i - 1].horizontal_m),
               plot.ToPixel(s.records[i].distance_flown_m, s.records[i].horizontal_m),
               cv::Scalar(170, 170, 170), 1, cv::LINE_AA);
    }
    bool seen[3] = {false, false, false};
    for (const auto& r : s.records) {
      const cv::Point p = plot.ToPixel(r.distance_flown_m, r.horizontal_m);
      const cv::Scalar c = StatusColour(r.status);
      cv::circle(img, p, s.filled ? 4 : 5, c, s.filled ? cv::FILLED : 2, cv::LINE_AA);
      if (r.horizontal_m > plot.max_error_m) {  // off-scale marker
        cv::drawMarker(img, {p.x, a.y + 8}, c, cv::MARKER_TRIANGLE_UP, 10, 2);
      }
      seen[r.status == PoseStatus::kLocalized   ? 0
           : r.status == PoseStatus::kPredicted ? 1
                                                : 2] = true;
    }
    const Symbol sym = s.filled ? Symbol::kDot : Symbol::kRing;
    auto& legend = entries[sp];
    if (seen[0]) legend.push_back({sym, kLocalizedColour, s.name + ": LOCALIZED"});
    if (seen[1]) legend.push_back({sym, kPredictedColour, s.name + ": PREDICTED"});
    if (seen[2]) legend.push_back({sym, kOtherColour, s.name + ": other status"});
  }
  std::vector<LegendEntry> legend;
  for (const auto& s : series) {
    const auto& e = entries[&s];
    legend.insert(legend.end(), e.begin(), e.end());
  }
  const bool any_series = !legend.empty();
  if (!shaded.empty()) legend.push_back({Symbol::kSquare, kDeniedColour, "GNSS denied"});
  if (!any_series) {
    Text(img, "n/a (no keyframe with a position and ground truth)", {a.x + 40, a.y + a.height / 2},
         0.7);
  }
  DrawLegend(img, {a.x + a.width + 15, a.y}, legend);
  return plot;
}

absl::Status WritePng(const std::string& path, const cv::Mat& image) {
  try {
    if (!cv::imwrite(path, image)) return absl::InternalError("cannot write " + path);
  } catch (const cv::Exception& e) {
    return absl::InternalError("cannot write " + path + ": " + e.what());
  }
  return absl::OkStatus();
}

}  // namespace geoloc::eval
