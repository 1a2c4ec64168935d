// Terrain models and ray casting (engine/localization/terrain.h).
#include "engine/localization/terrain.h"

#include <cmath>
#include <cstring>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"

namespace geoloc {

DemRaster::DemRaster(int64_t id, RasterToEnu map, cv::Mat heights, double origin_height_m)
    : id_(id),
      map_(std::move(map)),
      heights_(std::move(heights)),
      origin_height_m_(origin_height_m) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Identity();
  a.topRows<2>() = map_.affine_enu_from_pixel();
  pixel_from_enu_ = a.inverse().topRows<2>();
  const Eigen::Vector4d b = map_.Bounds();
  bounds_ = {b[0], b[1], b[2], b[3]};
}

absl::StatusOr<std::shared_ptr<const DemRaster>> DemRaster::Create(const DemTileRecord& tile,
                                                                   const LocalFrame& frame) {
  if (tile.width_px <= 0 || tile.height_px <= 0 ||
      tile.heights.size() != 4 * static_cast<size_t>(tile.width_px) * tile.height_px) {
    return absl::InvalidArgumentError(absl::StrCat("DEM tile ", tile.name, " is malformed"));
  }
  RasterGrid grid;
  grid.crs = tile.crs;
  std::memcpy(grid.geotransform, tile.geotransform, sizeof(grid.geotransform));
  grid.width_px = tile.width_px;
  grid.height_px = tile.height_px;
  absl::StatusOr<RasterToEnu> map = RasterToEnu::Create(grid, frame, 16);
  if (!map.ok()) return map.status();
  cv::Mat heights(tile.height_px, tile.width_px, CV_32F);
  std::memcpy(heights.data, tile.heights.data(), tile.heights.size());
  return std::shared_ptr<const DemRaster>(
      new DemRaster(tile.id, std::move(*map), heights, frame.origin().height_m));
}

std::optional<double> DemRaster::UpAt(double east_m, double north_m) const {
  const Eigen::Vector2d pixel = pixel_from_enu_ * Eigen::Vector3d(east_m, north_m, 1);
  // Samples sit at pixel centres (c + 0.5, r + 0.5).
  const double u = pixel.x() - 0.5, v = pixel.y() - 0.5;
  if (!(u >= -0.5 && v >= -0.5 && u <= heights_.cols - 0.5 && v <= heights_.rows - 0.5)) {
    return std::nullopt;
  }
  const int i = std::clamp(static_cast<int>(std::floor(u)), 0, std::max(0, heights_.cols - 2));
  const int j = std::clamp(static_cast<int>(std::floor(v)), 0, std::max(0, heights_.rows - 2));
  const int i1 = std::min(i + 1, heights_.cols - 1), j1 = std::min(j + 1, heights_.rows - 1);
  const double fu = std::clamp(u - i, 0.0, 1.0), fv = std::clamp(v - j, 0.0, 1.0);
  const double h00 = heights_.at<float>(j, i), h10 = heights_.at<float>(j, i1);
  const double h01 = heights_.at<float>(j1, i), h11 = heights_.at<float>(j1, i1);
  if (!std::isfinite(h00) || !std::isfinite(h10) || !std::isfinite(h01) || !std::isfinite(h11)) {
    return std::nullopt;
  }
  const double h = (1 - fv) * ((1 - fu) * h00 + fu * h10) + fv * ((1 - fu) * h01 + fu * h11);
  return h - origin_height_m_ + map_.CurvatureUpAt(pixel.x(), pixel.y());
}

std::optional<double> DemTerrain::UpAt(double east_m, double north_m) const {
  for (const std::shared_ptr<const DemRaster>& tile : tiles_) {
    const EnuBox& b = tile->bounds();
    if (east_m < b.min_east_m || east_m > b.max_east_m || north_m < b.min_north_m ||
        north_m > b.max_north_m) {
      continue;
    }
    if (std::optional<double> up = tile->UpAt(east_m, north_m)) return up;
  }
  return fallback_up_m_;
}

std::optional<Eigen::Vector3d> IntersectTerrain(const Terrain& terrain,
                                                const Eigen::Vector3d& origin,
                                                const Eigen::Vector3d& direction,
                                                double max_range_m) {
  const double norm = direction.norm();
  if (!(norm > 0) || !origin.allFinite() || !direction.allFinite()) return std::nullopt;
  const Eigen::Vector3d d = direction / norm;
  // Height of the ray above the ground at distance s; the first sign change is the hit.
  auto above = [&](double s) -> std::optional<double> {
    const Eigen::Vector3d p = origin + s * d;
    std::optional<double> up = terrain.UpAt(p.x(), p.y());
    if (!up) return std::nullopt;
    return p.z() - *up;
  };
  std::optional<double> start = above(0);
  if (!start) return std::nullopt;
  if (*start <= 0) return origin;  // already at or below the ground
  // March with steps that cannot cross terrain sloping up to 45 degrees: the clearance h0 can
  // shrink by at most step * (|d_xy| + max(0, -d_z)) per step (at least 0.25 m per step).
  const double shrink = d.head<2>().norm() + std::max(0.0, -d.z());
  double s0 = 0, h0 = *start;
  while (s0 < max_range_m) {
    const double step = std::max(0.25, 0.9 * h0 / std::max(1e-6, shrink));
    const double s1 = std::min(max_range_m, s0 + step);
    std::optional<double> h1 = above(s1);
    if (!h1) return std::nullopt;
    if (*h1 <= 0) {
      double lo = s0, hi = s1;
      while (hi - lo > 1e-3) {
        const double mid = 0.5 * (lo + hi);
        std::optional<double> hm = above(mid);
        if (!hm) return std::nullopt;
        (*hm > 0 ? lo : hi) = mid;
      }
      const double s = 0.5 * (lo + hi);
      return origin + s * d;
    }
    s0 = s1;
    h0 = *h1;
    if (s1 >= max_range_m) break;
  }
  return std::nullopt;
}

}  // namespace geoloc
