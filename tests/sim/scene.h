// A renderable, ray-castable snapshot of a World: the ground raster (ShadeGround on an ENU
// grid), buildings and vehicles as vertical boxes in a 2D uniform grid, ArUco markers as plates
// on the ground, and the sky. CastRay is the single geometric truth the renderer, map points
// and occlusion tests share. Thread-compatible: const methods may run concurrently.
#pragma once

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "tests/sim/ground_shader.h"
#include "tests/sim/world.h"

namespace geoloc::sim {

enum class HitKind { kSky = 0, kGround, kBuilding, kVehicle, kMarker };

struct RayHit {
  HitKind kind = HitKind::kSky;
  double t = 0;                 // distance along the unit ray, metres
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // ENU
  int index = -1;               // building / vehicle / marker index in the World
  int face = -1;                // box face: 0..3 walls (-x, +x, -y, +y local), 5 top
  double u = 0;                 // along-wall coordinate for walls (metres)
};

// A vertical box (footprint rotated by yaw about up).
struct SceneBox {
  Eigen::Vector2d center;
  double cos_yaw = 1, sin_yaw = 0;
  double half_x = 1, half_y = 1;  // along the yaw direction and across it
  double z_min = 0, z_max = 1;
  HitKind kind = HitKind::kBuilding;
  int index = 0;
};

class Scene {
 public:
  // Rasterizes the ground over the world plus `margin_m` at `gsd_m` with `style`;
  // `texture` = false skips the raster (geometry only: CastRay works, Shade must not be used).
  Scene(const World& world, const GroundStyle& style, double gsd_m, double margin_m = 100,
        bool texture = true);

  // Places the vehicles for flight time `t_s`; `reference` = the reference-time set
  // (only vehicles with in_reference, parked ones only, at t = 0).
  void SetVehicles(double t_s, bool reference);

  // Nearest hit of the ray origin + t * dir (dir unit length) with t in (0, t_max].
  RayHit CastRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max) const;
  // BGR colour of a hit seen along `dir`; `footprint_m` = pixel footprint for detail fading.
  cv::Vec3f Shade(const RayHit& hit, const Eigen::Vector3d& dir, double footprint_m) const;

  const World& world() const { return *world_; }
  const std::vector<SceneBox>& vehicle_boxes() const { return vehicles_; }
  const cv::Mat& ground() const { return ground_; }

 private:
  struct Cell {
    std::vector<int> statics, dynamics, markers;
    double max_z = -1e30;  // top of everything in the cell (statics and current vehicles)
    double static_max_z = -1e30;
  };
  double GroundT(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max) const;
  cv::Vec3f SampleGround(double east, double north) const;
  bool CellOf(double east, double north, int* cx, int* cy) const;
  void Insert(const SceneBox& box, int id, bool dynamic);

  const World* world_;
  GroundStyle style_;
  cv::Mat ground_;  // CV_8UC3, north-up
  double ground_min_east_, ground_max_north_, gsd_;
  std::vector<SceneBox> statics_, vehicles_;
  std::vector<cv::Mat> marker_bits_;  // 6x6 CV_8U per marker
  std::vector<FacadeStyle> facades_;  // 4 per building (faces 0..3)
  double grid_min_, cell_m_ = 8;
  int grid_n_ = 0;
  std::vector<Cell> cells_;
  double max_top_ = 0;
};

}  // namespace geoloc::sim
