// Ortho and DEM tiling into the map store (db/importers/ortho_importer.h). The XYZ mosaic lives
// in xyz_importer.cc.
#include "db/importers/ortho_importer.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geo/raster_georeference.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

// Windows of `tile` px advancing by tile - overlap, each adding new pixels.
std::vector<cv::Rect> TileWindows(int width, int height, int tile, int overlap,
                                  std::vector<cv::Point>* index) {
  std::vector<cv::Rect> windows;
  const int stride = tile - overlap;
  int row = 0;
  for (int y = 0; y == 0 || y + overlap < height; y += stride, ++row) {
    int col = 0;
    for (int x = 0; x == 0 || x + overlap < width; x += stride, ++col) {
      windows.emplace_back(x, y, std::min(tile, width - x), std::min(tile, height - y));
      index->emplace_back(col, row);
    }
  }
  return windows;
}

RasterGrid SubGrid(const RasterGrid& grid, const cv::Rect& window) {
  RasterGrid sub = grid;
  const double* gt = grid.geotransform;
  sub.geotransform[0] = gt[0] + window.x * gt[1] + window.y * gt[2];
  sub.geotransform[3] = gt[3] + window.x * gt[4] + window.y * gt[5];
  sub.width_px = window.width;
  sub.height_px = window.height;
  return sub;
}

void Extend(EnuBox* coverage, const EnuBox& box, bool first) {
  if (first) {
    *coverage = box;
    return;
  }
  coverage->min_east_m = std::min(coverage->min_east_m, box.min_east_m);
  coverage->min_north_m = std::min(coverage->min_north_m, box.min_north_m);
  coverage->max_east_m = std::max(coverage->max_east_m, box.max_east_m);
  coverage->max_north_m = std::max(coverage->max_north_m, box.max_north_m);
}

absl::StatusOr<EnuBox> Footprint(const RasterGrid& grid, const LocalFrame& frame, double* gsd_m) {
  GEOLOC_ASSIGN_OR_RETURN(RasterToEnu map, RasterToEnu::Create(grid, frame, 64));
  if (gsd_m != nullptr) *gsd_m = map.gsd_m();
  const Eigen::Vector4d b = map.Bounds();
  return EnuBox{b[0], b[1], b[2], b[3]};
}

std::string DefaultName(const std::string& path) {
  return std::filesystem::path(path).filename().string();
}

}  // namespace

absl::Status OrthoImportOptions::Validate() const {
  if (tile_px < 64 || tile_px > 8192) return absl::InvalidArgumentError("tile_px in [64, 8192]");
  if (overlap_px < 0 || overlap_px * 2 > tile_px) {
    return absl::InvalidArgumentError("overlap_px must be in [0, tile_px / 2]");
  }
  GEOLOC_RETURN_IF_ERROR(features.Validate());
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return absl::InvalidArgumentError("jpeg_quality must be in [1, 100]");
  }
  if (!(min_valid_fraction >= 0 && min_valid_fraction <= 1)) {
    return absl::InvalidArgumentError("min_valid_fraction must be in [0, 1]");
  }
  return absl::OkStatus();
}

absl::Status DemImportOptions::Validate() const {
  if (tile_px < 2 || tile_px > 8192) return absl::InvalidArgumentError("tile_px in [2, 8192]");
  if (!std::isfinite(geoid_offset_m)) return absl::InvalidArgumentError("geoid_offset_m");
  return absl::OkStatus();
}

absl::StatusOr<ImportReport> ImportOrthoRaster(Database* db, const LocalFrame& frame,
                                               const RasterSource& raster,
                                               const std::string& source_name,
                                               const OrthoImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  if (source_name.empty()) return absl::InvalidArgumentError("source name must not be empty");
  const RasterGrid& grid = raster.grid();
  ImportReport report;
  report.source_name = source_name;
  report.crs = grid.crs;
  // Check the georeference as a whole before writing anything.
  GEOLOC_ASSIGN_OR_RETURN(EnuBox whole, Footprint(grid, frame, &report.gsd_m));
  (void)whole;
  std::vector<cv::Point> index;
  const std::vector<cv::Rect> windows =
      TileWindows(grid.width_px, grid.height_px, options.tile_px, options.overlap_px, &index);

  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<ReferenceBatch> batch, db->BeginReferenceBatch());
  GEOLOC_ASSIGN_OR_RETURN(report.replaced,
                          batch->DeleteOrthoTilesByPrefix(absl::StrCat(source_name, "/")));
  for (size_t w = 0; w < windows.size(); ++w) {
    const cv::Rect& window = windows[w];
    cv::Mat bgr, valid;
    GEOLOC_RETURN_IF_ERROR(raster.ReadImage(window, &bgr, &valid));
    if (cv::countNonZero(valid) < options.min_valid_fraction * window.area()) {
      ++report.skipped_tiles;
      continue;
    }
    bgr.setTo(cv::Scalar::all(0), valid == 0);
    OrthoTileRecord tile;
    tile.name = absl::StrFormat("%s/r%d_c%d", source_name, index[w].y, index[w].x);
    const RasterGrid sub = SubGrid(grid, window);
    tile.crs = sub.crs;
    std::memcpy(tile.geotransform, sub.geotransform, sizeof(tile.geotransform));
    tile.width_px = window.width;
    tile.height_px = window.height;
    GEOLOC_ASSIGN_OR_RETURN(tile.footprint, Footprint(sub, frame, nullptr));
    std::vector<uchar> encoded;
    try {
      const std::vector<int> params =
          options.jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality}
                       : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 3};
      if (!cv::imencode(options.jpeg ? ".jpg" : ".png", bgr, encoded, params)) {
        return absl::InternalError(absl::StrCat("cannot encode tile ", tile.name));
      }
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrCat("cannot encode tile ", tile.name, ": ", e.what()));
    }
    tile.image_png.assign(encoded.begin(), encoded.end());
    GEOLOC_ASSIGN_OR_RETURN(const int64_t id, batch->InsertOrthoTile(tile));
    Extend(&report.coverage, tile.footprint, report.tiles == 0);
    ++report.tiles;
    // Features away from no-data borders (they would describe the border, not the ground).
    cv::Mat mask;
    cv::erode(valid, mask, cv::Mat(), cv::Point(-1, -1), 6);
    for (FeatureDetector detector : options.detectors) {
      FeatureOptions feature_options = options.features;
      feature_options.detector = detector;
      GEOLOC_ASSIGN_OR_RETURN(Features features, ExtractFeatures(bgr, feature_options, mask));
      FeatureRecord record;
      record.kind = ReferenceKind::kOrthoTile;
      record.reference_id = id;
      record.detector = FeatureDetectorName(detector);
      record.params = feature_options.ToParams();
      record.count = static_cast<int>(features.keypoints.size());
      record.keypoints = EncodeKeypoints(features.keypoints);
      record.descriptors = EncodeDescriptors(features.descriptors);
      record.descriptor_bytes = features.descriptors.cols;
      GEOLOC_RETURN_IF_ERROR(batch->InsertFeatures(record));
      report.features += record.count;
    }
  }
  if (report.tiles == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat(source_name, ": the raster holds no valid pixels; nothing imported"));
  }
  GEOLOC_RETURN_IF_ERROR(batch->Commit());
  return report;
}

absl::StatusOr<ImportReport> ImportOrthoFile(Database* db, const LocalFrame& frame,
                                             const std::string& path,
                                             const OrthoImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<RasterSource> raster,
                          OpenGdalRaster(path, options.crs_override));
  const std::string name = options.source_name.empty() ? DefaultName(path) : options.source_name;
  return ImportOrthoRaster(db, frame, *raster, name, options);
}

absl::StatusOr<ImportReport> ImportDemFile(Database* db, const LocalFrame& frame,
                                           const std::string& path,
                                           const DemImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<RasterSource> raster,
                          OpenGdalRaster(path, options.crs_override));
  const RasterGrid& grid = raster->grid();
  ImportReport report;
  report.source_name = options.source_name.empty() ? DefaultName(path) : options.source_name;
  report.crs = grid.crs;
  GEOLOC_ASSIGN_OR_RETURN(EnuBox whole, Footprint(grid, frame, &report.gsd_m));
  (void)whole;
  // Neighbours share one posting so bilinear lookups never fall in a gap between tiles.
  std::vector<cv::Point> index;
  const std::vector<cv::Rect> windows =
      TileWindows(grid.width_px, grid.height_px, options.tile_px, 1, &index);
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<ReferenceBatch> batch, db->BeginReferenceBatch());
  GEOLOC_ASSIGN_OR_RETURN(report.replaced,
                          batch->DeleteDemTilesByPrefix(absl::StrCat(report.source_name, "/")));
  for (size_t w = 0; w < windows.size(); ++w) {
    cv::Mat heights;
    GEOLOC_RETURN_IF_ERROR(raster->ReadHeights(windows[w], &heights));
    cv::Mat finite = heights == heights;  // false for NaN
    if (cv::countNonZero(finite) == 0) {
      ++report.skipped_tiles;
      continue;
    }
    heights += options.geoid_offset_m;
    DemTileRecord tile;
    tile.name = absl::StrFormat("%s/r%d_c%d", report.source_name, index[w].y, index[w].x);
    const RasterGrid sub = SubGrid(grid, windows[w]);
    tile.crs = sub.crs;
    std::memcpy(tile.geotransform, sub.geotransform, sizeof(tile.geotransform));
    tile.width_px = windows[w].width;
    tile.height_px = windows[w].height;
    tile.heights.assign(reinterpret_cast<const char*>(heights.data),
                        heights.total() * sizeof(float));
    GEOLOC_ASSIGN_OR_RETURN(tile.footprint, Footprint(sub, frame, nullptr));
    GEOLOC_RETURN_IF_ERROR(batch->InsertDemTile(tile).status());
    Extend(&report.coverage, tile.footprint, report.tiles == 0);
    ++report.tiles;
  }
  if (report.tiles == 0) {
    return absl::FailedPreconditionError(absl::StrCat(path, ": the DEM holds no valid heights"));
  }
  GEOLOC_RETURN_IF_ERROR(batch->Commit());
  return report;
}

}  // namespace geoloc
