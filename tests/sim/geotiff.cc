// GeoTIFF writing/reading with GDAL (gdal.h, ogr_srs_api.h).
#include "tests/sim/geotiff.h"

#include <cstdlib>
#include <mutex>
#include <vector>

#include <gdal.h>
#include <cpl_conv.h>
#include <ogr_srs_api.h>

#include "absl/strings/str_cat.h"

namespace geoloc::sim {
namespace {

void RegisterOnce() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

}  // namespace

absl::Status WriteGeoTiff(const std::string& path, const cv::Mat& image, const GeoTransform& gt,
                          int epsg) {
  RegisterOnce();
  const bool rgb = image.type() == CV_8UC3;
  if (!rgb && image.type() != CV_32FC1)
    return absl::InvalidArgumentError("WriteGeoTiff: need CV_8UC3 or CV_32FC1");
  GDALDriverH driver = GDALGetDriverByName("GTiff");
  if (driver == nullptr) return absl::InternalError("GDAL GTiff driver missing");
  const char* rgb_options[] = {"COMPRESS=DEFLATE", "TILED=YES", "PHOTOMETRIC=RGB", nullptr};
  const char* float_options[] = {"COMPRESS=DEFLATE", "TILED=YES", nullptr};
  GDALDatasetH ds = GDALCreate(driver, path.c_str(), image.cols, image.rows, rgb ? 3 : 1,
                               rgb ? GDT_Byte : GDT_Float32,
                               const_cast<char**>(rgb ? rgb_options : float_options));
  if (ds == nullptr) return absl::InternalError(absl::StrCat("GDALCreate failed: ", path));
  double g[6];
  for (int i = 0; i < 6; ++i) g[i] = gt[i];
  absl::Status status;
  if (GDALSetGeoTransform(ds, g) != CE_None) status = absl::InternalError("SetGeoTransform");
  OGRSpatialReferenceH srs = OSRNewSpatialReference(nullptr);
  char* wkt = nullptr;
  if (OSRImportFromEPSG(srs, epsg) != OGRERR_NONE || OSRExportToWkt(srs, &wkt) != OGRERR_NONE ||
      GDALSetProjection(ds, wkt) != CE_None)
    status = absl::InternalError(absl::StrCat("cannot set EPSG:", epsg));
  CPLFree(wkt);
  OSRDestroySpatialReference(srs);
  if (rgb) {
    std::vector<cv::Mat> channels;
    cv::split(image, channels);  // B, G, R
    for (int band = 1; band <= 3 && status.ok(); ++band) {
      cv::Mat c = channels[3 - band].clone();
      if (GDALRasterIO(GDALGetRasterBand(ds, band), GF_Write, 0, 0, image.cols, image.rows,
                       c.data, image.cols, image.rows, GDT_Byte, 0, 0) != CE_None)
        status = absl::InternalError("RasterIO write");
    }
  } else if (status.ok()) {
    cv::Mat c = image.clone();
    if (GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, image.cols, image.rows, c.data,
                     image.cols, image.rows, GDT_Float32, 0, 0) != CE_None)
      status = absl::InternalError("RasterIO write");
  }
  GDALClose(ds);
  return status;
}

absl::StatusOr<GeoTiffInfo> ReadGeoTiffInfo(const std::string& path) {
  RegisterOnce();
  GDALDatasetH ds = GDALOpen(path.c_str(), GA_ReadOnly);
  if (ds == nullptr) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  GeoTiffInfo info;
  info.width = GDALGetRasterXSize(ds);
  info.height = GDALGetRasterYSize(ds);
  info.bands = GDALGetRasterCount(ds);
  double g[6];
  if (GDALGetGeoTransform(ds, g) != CE_None) {
    GDALClose(ds);
    return absl::FailedPreconditionError(absl::StrCat("no geotransform in ", path));
  }
  for (int i = 0; i < 6; ++i) info.geotransform[i] = g[i];
  OGRSpatialReferenceH srs = OSRNewSpatialReference(GDALGetProjectionRef(ds));
  if (srs != nullptr) {
    OSRAutoIdentifyEPSG(srs);
    const char* code = OSRGetAuthorityCode(srs, nullptr);
    if (code != nullptr) info.epsg = std::atoi(code);
    OSRDestroySpatialReference(srs);
  }
  GDALClose(ds);
  return info;
}

absl::StatusOr<cv::Mat> ReadGeoTiff(const std::string& path) {
  RegisterOnce();
  GDALDatasetH ds = GDALOpen(path.c_str(), GA_ReadOnly);
  if (ds == nullptr) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  const int w = GDALGetRasterXSize(ds), h = GDALGetRasterYSize(ds), n = GDALGetRasterCount(ds);
  cv::Mat out;
  absl::Status status;
  if (n == 3) {
    std::vector<cv::Mat> channels(3);
    for (int band = 1; band <= 3; ++band) {
      cv::Mat c(h, w, CV_8UC1);
      if (GDALRasterIO(GDALGetRasterBand(ds, band), GF_Read, 0, 0, w, h, c.data, w, h, GDT_Byte,
                       0, 0) != CE_None)
        status = absl::InternalError("RasterIO read");
      channels[3 - band] = c;
    }
    cv::merge(channels, out);
  } else {
    out.create(h, w, CV_32FC1);
    if (GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Read, 0, 0, w, h, out.data, w, h, GDT_Float32,
                     0, 0) != CE_None)
      status = absl::InternalError("RasterIO read");
  }
  GDALClose(ds);
  if (!status.ok()) return status;
  return out;
}

}  // namespace geoloc::sim
