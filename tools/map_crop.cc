#include "tools/map_crop.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/geo/raster_georeference.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

absl::StatusOr<std::vector<ReferenceFootprint>> TilesAround(ReferenceStore* store, double east_m,
                                                            double north_m, double radius_m) {
  const EnuBox box{east_m - radius_m, north_m - radius_m, east_m + radius_m, north_m + radius_m};
  GEOLOC_ASSIGN_OR_RETURN(std::vector<ReferenceFootprint> tiles,
                          store->QueryFootprints(box, ReferenceKind::kOrthoTile, 4096));
  if (tiles.empty()) {
    return absl::NotFoundError(absl::StrCat("no ortho tile within ", radius_m, " m of (", east_m,
                                            ", ", north_m, ") ENU"));
  }
  return tiles;
}

}  // namespace

absl::StatusOr<double> OrthoGsdAround(ReferenceStore* store, const LocalFrame& frame,
                                      double east_m, double north_m, double radius_m) {
  GEOLOC_ASSIGN_OR_RETURN(const auto tiles, TilesAround(store, east_m, north_m, radius_m));
  double best = 1e300;
  for (const ReferenceFootprint& f : tiles) {
    GEOLOC_ASSIGN_OR_RETURN(const OrthoTileRecord tile, store->GetOrthoTile(f.id));
    RasterGrid grid{tile.crs, {}, tile.width_px, tile.height_px};
    std::copy(tile.geotransform, tile.geotransform + 6, grid.geotransform);
    GEOLOC_ASSIGN_OR_RETURN(const RasterToEnu map, RasterToEnu::Create(grid, frame, 64));
    best = std::min(best, map.gsd_m());
  }
  return best;
}

absl::StatusOr<EnuCrop> CropOrtho(ReferenceStore* store, const LocalFrame& frame, double east_m,
                                  double north_m, double radius_m, double gsd_m) {
  GEOLOC_ASSIGN_OR_RETURN(const auto tiles, TilesAround(store, east_m, north_m, radius_m));
  struct Loaded {
    cv::Mat bgr;
    Eigen::Matrix<double, 2, 3> affine;
  };
  std::vector<Loaded> loaded;
  EnuCrop crop;
  crop.source_gsd_m = 1e300;
  for (const ReferenceFootprint& f : tiles) {
    GEOLOC_ASSIGN_OR_RETURN(const OrthoTileRecord tile, store->GetOrthoTile(f.id));
    RasterGrid grid{tile.crs, {}, tile.width_px, tile.height_px};
    std::copy(tile.geotransform, tile.geotransform + 6, grid.geotransform);
    GEOLOC_ASSIGN_OR_RETURN(const RasterToEnu map, RasterToEnu::Create(grid, frame, 64));
    const std::vector<uchar> bytes(tile.image_png.begin(), tile.image_png.end());
    cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
    if (bgr.empty()) return absl::DataLossError(absl::StrCat("tile ", tile.name, " does not decode"));
    crop.source_gsd_m = std::min(crop.source_gsd_m, map.gsd_m());
    loaded.push_back({bgr, map.affine_enu_from_pixel()});
  }
  crop.gsd_m = gsd_m > 0 ? gsd_m : crop.source_gsd_m;
  const int side = static_cast<int>(std::ceil(2 * radius_m / crop.gsd_m));
  if (side > 8000) {
    return absl::ResourceExhaustedError(
        absl::StrCat("crop of ", side, " px per side (radius ", radius_m, " m at ", crop.gsd_m,
                     " m/px) is too large"));
  }
  crop.min_east_m = east_m - radius_m;
  crop.max_north_m = north_m + radius_m;
  crop.bgr = cv::Mat::zeros(side, side, CV_8UC3);
  crop.valid = cv::Mat::zeros(side, side, CV_8UC1);
  // crop pixel (x, y) centre -> ENU -> tile GDAL-corner pixel -> tile pixel centre.
  Eigen::Matrix3d enu_from_crop;
  enu_from_crop << crop.gsd_m, 0, crop.min_east_m + 0.5 * crop.gsd_m, 0, -crop.gsd_m,
      crop.max_north_m - 0.5 * crop.gsd_m, 0, 0, 1;
  for (const Loaded& t : loaded) {
    Eigen::Matrix3d enu_from_tile = Eigen::Matrix3d::Identity();
    enu_from_tile.topRows<2>() = t.affine;
    const Eigen::Matrix3d centre_shift =
        (Eigen::Matrix3d() << 1, 0, -0.5, 0, 1, -0.5, 0, 0, 1).finished();
    const Eigen::Matrix3d tile_from_crop = centre_shift * enu_from_tile.inverse() * enu_from_crop;
    cv::Mat m(2, 3, CV_64F);
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c) m.at<double>(r, c) = tile_from_crop(r, c);
    cv::Mat warped, mask;
    cv::warpAffine(t.bgr, warped, m, crop.bgr.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT);
    cv::Mat ones(t.bgr.size(), CV_8UC1, cv::Scalar(255));
    cv::Mat data;
    cv::cvtColor(t.bgr, data, cv::COLOR_BGR2GRAY);
    ones.setTo(0, data == 0);  // importers store nodata as black
    cv::warpAffine(ones, mask, m, crop.bgr.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                   cv::BORDER_CONSTANT);
    cv::Mat fresh = mask & ~crop.valid;
    warped.copyTo(crop.bgr, fresh);
    crop.valid |= mask;
    ++crop.tiles;
  }
  return crop;
}

}  // namespace geoloc
