// GDAL-backed RasterSource (db/importers/gdal_raster.h). GDAL reports errors through a global
// handler; a scoped quiet handler keeps them off stderr and CPLGetLastErrorMsg() names them.
#include "db/importers/gdal_raster.h"

#include <cmath>
#include <cstring>
#include <mutex>
#include <vector>

#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

void RegisterGdal() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

class QuietGdalErrors {
 public:
  QuietGdalErrors() {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    CPLErrorReset();
  }
  ~QuietGdalErrors() { CPLPopErrorHandler(); }
  static std::string Last() {
    const char* message = CPLGetLastErrorMsg();
    return message != nullptr && *message ? message : "unknown GDAL error";
  }
};

class GdalRaster : public RasterSource {
 public:
  GdalRaster(GDALDataset* dataset, RasterGrid grid, std::string path)
      : dataset_(dataset), grid_(std::move(grid)), path_(std::move(path)) {
    bands_ = dataset_->GetRasterCount();
    GDALRasterBand* first = dataset_->GetRasterBand(1);
    int has_nodata = 0;
    nodata_ = first->GetNoDataValue(&has_nodata);
    has_nodata_ = has_nodata != 0;
    type_ = first->GetRasterDataType();
    if (bands_ == 4 || (bands_ >= 2 && dataset_->GetRasterBand(bands_)->GetColorInterpretation() ==
                                           GCI_AlphaBand)) {
      alpha_band_ = bands_;
    }
    color_bands_ = alpha_band_ > 0 ? bands_ - 1 : bands_;
    if (type_ != GDT_Byte) {
      // Stretch other types to 8 bits by the first band's (approximate) range.
      double range[2] = {0, 255};
      if (first->ComputeRasterMinMax(TRUE, range) == CE_None && range[1] > range[0]) {
        offset_ = range[0];
        scale_ = 255.0 / (range[1] - range[0]);
      }
    }
  }
  ~GdalRaster() override { GDALClose(dataset_); }

  const RasterGrid& grid() const override { return grid_; }

  absl::Status ReadImage(const cv::Rect& window, cv::Mat* bgr, cv::Mat* valid) const override {
    QuietGdalErrors quiet;
    const int w = window.width, h = window.height;
    std::vector<cv::Mat> planes;
    cv::Mat any_valid(h, w, CV_8UC1, cv::Scalar(0));
    for (int b = 1; b <= std::min(color_bands_, 3); ++b) {
      cv::Mat plane(h, w, CV_64F);
      if (dataset_->GetRasterBand(b)->RasterIO(GF_Read, window.x, window.y, w, h, plane.data, w, h,
                                               GDT_Float64, 0, 0) != CE_None) {
        return absl::InvalidArgumentError(
            absl::StrCat(path_, ": cannot read pixels: ", QuietGdalErrors::Last()));
      }
      if (has_nodata_) any_valid |= (plane != nodata_);
      cv::Mat bytes;
      plane.convertTo(bytes, CV_8U, scale_, -offset_ * scale_);
      planes.push_back(bytes);
    }
    if (!has_nodata_) any_valid.setTo(255);
    if (alpha_band_ > 0) {
      cv::Mat alpha(h, w, CV_8UC1);
      if (dataset_->GetRasterBand(alpha_band_)
              ->RasterIO(GF_Read, window.x, window.y, w, h, alpha.data, w, h, GDT_Byte, 0, 0) !=
          CE_None) {
        return absl::InvalidArgumentError(
            absl::StrCat(path_, ": cannot read alpha: ", QuietGdalErrors::Last()));
      }
      any_valid &= (alpha > 0);
    }
    if (planes.size() == 1) {
      cv::cvtColor(planes[0], *bgr, cv::COLOR_GRAY2BGR);
    } else {
      while (planes.size() < 3) planes.push_back(planes.back());
      cv::merge(std::vector<cv::Mat>{planes[2], planes[1], planes[0]}, *bgr);  // RGB -> BGR
    }
    *valid = any_valid;
    return absl::OkStatus();
  }

  absl::Status ReadHeights(const cv::Rect& window, cv::Mat* heights) const override {
    if (bands_ != 1) {
      return absl::FailedPreconditionError(
          absl::StrCat(path_, ": a DEM must have one band, this raster has ", bands_));
    }
    QuietGdalErrors quiet;
    cv::Mat plane(window.height, window.width, CV_64F);
    if (dataset_->GetRasterBand(1)->RasterIO(GF_Read, window.x, window.y, window.width,
                                             window.height, plane.data, window.width, window.height,
                                             GDT_Float64, 0, 0) != CE_None) {
      return absl::InvalidArgumentError(
          absl::StrCat(path_, ": cannot read heights: ", QuietGdalErrors::Last()));
    }
    if (has_nodata_) plane.setTo(std::nan(""), plane == nodata_);
    plane.convertTo(*heights, CV_32F);
    return absl::OkStatus();
  }

 private:
  GDALDataset* dataset_;
  RasterGrid grid_;
  std::string path_;
  int bands_ = 0, color_bands_ = 0, alpha_band_ = 0;
  bool has_nodata_ = false;
  double nodata_ = 0, offset_ = 0, scale_ = 1;
  GDALDataType type_ = GDT_Byte;
};

class MatRaster : public RasterSource {
 public:
  MatRaster(cv::Mat bgr, cv::Mat valid, RasterGrid grid)
      : bgr_(std::move(bgr)), valid_(std::move(valid)), grid_(std::move(grid)) {
    if (valid_.empty()) valid_ = cv::Mat(bgr_.size(), CV_8UC1, cv::Scalar(255));
  }
  const RasterGrid& grid() const override { return grid_; }
  absl::Status ReadImage(const cv::Rect& window, cv::Mat* bgr, cv::Mat* valid) const override {
    *bgr = bgr_(window).clone();
    *valid = valid_(window).clone();
    return absl::OkStatus();
  }
  absl::Status ReadHeights(const cv::Rect&, cv::Mat*) const override {
    return absl::FailedPreconditionError("in-memory imagery holds no heights");
  }

 private:
  cv::Mat bgr_, valid_;
  RasterGrid grid_;
};

}  // namespace

std::string CrsFromWkt(const std::string& wkt) {
  if (wkt.empty()) return "";
  OGRSpatialReference srs;
  if (srs.importFromWkt(wkt.c_str()) != OGRERR_NONE) return wkt;
  srs.AutoIdentifyEPSG();
  const char* name = srs.GetAuthorityName(nullptr);
  const char* code = srs.GetAuthorityCode(nullptr);
  if (name != nullptr && code != nullptr && std::strcmp(name, "EPSG") == 0) {
    return absl::StrCat("EPSG:", code);
  }
  return wkt;
}

absl::StatusOr<std::unique_ptr<RasterSource>> OpenGdalRaster(const std::string& path,
                                                             const std::string& crs_override) {
  RegisterGdal();
  QuietGdalErrors quiet;
  GDALDataset* dataset = static_cast<GDALDataset*>(
      GDALOpenEx(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY, nullptr, nullptr, nullptr));
  if (dataset == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a readable raster: ", QuietGdalErrors::Last()));
  }
  auto close = [&](absl::Status status) {
    GDALClose(dataset);
    return status;
  };
  if (dataset->GetRasterCount() < 1 || dataset->GetRasterXSize() < 1 ||
      dataset->GetRasterYSize() < 1) {
    return close(absl::InvalidArgumentError(absl::StrCat(path, ": raster has no pixels")));
  }
  RasterGrid grid;
  grid.width_px = dataset->GetRasterXSize();
  grid.height_px = dataset->GetRasterYSize();
  if (dataset->GetGeoTransform(grid.geotransform) != CE_None) {
    return close(absl::FailedPreconditionError(
        absl::StrCat(path,
                     ": raster is not georeferenced (no geotransform, GCPs are not supported; give "
                     "PNG/JPEG a world file)")));
  }
  const double* gt = grid.geotransform;
  if (gt[2] != 0 || gt[4] != 0 || !(gt[1] > 0) || !(gt[5] < 0)) {
    return close(absl::FailedPreconditionError(
        absl::StrCat(path, ": only north-up rasters are supported (geotransform ", gt[0], ", ",
                     gt[1], ", ", gt[2], ", ", gt[3], ", ", gt[4], ", ", gt[5], ")")));
  }
  if (!crs_override.empty()) {
    grid.crs = crs_override;
  } else if (const OGRSpatialReference* srs = dataset->GetSpatialRef(); srs != nullptr) {
    char* wkt = nullptr;
    const char* options[] = {"FORMAT=WKT2_2019", nullptr};
    if (srs->exportToWkt(&wkt, options) == OGRERR_NONE && wkt != nullptr) {
      grid.crs = CrsFromWkt(wkt);
    }
    CPLFree(wkt);
  }
  if (grid.crs.empty()) {
    return close(absl::FailedPreconditionError(
        absl::StrCat(path, ": raster has no coordinate reference system; pass --crs")));
  }
  return std::unique_ptr<RasterSource>(new GdalRaster(dataset, grid, path));
}

std::unique_ptr<RasterSource> MakeMatRaster(cv::Mat bgr, cv::Mat valid, RasterGrid grid) {
  return std::make_unique<MatRaster>(std::move(bgr), std::move(valid), std::move(grid));
}

}  // namespace geoloc
