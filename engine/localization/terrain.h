// Ground heights in the map's ENU frame: flat ground at a fixed up, or a DEM built from the map
// store's DEM tiles (WGS84 ellipsoidal heights, bilinear between postings, Earth curvature
// included), and ray casting onto either. Used for PnP ground points and object ground points.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/geo/raster_georeference.h"
#include "common/map/reference_store.h"

namespace geoloc {

class Terrain {
 public:
  virtual ~Terrain() = default;
  // ENU up (metres) of the ground under (east, north); nullopt where the model has no data.
  virtual std::optional<double> UpAt(double east_m, double north_m) const = 0;
};

class FlatTerrain : public Terrain {
 public:
  explicit FlatTerrain(double up_m) : up_m_(up_m) {}
  std::optional<double> UpAt(double, double) const override { return up_m_; }

 private:
  double up_m_;
};

// One decoded DEM tile. Heights are samples at pixel centres (GDAL "area" convention).
class DemRaster {
 public:
  // INVALID_ARGUMENT when the record's size, blob or georeference is unusable.
  static absl::StatusOr<std::shared_ptr<const DemRaster>> Create(const DemTileRecord& tile,
                                                                 const LocalFrame& frame);
  // ENU up at (east, north); nullopt outside the tile or next to a no-data posting.
  std::optional<double> UpAt(double east_m, double north_m) const;
  const EnuBox& bounds() const { return bounds_; }
  int64_t id() const { return id_; }
  size_t bytes() const { return heights_.total() * sizeof(float); }

 private:
  DemRaster(int64_t id, RasterToEnu map, cv::Mat heights, double origin_height_m);
  int64_t id_;
  RasterToEnu map_;
  cv::Mat heights_;  // CV_32F, ellipsoidal metres, NaN = no data
  Eigen::Matrix<double, 2, 3> pixel_from_enu_;
  double origin_height_m_;
  EnuBox bounds_;
};

// Several DEM tiles (first with data wins), else `fallback_up_m` when given.
class DemTerrain : public Terrain {
 public:
  DemTerrain(std::vector<std::shared_ptr<const DemRaster>> tiles,
             std::optional<double> fallback_up_m)
      : tiles_(std::move(tiles)), fallback_up_m_(fallback_up_m) {}
  std::optional<double> UpAt(double east_m, double north_m) const override;
  bool empty() const { return tiles_.empty(); }

 private:
  std::vector<std::shared_ptr<const DemRaster>> tiles_;
  std::optional<double> fallback_up_m_;
};

// First point where origin + s * direction (s > 0) meets the terrain, searched up to
// `max_range_m` along the ray (marching, then bisection to 1 mm). nullopt when the ray never
// reaches the ground in range (e.g. points above the horizon) or the terrain has no data there.
std::optional<Eigen::Vector3d> IntersectTerrain(const Terrain& terrain,
                                                const Eigen::Vector3d& origin,
                                                const Eigen::Vector3d& direction,
                                                double max_range_m = 5000);

}  // namespace geoloc
