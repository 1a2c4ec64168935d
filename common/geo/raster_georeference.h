// Georeference of one raster tile in the map's local ENU frame: continuous pixel coordinates
// (GDAL corner convention) -> ENU east/north through the raster's CRS, PROJ and the LocalFrame,
// sampled on a lattice and interpolated bilinearly (sub-millimetre for tiles up to a few km),
// plus a least-squares affine fit for image warping and the tile's ENU bounding box.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"

namespace geoloc {

// GDAL geotransform: x = gt[0] + col * gt[1] + row * gt[2]; y = gt[3] + col * gt[4] + row * gt[5].
struct RasterGrid {
  std::string crs;  // anything PROJ accepts: "EPSG:32632", WKT, PROJ string
  double geotransform[6] = {0, 1, 0, 0, 0, -1};
  int width_px = 0, height_px = 0;
};

class RasterToEnu {
 public:
  // INVALID_ARGUMENT for an empty grid, a degenerate geotransform or a CRS (or a pixel) PROJ
  // cannot take to WGS84. `step_px` is the lattice spacing (smaller tiles use fewer nodes).
  static absl::StatusOr<RasterToEnu> Create(const RasterGrid& grid, const LocalFrame& frame,
                                            int step_px = 32);

  // ENU east/north (metres) of continuous pixel (col, row); extrapolates outside the raster.
  Eigen::Vector2d EnuAt(double col, double row) const;
  // ENU up of the ellipsoid surface at h = frame origin height under (col, row): add
  // (h - origin height) to get a point's up (Earth curvature, about -d^2 / 2R).
  double CurvatureUpAt(double col, double row) const;
  // Least-squares affine ENU (east, north) from pixel (col, row, 1) over the lattice.
  const Eigen::Matrix<double, 2, 3>& affine_enu_from_pixel() const { return affine_; }
  // Largest lattice residual of the affine fit, metres.
  double affine_error_m() const { return affine_error_m_; }
  // Mean ground sample distance (metres per pixel) along columns and rows.
  double gsd_m() const { return gsd_m_; }
  // Bounding box (min east, min north, max east, max north) of the raster's outline.
  Eigen::Vector4d Bounds() const;
  int width_px() const { return width_; }
  int height_px() const { return height_; }

 private:
  RasterToEnu() = default;
  Eigen::Vector3d Lattice(double col, double row) const;

  int width_ = 0, height_ = 0, step_ = 32, nx_ = 0, ny_ = 0;
  std::vector<Eigen::Vector3d> nodes_;  // (east, north, curvature up) per lattice node
  Eigen::Matrix<double, 2, 3> affine_ = Eigen::Matrix<double, 2, 3>::Zero();
  double affine_error_m_ = 0, gsd_m_ = 0;
};

}  // namespace geoloc
