// The simulator's ground-truth world: a procedural city on a road grid (roads, blocks with
// buildings, parks, parking lots, plazas, water), vehicles, ArUco markers, landmarks and gentle
// terrain, all in a local ENU frame at a WGS84 origin. GenerateWorld is a pure function of
// WorldOptions (same options, same world), so flights regenerate it from world.json's options.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"

namespace geoloc::sim {

struct WorldOptions {
  uint64_t seed = 0;
  double size_m = 1500;   // side of the square world, centred on the origin
  double gsd_m = 0.25;    // orthophoto ground sample distance
  GeodeticPoint origin{47.3769, 8.5417, 455.0};  // WGS84, ellipsoidal height of the ground
  double relief_m = 2.0;  // terrain amplitude (0 = flat ENU plane)
  double streetview_spacing_m = 40;  // 0 = no street-view images
  double reference_vehicles_removed = 0.3;  // fraction of parked cars absent at reference time
  // Sunlight when the reference (ortho, street views) was captured; strength 0 = no shadows.
  double reference_sun_azimuth_deg = 180, reference_sun_elevation_deg = 45;
  double reference_shadow_strength = 0;

  absl::Status Validate() const;
};

// Terrain heights (ENU z, metres) on a regular grid, bilinear in between, clamped outside.
class Terrain {
 public:
  Terrain() = default;
  Terrain(double half_extent_m, double spacing_m, double relief_m, uint64_t seed);
  double Height(double east_m, double north_m) const;

 private:
  double origin_m_ = 0, spacing_m_ = 1;
  int n_ = 0;
  std::vector<double> z_;
};

enum class BlockType { kOutside, kBuildings, kPark, kParking, kPlaza, kWater };
const char* BlockTypeName(BlockType type);

enum class RoofStyle { kGravel, kTiles, kMembrane, kGreen, kHelipad };

struct Road {
  double pos_m = 0;     // city-frame coordinate of the centreline (x for roads_x, y for roads_y)
  double width_m = 9;
};

struct Block {
  Eigen::Vector2d min_city, max_city;  // interior (inside the sidewalks), city frame
  BlockType type = BlockType::kOutside;
  std::vector<int> buildings;          // indices into World::buildings
};

struct Building {
  int id = 0;
  Eigen::Vector2d min_city, max_city;  // axis-aligned footprint in the city frame
  double height_m = 10;                // above the ground at the footprint centre
  double base_z = 0, top_z = 10;       // ENU z of the (buried) base and of the flat roof
  RoofStyle roof = RoofStyle::kGravel;
  cv::Vec3f wall_bgr, roof_bgr;
  bool shops = false;
};

struct Vehicle {
  int id = 0;
  std::string class_name = "car";
  cv::Vec3f colour_bgr;
  double length_m = 4.4, width_m = 1.8, height_m = 1.5;
  bool moving = false;
  Eigen::Vector2d start_xy = Eigen::Vector2d::Zero();  // ENU; parked position or track start
  Eigen::Vector2d dir = Eigen::Vector2d::UnitX();      // unit heading (ENU)
  double speed_mps = 0, track_length_m = 0, phase_m = 0;
  bool in_reference = true;  // present in the reference data (ortho, street view)

  // Ground point (ENU xy) and yaw (rad, counter-clockwise from east) at flight time t.
  void PoseAt(double t_s, Eigen::Vector2d* xy, double* yaw_rad) const;
};

struct Marker {
  int id = 0;                 // DICT_4X4_50 id
  double size_m = 1.0;        // side of the black square
  Eigen::Vector3d center_enu = Eigen::Vector3d::Zero();
  double yaw_rad = 0;         // marker +x axis, counter-clockwise from east; marker +z = up
  std::string role;           // "origin", "target" or "survey"
};

struct Landmark {
  int id = 0;
  std::string name, kind;     // kind: "roundabout" or "rooftop"
  Eigen::Vector3d center_enu = Eigen::Vector3d::Zero();
  double radius_m = 10;
  int building = -1;          // index into World::buildings for rooftops
};

struct World {
  WorldOptions options;
  LocalFrame frame{GeodeticPoint{}};
  int utm_zone = 32;
  bool utm_north = true;
  double city_rotation_rad = 0;  // city frame = ENU rotated by this about up
  std::vector<Road> roads_x, roads_y;  // sorted by pos_m
  std::vector<Block> blocks;           // (roads_x.size()-1) x (roads_y.size()-1), x fastest
  double sidewalk_m = 3.0;
  std::vector<Building> buildings;
  std::vector<Vehicle> vehicles;
  std::vector<Marker> markers;
  std::vector<Landmark> landmarks;
  Terrain terrain;

  double half_m() const { return 0.5 * options.size_m; }
  Eigen::Vector2d ToCity(const Eigen::Vector2d& enu) const;
  Eigen::Vector2d FromCity(const Eigen::Vector2d& city) const;
  int blocks_nx() const { return static_cast<int>(roads_x.size()) - 1; }
  // Block containing a city point, nullptr when on a road or outside the grid.
  const Block* BlockAt(const Eigen::Vector2d& city) const;
  // ENU corners (counter-clockwise) of a building footprint at ground level.
  std::array<Eigen::Vector2d, 4> Footprint(const Building& b) const;
  bool InWorld(const Eigen::Vector2d& enu, double margin_m = 0) const;
};

// Deterministic world from options; INVALID_ARGUMENT on bad options.
absl::StatusOr<World> GenerateWorld(const WorldOptions& options);

}  // namespace geoloc::sim
