#include "tools/geoid.h"

#include <cmath>
#include <cstdlib>

#include <gdal_priv.h>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::StatusOr<std::unique_ptr<Geoid>> Geoid::Load(const std::string& path) {
  std::vector<std::string> candidates;
  if (!path.empty()) {
    candidates.push_back(path);
  } else {
    if (const char* env = std::getenv("GEOLOC_GEOID_GRID"); env && *env) candidates.push_back(env);
    candidates.push_back("/usr/share/proj/egm96_15.gtx");
    candidates.push_back("/usr/share/proj/us_nga_egm96_15.tif");
  }
  GDALAllRegister();
  std::string tried;
  for (const std::string& candidate : candidates) {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    GDALDataset* ds = static_cast<GDALDataset*>(GDALOpen(candidate.c_str(), GA_ReadOnly));
    CPLPopErrorHandler();
    absl::StrAppend(&tried, tried.empty() ? "" : ", ", candidate);
    if (!ds) continue;
    auto geoid = std::unique_ptr<Geoid>(new Geoid());
    geoid->path_ = candidate;
    geoid->width_ = ds->GetRasterXSize();
    geoid->height_ = ds->GetRasterYSize();
    const bool ok = ds->GetGeoTransform(geoid->gt_) == CE_None && ds->GetRasterCount() >= 1;
    geoid->values_.resize(static_cast<size_t>(geoid->width_) * geoid->height_);
    const bool read =
        ok && ds->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, geoid->width_, geoid->height_,
                                             geoid->values_.data(), geoid->width_,
                                             geoid->height_, GDT_Float32, 0, 0) == CE_None;
    GDALClose(ds);
    if (read && geoid->gt_[1] > 0 && geoid->gt_[5] < 0) return geoid;
  }
  return absl::NotFoundError(absl::StrCat(
      "no readable EGM96 geoid grid (tried ", tried,
      "); install proj-data or set GEOLOC_GEOID_GRID"));
}

double Geoid::UndulationM(double latitude_deg, double longitude_deg) const {
  // Pixel-centre coordinates; longitude wrapped into the grid's span.
  double lon = longitude_deg;
  const double span = gt_[1] * width_;
  while (lon < gt_[0]) lon += 360;
  while (lon >= gt_[0] + span && span >= 360) lon -= 360;
  const double x = (lon - gt_[0]) / gt_[1] - 0.5;
  const double y = (latitude_deg - gt_[3]) / gt_[5] - 0.5;
  const int x0 = std::clamp(static_cast<int>(std::floor(x)), 0, width_ - 2);
  const int y0 = std::clamp(static_cast<int>(std::floor(y)), 0, height_ - 2);
  const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
  auto v = [&](int c, int r) { return static_cast<double>(values_[r * width_ + c]); };
  return (1 - fy) * ((1 - fx) * v(x0, y0) + fx * v(x0 + 1, y0)) +
         fy * ((1 - fx) * v(x0, y0 + 1) + fx * v(x0 + 1, y0 + 1));
}

}  // namespace geoloc
