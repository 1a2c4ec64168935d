// GenerateWorld: road grid, block types, buildings, landmarks, markers, vehicles.
#include "tests/sim/world.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "common/geo/crs_transform.h"
#include "tests/sim/random.h"

namespace geoloc::sim {

absl::Status WorldOptions::Validate() const {
  if (!(size_m >= 100 && size_m <= 10000))
    return absl::InvalidArgumentError("size_m must be in [100, 10000]");
  if (!(gsd_m >= 0.02 && gsd_m <= 5)) return absl::InvalidArgumentError("gsd_m must be in [0.02, 5]");
  if (!(relief_m >= 0 && relief_m <= 50))
    return absl::InvalidArgumentError("relief_m must be in [0, 50]");
  if (streetview_spacing_m < 0) return absl::InvalidArgumentError("streetview_spacing_m < 0");
  if (!(reference_shadow_strength >= 0 && reference_shadow_strength < 1))
    return absl::InvalidArgumentError("reference shadow strength must be in [0, 1)");
  if (!(reference_sun_elevation_deg > 0 && reference_sun_elevation_deg <= 90))
    return absl::InvalidArgumentError("reference sun elevation must be in (0, 90] deg");
  return ValidateGeodetic(origin);
}

Terrain::Terrain(double half_extent_m, double spacing_m, double relief_m, uint64_t seed)
    : origin_m_(-half_extent_m), spacing_m_(spacing_m) {
  n_ = static_cast<int>(std::ceil(2 * half_extent_m / spacing_m)) + 1;
  z_.resize(static_cast<size_t>(n_) * n_);
  const double f0 = Fbm(5000, 5000, 1.0 / 450.0, 3, seed ^ 0x7E55A1);
  for (int r = 0; r < n_; ++r) {
    for (int c = 0; c < n_; ++c) {
      const double x = origin_m_ + c * spacing_m, y = origin_m_ + r * spacing_m;
      const double f = Fbm(x + 5000, y + 5000, 1.0 / 450.0, 3, seed ^ 0x7E55A1);
      z_[static_cast<size_t>(r) * n_ + c] = 2.0 * relief_m * (f - f0);  // 0 at the origin
    }
  }
}

double Terrain::Height(double e, double n) const {
  if (n_ == 0) return 0;
  double fx = std::clamp((e - origin_m_) / spacing_m_, 0.0, n_ - 1.000001);
  double fy = std::clamp((n - origin_m_) / spacing_m_, 0.0, n_ - 1.000001);
  const int c = static_cast<int>(fx), r = static_cast<int>(fy);
  fx -= c;
  fy -= r;
  const double* row = &z_[static_cast<size_t>(r) * n_ + c];
  const double a = row[0] + (row[1] - row[0]) * fx;
  const double b = row[n_] + (row[n_ + 1] - row[n_]) * fx;
  return a + (b - a) * fy;
}

const char* BlockTypeName(BlockType t) {
  switch (t) {
    case BlockType::kBuildings: return "buildings";
    case BlockType::kPark: return "park";
    case BlockType::kParking: return "parking";
    case BlockType::kPlaza: return "plaza";
    case BlockType::kWater: return "water";
    default: return "outside";
  }
}

void Vehicle::PoseAt(double t_s, Eigen::Vector2d* xy, double* yaw_rad) const {
  double s = 0;
  if (moving && track_length_m > 0) s = std::fmod(phase_m + speed_mps * t_s, track_length_m);
  *xy = start_xy + s * dir;
  *yaw_rad = std::atan2(dir.y(), dir.x());
}

namespace {

// cos / sin of the city rotation, memoised per thread (ToCity / FromCity run per shaded sample).
void CosSin(double angle, double* c, double* s) {
  thread_local double last = 0, last_c = 1, last_s = 0;
  if (angle != last) {
    last = angle;
    last_c = std::cos(angle);
    last_s = std::sin(angle);
  }
  *c = last_c;
  *s = last_s;
}

}  // namespace

Eigen::Vector2d World::ToCity(const Eigen::Vector2d& p) const {
  double c, s;
  CosSin(city_rotation_rad, &c, &s);
  return {c * p.x() + s * p.y(), -s * p.x() + c * p.y()};
}

Eigen::Vector2d World::FromCity(const Eigen::Vector2d& p) const {
  double c, s;
  CosSin(city_rotation_rad, &c, &s);
  return {c * p.x() - s * p.y(), s * p.x() + c * p.y()};
}

const Block* World::BlockAt(const Eigen::Vector2d& p) const {
  auto less = [](const Road& r, double v) { return r.pos_m < v; };
  const int i = static_cast<int>(std::lower_bound(roads_x.begin(), roads_x.end(), p.x(), less) -
                                 roads_x.begin()) - 1;
  const int j = static_cast<int>(std::lower_bound(roads_y.begin(), roads_y.end(), p.y(), less) -
                                 roads_y.begin()) - 1;
  if (i < 0 || j < 0 || i >= blocks_nx() || j >= static_cast<int>(roads_y.size()) - 1) return nullptr;
  const Block& b = blocks[static_cast<size_t>(j) * blocks_nx() + i];
  if (p.x() < b.min_city.x() || p.y() < b.min_city.y() || p.x() > b.max_city.x() ||
      p.y() > b.max_city.y())
    return nullptr;
  return &b;
}

std::array<Eigen::Vector2d, 4> World::Footprint(const Building& b) const {
  return {FromCity(b.min_city), FromCity({b.max_city.x(), b.min_city.y()}), FromCity(b.max_city),
          FromCity({b.min_city.x(), b.max_city.y()})};
}

bool World::InWorld(const Eigen::Vector2d& p, double margin_m) const {
  return std::abs(p.x()) <= half_m() + margin_m && std::abs(p.y()) <= half_m() + margin_m;
}

namespace {

cv::Vec3f PickColour(Rng& rng, const std::vector<cv::Vec3f>& palette) {
  const cv::Vec3f& c = palette[rng.Int(0, static_cast<int>(palette.size()) - 1)];
  const float j = static_cast<float>(rng.Uniform(0.9, 1.1));
  return cv::Vec3f(std::min(255.f, c[0] * j), std::min(255.f, c[1] * j), std::min(255.f, c[2] * j));
}

std::vector<Road> MakeRoads(Rng& rng, double extent) {
  std::vector<Road> roads;
  double pos = -extent + rng.Uniform(0, 40);
  while (pos < extent) {
    roads.push_back({pos, rng.Bernoulli(0.3) ? 14.0 : 9.0});
    pos += rng.Uniform(70, 120);
  }
  roads.push_back({pos, 9.0});
  return roads;
}

void AddBuildings(World& w, Rng& rng, Block& block) {
  const Eigen::Vector2d size = block.max_city - block.min_city;
  const int nx = std::clamp(static_cast<int>(std::round(size.x() / 28)), 1, 4);
  const int ny = std::clamp(static_cast<int>(std::round(size.y() / 28)), 1, 4);
  static const std::vector<cv::Vec3f> walls = {{200, 210, 220}, {170, 190, 215}, {150, 160, 170},
                                               {120, 150, 190}, {210, 215, 205}, {110, 120, 150}};
  static const std::vector<cv::Vec3f> roofs = {{120, 120, 125}, {60, 80, 150}, {70, 70, 75},
                                               {70, 120, 90}, {150, 150, 150}};
  for (int gy = 0; gy < ny; ++gy) {
    for (int gx = 0; gx < nx; ++gx) {
      const bool inner = nx >= 3 && ny >= 3 && gx > 0 && gx < nx - 1 && gy > 0 && gy < ny - 1;
      if (inner || rng.Bernoulli(0.12)) continue;  // courtyard
      Building b;
      b.id = static_cast<int>(w.buildings.size()) + 1;
      const Eigen::Vector2d cell(size.x() / nx, size.y() / ny);
      const Eigen::Vector2d lo = block.min_city + Eigen::Vector2d(gx * cell.x(), gy * cell.y());
      b.min_city = lo + Eigen::Vector2d(rng.Uniform(0.5, 2.5), rng.Uniform(0.5, 2.5));
      b.max_city = lo + cell - Eigen::Vector2d(rng.Uniform(0.5, 2.5), rng.Uniform(0.5, 2.5));
      b.height_m = std::round(rng.Uniform(8, 30) / 3.2) * 3.2 + 1.0;
      b.roof = static_cast<RoofStyle>(rng.Int(0, 3));
      b.wall_bgr = PickColour(rng, walls);
      b.roof_bgr = PickColour(rng, roofs);
      if (b.roof == RoofStyle::kTiles) b.roof_bgr = cv::Vec3f(55, 75, 160);
      if (b.roof == RoofStyle::kGreen) b.roof_bgr = cv::Vec3f(60, 125, 85);
      b.shops = rng.Bernoulli(0.5);
      double zmin = 1e9;
      for (const auto& c : w.Footprint(b)) zmin = std::min(zmin, w.terrain.Height(c.x(), c.y()));
      const Eigen::Vector2d centre = w.FromCity(0.5 * (b.min_city + b.max_city));
      b.base_z = zmin - 0.5;
      b.top_z = w.terrain.Height(centre.x(), centre.y()) + b.height_m;
      block.buildings.push_back(static_cast<int>(w.buildings.size()));
      w.buildings.push_back(b);
    }
  }
}

// Straight track along a road line clipped to the world square (ENU), false if none.
bool ClipTrack(const World& w, const Eigen::Vector2d& city_point, const Eigen::Vector2d& city_dir,
               Eigen::Vector2d* start, double* length) {
  double s_min = 1e9, s_max = -1e9;
  for (double s = -2 * w.half_m(); s <= 2 * w.half_m(); s += 2.0) {
    if (w.InWorld(w.FromCity(city_point + s * city_dir), -5)) {
      s_min = std::min(s_min, s);
      s_max = std::max(s_max, s);
    }
  }
  if (s_max - s_min < 30) return false;
  *start = w.FromCity(city_point + s_min * city_dir);
  *length = s_max - s_min;
  return true;
}

// True when a city point on a road of `axis` is within 10 m of a crossing road's edge.
bool NearCrossing(const World& w, int axis, const Eigen::Vector2d& city) {
  const double v = axis == 0 ? city.y() : city.x();
  for (const Road& r : axis == 0 ? w.roads_y : w.roads_x) {
    if (std::abs(v - r.pos_m) < 0.5 * r.width_m + 10) return true;
  }
  return false;
}

void AddVehicles(World& w, Rng& rng) {
  static const std::vector<cv::Vec3f> paints = {
      {235, 235, 235}, {30, 30, 30}, {180, 180, 185}, {110, 110, 115}, {40, 40, 190},
      {150, 80, 30}, {90, 40, 20}, {60, 110, 50}, {40, 200, 230}, {200, 200, 210}};
  auto add = [&](Eigen::Vector2d xy, Eigen::Vector2d dir, bool moving) -> Vehicle& {
    Vehicle v;
    v.id = static_cast<int>(w.vehicles.size()) + 1;
    const double r = rng.Uniform();
    if (r < 0.1) {
      v.class_name = "van"; v.length_m = 5.2; v.width_m = 2.0; v.height_m = 2.1;
    } else if (r < 0.14 && moving) {
      v.class_name = "truck"; v.length_m = 8.0; v.width_m = 2.5; v.height_m = 3.2;
    }
    v.colour_bgr = PickColour(rng, paints);
    v.start_xy = xy;
    v.dir = dir.normalized();
    v.moving = moving;
    w.vehicles.push_back(v);
    return w.vehicles.back();
  };
  const Eigen::Vector2d ey = w.FromCity({0, 1});
  for (Block& b : w.blocks) {
    if (b.type != BlockType::kParking) continue;
    for (double v0 = b.min_city.y(); v0 + 16 <= b.max_city.y(); v0 += 16) {
      for (double u = b.min_city.x() + 1.25; u + 1.25 <= b.max_city.x(); u += 2.5) {
        for (double row : {2.5, 13.5}) {
          if (!rng.Bernoulli(0.55)) continue;
          const double jitter = rng.Uniform(-0.15, 0.15);
          if (!w.InWorld(w.FromCity({u, v0 + row}), 30)) continue;
          Vehicle& v = add(w.FromCity({u + jitter, v0 + row}), rng.Bernoulli(0.5) ? ey : -ey, false);
          v.length_m = std::min(v.length_m, 4.6);
          v.in_reference = !rng.Bernoulli(w.options.reference_vehicles_removed);
        }
      }
    }
  }
  // Kerb-side parking and moving traffic on every road.
  for (int axis = 0; axis < 2; ++axis) {
    for (const Road& road : axis == 0 ? w.roads_x : w.roads_y) {
      const Eigen::Vector2d along_city = axis == 0 ? Eigen::Vector2d(0, 1) : Eigen::Vector2d(1, 0);
      const Eigen::Vector2d across_city(along_city.y(), -along_city.x());
      const Eigen::Vector2d line = axis == 0 ? Eigen::Vector2d(road.pos_m, 0)
                                             : Eigen::Vector2d(0, road.pos_m);
      Eigen::Vector2d start;
      double length;
      if (!ClipTrack(w, line, along_city, &start, &length)) continue;
      const Eigen::Vector2d dir = w.FromCity(along_city), across = w.FromCity(across_city);
      for (double s = rng.Uniform(5, 30); s < length; s += rng.Uniform(15, 60)) {
        const double side = rng.Bernoulli(0.5) ? 1 : -1;
        if (NearCrossing(w, axis, w.ToCity(start + s * dir))) continue;
        Vehicle& v = add(start + s * dir + side * (0.5 * road.width_m - 1.2) * across,
                         side * dir, false);
        v.in_reference = !rng.Bernoulli(w.options.reference_vehicles_removed);
      }
      const int moving = rng.Int(0, 2);
      for (int k = 0; k < moving; ++k) {
        const double side = rng.Bernoulli(0.5) ? 1 : -1;
        const Eigen::Vector2d lane = side * 0.18 * road.width_m * across;
        Vehicle& v = side > 0 ? add(start + lane, dir, true)
                              : add(start + length * dir + lane, -dir, true);
        v.speed_mps = rng.Uniform(4, 11);
        v.track_length_m = length;
        v.phase_m = rng.Uniform(0, length);
        v.in_reference = false;
      }
    }
  }
}

}  // namespace

absl::StatusOr<World> GenerateWorld(const WorldOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  World w;
  w.options = options;
  w.frame = LocalFrame(options.origin);
  auto utm = ToUtm(options.origin);
  if (!utm.ok()) return utm.status();
  w.utm_zone = utm->zone;
  w.utm_north = utm->northern;
  Rng rng(options.seed * 0x5851F42D4C957F2Dull + 17);
  const double half = w.half_m();
  w.terrain = Terrain(half * 1.5 + 300, 2.0, options.relief_m, options.seed);
  w.city_rotation_rad = rng.Uniform(-0.45, 0.45);
  const double extent = half * 1.45 + 60;
  w.roads_x = MakeRoads(rng, extent);
  w.roads_y = MakeRoads(rng, extent);
  const int nx = w.blocks_nx(), ny = static_cast<int>(w.roads_y.size()) - 1;
  w.blocks.resize(static_cast<size_t>(nx) * ny);
  // Block interiors and types; the block nearest the origin is a plaza (markers), its
  // neighbours a parking lot and a park, so even a tiny world has every kind.
  int nearest = -1;
  double best = 1e18;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      Block& b = w.blocks[static_cast<size_t>(j) * nx + i];
      const double sw = w.sidewalk_m;
      b.min_city = {w.roads_x[i].pos_m + 0.5 * w.roads_x[i].width_m + sw,
                    w.roads_y[j].pos_m + 0.5 * w.roads_y[j].width_m + sw};
      b.max_city = {w.roads_x[i + 1].pos_m - 0.5 * w.roads_x[i + 1].width_m - sw,
                    w.roads_y[j + 1].pos_m - 0.5 * w.roads_y[j + 1].width_m - sw};
      const Eigen::Vector2d centre = w.FromCity(0.5 * (b.min_city + b.max_city));
      const double r = rng.Uniform();
      b.type = r < 0.62 ? BlockType::kBuildings : r < 0.76 ? BlockType::kPark
             : r < 0.88 ? BlockType::kParking : r < 0.95 ? BlockType::kPlaza : BlockType::kWater;
      if (!w.InWorld(centre, 150)) b.type = BlockType::kOutside;
      if (centre.norm() < best) { best = centre.norm(); nearest = static_cast<int>(&b - &w.blocks[0]); }
    }
  }
  const int ci = nearest % nx, cj = nearest / nx;
  w.blocks[nearest].type = BlockType::kPlaza;
  if (ci + 1 < nx) w.blocks[nearest + 1].type = BlockType::kParking;
  if (cj + 1 < ny) w.blocks[nearest + nx].type = BlockType::kPark;
  if (ci > 0) w.blocks[nearest - 1].type = BlockType::kBuildings;
  for (Block& b : w.blocks) {
    if (b.type == BlockType::kBuildings) AddBuildings(w, rng, b);
  }
  // Landmarks: roundabouts at intersections, helipad rooftops on tall buildings.
  const int n_round = std::max(1, static_cast<int>(options.size_m / 500));
  for (int k = 0, tries = 0; k < n_round && tries < 200; ++tries) {
    const int i = rng.Int(1, nx - 1), j = rng.Int(1, ny - 1);
    const Eigen::Vector2d c(w.roads_x[i].pos_m, w.roads_y[j].pos_m);
    const Eigen::Vector2d enu = w.FromCity(c);
    if (!w.InWorld(enu, -0.15 * options.size_m)) continue;
    bool dup = false;
    for (const Landmark& l : w.landmarks) dup |= (l.center_enu.head<2>() - enu).norm() < 50;
    if (dup) continue;
    Landmark l;
    l.id = static_cast<int>(w.landmarks.size()) + 1;
    l.kind = "roundabout";
    l.name = absl::StrFormat("roundabout_%d", l.id);
    l.radius_m = 0.5 * std::min(w.roads_x[i].width_m, w.roads_y[j].width_m) + 4.0;
    l.center_enu = Eigen::Vector3d(enu.x(), enu.y(), w.terrain.Height(enu.x(), enu.y()));
    w.landmarks.push_back(l);
    ++k;
  }
  const int n_roof = std::max(2, static_cast<int>(options.size_m / 400));
  for (int k = 0, tries = 0; k < n_roof && tries < 500 && !w.buildings.empty(); ++tries) {
    const int bi = rng.Int(0, static_cast<int>(w.buildings.size()) - 1);
    Building& b = w.buildings[bi];
    const Eigen::Vector2d size = b.max_city - b.min_city;
    const Eigen::Vector2d enu = w.FromCity(0.5 * (b.min_city + b.max_city));
    if (b.roof == RoofStyle::kHelipad || std::min(size.x(), size.y()) < 16 ||
        !w.InWorld(enu, -0.1 * options.size_m))
      continue;
    b.roof = RoofStyle::kHelipad;
    b.roof_bgr = cv::Vec3f(90, 90, 95);
    Landmark l;
    l.id = static_cast<int>(w.landmarks.size()) + 1;
    l.kind = "rooftop";
    l.name = absl::StrFormat("rooftop_%d", l.id);
    l.radius_m = 0.5 * std::min(size.x(), size.y());
    l.center_enu = Eigen::Vector3d(enu.x(), enu.y(), b.top_z);
    l.building = bi;
    w.landmarks.push_back(l);
    ++k;
  }
  // Markers: origin and target 16 m apart in the central plaza, plus survey markers.
  const Block& plaza = w.blocks[nearest];
  const Eigen::Vector2d pc = 0.5 * (plaza.min_city + plaza.max_city);
  const double d = 16.0 / std::sqrt(2.0);
  const Eigen::Vector2d o_city = pc - Eigen::Vector2d(0.5 * d, 0.5 * d);
  const Eigen::Vector2d markers_city[] = {o_city, o_city + Eigen::Vector2d(d, d),
                                          pc + Eigen::Vector2d(-d, 0.6 * d),
                                          pc + Eigen::Vector2d(0.8 * d, -0.7 * d)};
  const char* roles[] = {"origin", "target", "survey", "survey"};
  for (int k = 0; k < 4; ++k) {
    Marker m;
    m.id = k;
    m.size_m = k < 2 ? 1.0 : 0.8;
    m.role = roles[k];
    const Eigen::Vector2d e = w.FromCity(markers_city[k]);
    m.center_enu = Eigen::Vector3d(e.x(), e.y(), w.terrain.Height(e.x(), e.y()) + 0.01);
    m.yaw_rad = w.city_rotation_rad + rng.Uniform(-0.3, 0.3);
    w.markers.push_back(m);
  }
  AddVehicles(w, rng);
  return w;
}

}  // namespace geoloc::sim
