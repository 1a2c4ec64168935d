// RasterToEnu (common/geo/raster_georeference.h).
#include "common/geo/raster_georeference.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "common/geo/crs_transform.h"

namespace geoloc {

absl::StatusOr<RasterToEnu> RasterToEnu::Create(const RasterGrid& grid, const LocalFrame& frame,
                                                int step_px) {
  if (grid.width_px <= 0 || grid.height_px <= 0) {
    return absl::InvalidArgumentError("raster has no pixels");
  }
  const double* gt = grid.geotransform;
  for (int i = 0; i < 6; ++i) {
    if (!std::isfinite(gt[i])) return absl::InvalidArgumentError("geotransform is not finite");
  }
  if (std::abs(gt[1] * gt[5] - gt[2] * gt[4]) < 1e-300) {
    return absl::InvalidArgumentError("geotransform is degenerate (zero pixel area)");
  }
  if (step_px < 1) return absl::InvalidArgumentError("lattice step must be >= 1");
  absl::StatusOr<CrsTransform> to_wgs84 = CrsTransform::Create(grid.crs, "EPSG:4326");
  if (!to_wgs84.ok()) return to_wgs84.status();

  RasterToEnu map;
  map.width_ = grid.width_px;
  map.height_ = grid.height_px;
  map.step_ = std::min(step_px, std::max(grid.width_px, grid.height_px));
  map.nx_ = (grid.width_px + map.step_ - 1) / map.step_ + 1;
  map.ny_ = (grid.height_px + map.step_ - 1) / map.step_ + 1;
  map.nodes_.resize(static_cast<size_t>(map.nx_) * map.ny_);
  const double h0 = frame.origin().height_m;
  Eigen::MatrixXd a(map.nodes_.size(), 3);
  Eigen::MatrixXd b(map.nodes_.size(), 2);
  for (int j = 0; j < map.ny_; ++j) {
    for (int i = 0; i < map.nx_; ++i) {
      const double col = static_cast<double>(i) * map.step_;
      const double row = static_cast<double>(j) * map.step_;
      const Eigen::Vector3d xy(gt[0] + col * gt[1] + row * gt[2], gt[3] + col * gt[4] + row * gt[5],
                               0);
      absl::StatusOr<Eigen::Vector3d> lon_lat = to_wgs84->Forward(xy);
      if (!lon_lat.ok()) return lon_lat.status();
      GeodeticPoint point{lon_lat->y(), lon_lat->x(), h0};
      if (absl::Status valid = ValidateGeodetic(point); !valid.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat("raster pixel (", col, ", ", row, ") is not on Earth: ", valid.message()));
      }
      const Eigen::Vector3d enu = frame.ToEnu(point);
      const size_t k = static_cast<size_t>(j) * map.nx_ + i;
      map.nodes_[k] = enu;
      a.row(k) << col, row, 1;
      b.row(k) << enu.x(), enu.y();
    }
  }
  const Eigen::MatrixXd x = a.colPivHouseholderQr().solve(b);  // 3 x 2
  map.affine_ = x.transpose();
  map.affine_error_m_ = ((a * x) - b).rowwise().norm().maxCoeff();
  map.gsd_m_ = 0.5 * (map.affine_.col(0).norm() + map.affine_.col(1).norm());
  return map;
}

Eigen::Vector3d RasterToEnu::Lattice(double col, double row) const {
  const double u = col / step_, v = row / step_;
  const int i = std::clamp(static_cast<int>(std::floor(u)), 0, nx_ - 2);
  const int j = std::clamp(static_cast<int>(std::floor(v)), 0, ny_ - 2);
  const double fu = u - i, fv = v - j;  // may leave [0, 1]: linear extrapolation
  const Eigen::Vector3d& p00 = nodes_[static_cast<size_t>(j) * nx_ + i];
  const Eigen::Vector3d& p10 = nodes_[static_cast<size_t>(j) * nx_ + i + 1];
  const Eigen::Vector3d& p01 = nodes_[static_cast<size_t>(j + 1) * nx_ + i];
  const Eigen::Vector3d& p11 = nodes_[static_cast<size_t>(j + 1) * nx_ + i + 1];
  return (1 - fv) * ((1 - fu) * p00 + fu * p10) + fv * ((1 - fu) * p01 + fu * p11);
}

Eigen::Vector2d RasterToEnu::EnuAt(double col, double row) const {
  return Lattice(col, row).head<2>();
}

double RasterToEnu::CurvatureUpAt(double col, double row) const { return Lattice(col, row).z(); }

Eigen::Vector4d RasterToEnu::Bounds() const {
  Eigen::Vector4d box(1e300, 1e300, -1e300, -1e300);
  auto add = [&](double col, double row) {
    const Eigen::Vector2d p = EnuAt(col, row);
    box[0] = std::min(box[0], p.x());
    box[1] = std::min(box[1], p.y());
    box[2] = std::max(box[2], p.x());
    box[3] = std::max(box[3], p.y());
  };
  for (int i = 0; i < nx_; ++i) {
    const double col = std::min<double>(static_cast<double>(i) * step_, width_);
    add(col, 0);
    add(col, height_);
  }
  for (int j = 0; j < ny_; ++j) {
    const double row = std::min<double>(static_cast<double>(j) * step_, height_);
    add(0, row);
    add(width_, row);
  }
  return box;
}

}  // namespace geoloc
