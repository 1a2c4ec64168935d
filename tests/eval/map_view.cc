// MapView fitting and the GDAL orthophoto background (sampled through a coarse PROJ grid).
#include "tests/eval/map_view.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <gdal_priv.h>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"

namespace geoloc::eval {

MapView FitMapView(const std::vector<Eigen::Vector2d>& points_en, int max_side_px,
                   double margin_fraction, double min_margin_m, double min_extent_m) {
  Eigen::Vector2d lo(0, 0), hi(0, 0);
  if (!points_en.empty()) {
    lo = hi = points_en.front();
    for (const auto& p : points_en) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1.0);
  const double margin = std::max(margin_fraction * extent, min_margin_m);
  lo -= Eigen::Vector2d::Constant(margin);
  hi += Eigen::Vector2d::Constant(margin);
  for (int axis = 0; axis < 2; ++axis) {  // enforce a minimum extent about the centre
    const double size = hi[axis] - lo[axis];
    if (size < min_extent_m) {
      lo[axis] -= 0.5 * (min_extent_m - size);
      hi[axis] += 0.5 * (min_extent_m - size);
    }
  }
  MapView view;
  const Eigen::Vector2d size = hi - lo;
  view.metres_per_px = size.maxCoeff() / max_side_px;
  view.width_px = std::max(1, static_cast<int>(std::ceil(size.x() / view.metres_per_px - 1e-6)));
  view.height_px = std::max(1, static_cast<int>(std::ceil(size.y() / view.metres_per_px - 1e-6)));
  view.min_east_m = lo.x();
  view.max_north_m = hi.y();
  return view;
}

namespace {

constexpr int kGrid = 24;  // PROJ samples per side; the mapping is smooth over a map crop

// Renders one tile. Returns true when it contributed pixels.
bool RenderTile(const std::string& path, const LocalFrame& frame, const MapView& view,
                cv::Mat& canvas, bool* opened) {
  GDALDataset* ds = static_cast<GDALDataset*>(GDALOpen(path.c_str(), GA_ReadOnly));
  *opened = ds != nullptr;
  if (ds == nullptr) return false;
  struct Closer {
    GDALDataset* d;
    ~Closer() { GDALClose(d); }
  } closer{ds};
  double gt[6], inv[6];
  const char* wkt = ds->GetProjectionRef();
  if (ds->GetGeoTransform(gt) != CE_None || wkt == nullptr || wkt[0] == '\0' ||
      !GDALInvGeoTransform(gt, inv) || ds->GetRasterCount() < 1) {
    return false;
  }
  auto transform = CrsTransform::Create("EPSG:4326", wkt);
  if (!transform.ok()) return false;
  // Tile pixel coordinates at a kGrid x kGrid lattice over the canvas.
  cv::Mat grid_x(kGrid, kGrid, CV_64F), grid_y(kGrid, kGrid, CV_64F);
  double min_c = std::numeric_limits<double>::infinity(), min_r = min_c, max_c = -min_c,
         max_r = -min_c;
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const double px = static_cast<double>(i) * view.width_px / (kGrid - 1);
      const double py = static_cast<double>(j) * view.height_px / (kGrid - 1);
      const Eigen::Vector2d en = view.ToEnu(px, py);
      const GeodeticPoint g = frame.ToGeodetic(Eigen::Vector3d(en.x(), en.y(), 0.0));
      auto xy = transform->Forward(Eigen::Vector3d(g.longitude_deg, g.latitude_deg, 0.0));
      if (!xy.ok()) return false;
      const double col = inv[0] + inv[1] * xy->x() + inv[2] * xy->y();
      const double row = inv[3] + inv[4] * xy->x() + inv[5] * xy->y();
      grid_x.at<double>(j, i) = col;
      grid_y.at<double>(j, i) = row;
      min_c = std::min(min_c, col);
      max_c = std::max(max_c, col);
      min_r = std::min(min_r, row);
      max_r = std::max(max_r, row);
    }
  }
  const int raster_w = ds->GetRasterXSize(), raster_h = ds->GetRasterYSize();
  const int x0 = std::clamp(static_cast<int>(std::floor(min_c)) - 1, 0, raster_w);
  const int y0 = std::clamp(static_cast<int>(std::floor(min_r)) - 1, 0, raster_h);
  const int x1 = std::clamp(static_cast<int>(std::ceil(max_c)) + 1, 0, raster_w);
  const int y1 = std::clamp(static_cast<int>(std::ceil(max_r)) + 1, 0, raster_h);
  if (x1 - x0 < 2 || y1 - y0 < 2) return false;  // no overlap
  // Read the window at roughly canvas resolution (GDAL averages while decimating).
  const double tile_px_per_canvas_px =
      std::max((max_c - min_c) / view.width_px, (max_r - min_r) / view.height_px);
  const double factor = std::max(1.0, std::floor(tile_px_per_canvas_px));
  const int buf_w = std::max(2, static_cast<int>((x1 - x0) / factor));
  const int buf_h = std::max(2, static_cast<int>((y1 - y0) / factor));
  const int bands = ds->GetRasterCount() >= 3 ? 3 : 1;
  int band_map[3] = {3, 2, 1};  // BGR for OpenCV
  if (bands == 1) band_map[0] = 1;
  cv::Mat buffer(buf_h, buf_w, bands == 3 ? CV_8UC3 : CV_8UC1);
  GDALRasterIOExtraArg extra;
  INIT_RASTERIO_EXTRA_ARG(extra);
  extra.eResampleAlg = factor > 1 ? GRIORA_Average : GRIORA_NearestNeighbour;
  if (ds->RasterIO(GF_Read, x0, y0, x1 - x0, y1 - y0, buffer.data, buf_w, buf_h, GDT_Byte, bands,
                   band_map, bands, static_cast<GSpacing>(buffer.step[0]), 1, &extra) != CE_None) {
    return false;
  }
  if (bands == 1) cv::cvtColor(buffer, buffer, cv::COLOR_GRAY2BGR);
  const double sx = static_cast<double>(buf_w) / (x1 - x0),
               sy = static_cast<double>(buf_h) / (y1 - y0);
  // Per-pixel maps by bilinear interpolation of the lattice.
  cv::Mat map_x(view.height_px, view.width_px, CV_32F),
      map_y(view.height_px, view.width_px, CV_32F);
  for (int y = 0; y < view.height_px; ++y) {
    const double gy = (y + 0.5) * (kGrid - 1) / view.height_px;
    const int j = std::min(static_cast<int>(gy), kGrid - 2);
    const double fy = gy - j;
    for (int x = 0; x < view.width_px; ++x) {
      const double gx = (x + 0.5) * (kGrid - 1) / view.width_px;
      const int i = std::min(static_cast<int>(gx), kGrid - 2);
      const double fx = gx - i;
      auto lerp = [&](const cv::Mat& g) {
        return (1 - fy) * ((1 - fx) * g.at<double>(j, i) + fx * g.at<double>(j, i + 1)) +
               fy * ((1 - fx) * g.at<double>(j + 1, i) + fx * g.at<double>(j + 1, i + 1));
      };
      // Tile pixel (col,row) corner convention -> buffer pixel-centre convention.
      map_x.at<float>(y, x) = static_cast<float>((lerp(grid_x) - x0) * sx - 0.5);
      map_y.at<float>(y, x) = static_cast<float>((lerp(grid_y) - y0) * sy - 0.5);
    }
  }
  cv::remap(buffer, canvas, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  return true;
}

}  // namespace

absl::StatusOr<int> RenderOrthoBackground(const std::vector<std::string>& geotiff_paths,
                                          const LocalFrame& frame, const MapView& view,
                                          cv::Mat& canvas) {
  GDALAllRegister();
  CPLPushErrorHandler(CPLQuietErrorHandler);
  int contributed = 0, opened_count = 0;
  for (const std::string& path : geotiff_paths) {
    bool opened = false;
    try {
      if (RenderTile(path, frame, view, canvas, &opened)) ++contributed;
    } catch (const cv::Exception&) {
      // A tile OpenCV cannot remap is skipped like one outside the view.
    }
    if (opened) ++opened_count;
  }
  CPLPopErrorHandler();
  if (!geotiff_paths.empty() && opened_count == 0) {
    return absl::InternalError("GDAL could not open any orthophoto tile");
  }
  return contributed;
}

}  // namespace geoloc::eval
