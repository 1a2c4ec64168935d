// ImportXyzDirectory (db/importers/ortho_importer.h): the tiles of one zoom level of a
// DIR/z/x/y.png web-mercator pyramid are stitched into one EPSG:3857 mosaic (missing tiles are
// no-data) and imported like any raster, so tiles get the usual overlap and features.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <system_error>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "db/importers/ortho_importer.h"

namespace geoloc {
namespace {

constexpr double kMercatorHalfWorldM = 20037508.342789244;  // pi * 6378137
constexpr int64_t kMaxMosaicPixels = 400'000'000;

bool ParseIndex(const std::string& text, int* value) {
  return absl::SimpleAtoi(text, value) && *value >= 0;
}

}  // namespace

absl::StatusOr<ImportReport> ImportXyzDirectory(Database* db, const LocalFrame& frame,
                                                const std::string& dir, int zoom,
                                                const OrthoImportOptions& options) {
  namespace fs = std::filesystem;
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  std::error_code error;
  if (!fs::is_directory(dir, error)) {
    return absl::NotFoundError(absl::StrCat(dir, ": not a directory"));
  }
  if (zoom < 0) {
    for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
      int z = 0;
      if (entry.is_directory() && ParseIndex(entry.path().filename().string(), &z)) {
        zoom = std::max(zoom, z);
      }
    }
    if (zoom < 0) return absl::NotFoundError(absl::StrCat(dir, ": no zoom directories (z/x/y)"));
  }
  if (zoom > 30) return absl::InvalidArgumentError("XYZ zoom above 30");
  // (x, y) -> file of every tile at this zoom.
  std::map<std::pair<int, int>, fs::path> files;
  const fs::path zoom_dir = fs::path(dir) / std::to_string(zoom);
  for (const fs::directory_entry& x_entry : fs::directory_iterator(zoom_dir, error)) {
    int x = 0;
    if (!x_entry.is_directory() || !ParseIndex(x_entry.path().filename().string(), &x)) continue;
    for (const fs::directory_entry& y_entry : fs::directory_iterator(x_entry.path(), error)) {
      const std::string ext = y_entry.path().extension().string();
      int y = 0;
      if (!y_entry.is_regular_file() ||
          (ext != ".png" && ext != ".jpg" && ext != ".jpeg" && ext != ".webp") ||
          !ParseIndex(y_entry.path().stem().string(), &y)) {
        continue;
      }
      files[{x, y}] = y_entry.path();
    }
  }
  if (files.empty()) {
    return absl::NotFoundError(absl::StrCat(zoom_dir.string(), ": no x/y tiles at zoom ", zoom));
  }
  int min_x = INT32_MAX, max_x = -1, min_y = INT32_MAX, max_y = -1;
  for (const auto& [xy, path] : files) {
    min_x = std::min(min_x, xy.first), max_x = std::max(max_x, xy.first);
    min_y = std::min(min_y, xy.second), max_y = std::max(max_y, xy.second);
  }
  const cv::Mat first = cv::imread(files.begin()->second.string(), cv::IMREAD_COLOR);
  if (first.empty() || first.cols != first.rows) {
    return absl::InvalidArgumentError(
        absl::StrCat(files.begin()->second.string(), ": not a square tile image"));
  }
  const int tile = first.cols;
  const int64_t width = static_cast<int64_t>(max_x - min_x + 1) * tile;
  const int64_t height = static_cast<int64_t>(max_y - min_y + 1) * tile;
  if (width * height > kMaxMosaicPixels) {
    return absl::ResourceExhaustedError(absl::StrCat("XYZ mosaic of ", width, "x", height,
                                                     " px exceeds ", kMaxMosaicPixels, " pixels"));
  }
  cv::Mat mosaic(static_cast<int>(height), static_cast<int>(width), CV_8UC3, cv::Scalar::all(0));
  cv::Mat valid(mosaic.size(), CV_8UC1, cv::Scalar(0));
  for (const auto& [xy, path] : files) {
    cv::Mat image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
    if (image.empty() || image.cols != tile || image.rows != tile) {
      return absl::InvalidArgumentError(
          absl::StrCat(path.string(), ": unreadable or not ", tile, "x", tile, " px"));
    }
    cv::Mat alpha;
    if (image.channels() == 4) {
      cv::extractChannel(image, alpha, 3);
      cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
    } else if (image.channels() == 1) {
      cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
    }
    if (image.depth() != CV_8U) image.convertTo(image, CV_8U, 1.0 / 256);
    const cv::Rect roi((xy.first - min_x) * tile, (xy.second - min_y) * tile, tile, tile);
    image.copyTo(mosaic(roi));
    if (alpha.empty()) {
      valid(roi).setTo(255);
    } else {
      valid(roi).setTo(255, alpha > 0);
    }
  }
  const double tile_m = 2 * kMercatorHalfWorldM / std::ldexp(1.0, zoom);
  RasterGrid grid;
  grid.crs = "EPSG:3857";
  grid.width_px = mosaic.cols;
  grid.height_px = mosaic.rows;
  grid.geotransform[0] = -kMercatorHalfWorldM + min_x * tile_m;
  grid.geotransform[1] = tile_m / tile;
  grid.geotransform[2] = 0;
  grid.geotransform[3] = kMercatorHalfWorldM - min_y * tile_m;
  grid.geotransform[4] = 0;
  grid.geotransform[5] = -tile_m / tile;
  const std::string name =
      options.source_name.empty()
          ? absl::StrCat("xyz:",
                         fs::path(dir).lexically_normal().filename().string().empty()
                             ? fs::path(dir).lexically_normal().parent_path().filename().string()
                             : fs::path(dir).lexically_normal().filename().string(),
                         "/z", zoom)
          : options.source_name;
  std::unique_ptr<RasterSource> raster = MakeMatRaster(mosaic, valid, grid);
  return ImportOrthoRaster(db, frame, *raster, name, options);
}

}  // namespace geoloc
