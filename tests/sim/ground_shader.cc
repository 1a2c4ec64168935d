// Ground and facade shading: analytic classification in the city frame plus value noise.
#include "tests/sim/ground_shader.h"

#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include "tests/sim/random.h"

namespace geoloc::sim {
namespace {

cv::Vec3f Mix(const cv::Vec3f& a, const cv::Vec3f& b, double t) {
  const float f = static_cast<float>(std::clamp(t, 0.0, 1.0));
  return a * (1 - f) + b * f;
}

double Frac(double x, double period) { return x / period - std::floor(x / period); }

const cv::Vec3f kWhite(222, 226, 228);

cv::Vec3f Grass(double x, double y, double season, uint64_t seed) {
  const double n1 = Fbm(x, y, 0.04, 3, seed + 1), n2 = Fbm(x, y, 0.6, 3, seed + 2);
  const cv::Vec3f a = Mix({62, 132, 72}, {60, 150, 160}, season);
  const cv::Vec3f b = Mix({48, 108, 88}, {55, 115, 140}, season);
  return Mix(a, b, n1) * static_cast<float>(0.8 + 0.4 * n2);
}

cv::Vec3f Asphalt(double x, double y, uint64_t seed, float base) {
  const double n = Fbm(x, y, 0.08, 2, seed + 3), g = ValueNoise(x * 4, y * 4, seed + 4);
  const float v = static_cast<float>(base * (0.85 + 0.25 * n + 0.12 * g));
  return {v, v, v * 1.03f};
}

// Trees on a jittered 9 m lattice; returns true and the canopy colour when (x, y) is inside one.
bool Tree(double x, double y, double season, uint64_t seed, double density, cv::Vec3f* out) {
  const double cell = 9.0;
  const int64_t ix = static_cast<int64_t>(std::floor(x / cell));
  const int64_t iy = static_cast<int64_t>(std::floor(y / cell));
  for (int64_t dy = -1; dy <= 1; ++dy) {
    for (int64_t dx = -1; dx <= 1; ++dx) {
      if (Hash2(ix + dx, iy + dy, seed + 10) > density) continue;
      const double cx = (ix + dx + 0.2 + 0.6 * Hash2(ix + dx, iy + dy, seed + 11)) * cell;
      const double cy = (iy + dy + 0.2 + 0.6 * Hash2(ix + dx, iy + dy, seed + 12)) * cell;
      const double r = 2.0 + 2.0 * Hash2(ix + dx, iy + dy, seed + 13);
      const double d = std::hypot(x - cx, y - cy);
      const double wobble = 0.5 * (ValueNoise(x * 1.5, y * 1.5, seed + 14) - 0.5);
      if (d < r + wobble) {
        const double shade = 0.65 + 0.35 * (1 - d / r) + 0.25 * ValueNoise(x * 3, y * 3, seed + 15);
        *out = Mix({38, 92, 45}, {30, 95, 170}, season) * static_cast<float>(shade);
        return true;
      }
    }
  }
  return false;
}

cv::Vec3f Roof(const World& w, const Building& b, const Eigen::Vector2d& c, uint64_t seed) {
  const Eigen::Vector2d lo = c - b.min_city, hi = b.max_city - c;
  const double edge = std::min({lo.x(), lo.y(), hi.x(), hi.y()});
  const Eigen::Vector2d size = b.max_city - b.min_city;
  const double n = Fbm(c.x(), c.y(), 1.5, 2, seed + 20);
  if (edge < 0.45) return cv::Vec3f(175, 178, 180) * static_cast<float>(0.9 + 0.2 * n);  // parapet
  cv::Vec3f col = b.roof_bgr * static_cast<float>(0.82 + 0.36 * n);
  switch (b.roof) {
    case RoofStyle::kTiles: {
      const bool along_x = size.x() > size.y();
      const double across = along_x ? c.y() : c.x();
      const double mid = along_x ? 0.5 * (b.min_city.y() + b.max_city.y())
                                 : 0.5 * (b.min_city.x() + b.max_city.x());
      if (std::abs(across - mid) < 0.25) return cv::Vec3f(40, 50, 100);  // ridge
      const float side = across > mid ? 1.0f : 0.8f;
      col *= side * static_cast<float>(Frac(across, 0.4) < 0.15 ? 0.7 : 1.0);
      break;
    }
    case RoofStyle::kMembrane: {
      const int64_t ix = static_cast<int64_t>(std::floor(lo.x() / 6)), iy = static_cast<int64_t>(std::floor(lo.y() / 6));
      if (Hash2(ix + b.id * 97, iy, seed + 21) < 0.35 && Frac(lo.x(), 6) < 0.3 && Frac(lo.y(), 6) < 0.25)
        return cv::Vec3f(185, 188, 190) * static_cast<float>(Frac(lo.x(), 6) < 0.04 ? 0.6 : 1.0);
      break;
    }
    case RoofStyle::kHelipad: {
      const Eigen::Vector2d m = 0.5 * (b.min_city + b.max_city);
      const double s = 0.5 * std::min(size.x(), size.y());
      const Eigen::Vector2d d = c - m;
      const double r = d.norm();
      if (std::abs(r - 0.75 * s) < 0.45) return cv::Vec3f(40, 200, 235);  // yellow ring
      const double h = 0.35 * s;
      const bool bar = std::abs(std::abs(d.x()) - 0.6 * h) < 0.18 * h && std::abs(d.y()) < h;
      const bool cross = std::abs(d.y()) < 0.15 * h && std::abs(d.x()) < 0.6 * h;
      if (bar || cross) return kWhite;
      break;
    }
    case RoofStyle::kGreen:
      col *= static_cast<float>(0.8 + 0.4 * Fbm(c.x(), c.y(), 0.9, 2, seed + 22));
      break;
    default:
      break;
  }
  (void)w;
  return col;
}

cv::Vec3f BlockSurface(const World& w, const Block& blk, const Eigen::Vector2d& c, double season,
                       uint64_t seed) {
  const Eigen::Vector2d lo = c - blk.min_city;
  cv::Vec3f tree;
  switch (blk.type) {
    case BlockType::kBuildings: {
      for (int bi : blk.buildings) {
        const Building& b = w.buildings[bi];
        if (c.x() >= b.min_city.x() && c.x() <= b.max_city.x() && c.y() >= b.min_city.y() &&
            c.y() <= b.max_city.y())
          return Roof(w, b, c, seed);
      }
      if (Tree(c.x(), c.y(), season, seed, 0.25, &tree)) return tree;
      const double n = Fbm(c.x(), c.y(), 0.15, 3, seed + 30);
      if (n > 0.55) return Grass(c.x(), c.y(), season, seed);
      return cv::Vec3f(150, 158, 165) * static_cast<float>(0.85 + 0.3 * ValueNoise(c.x() * 2, c.y() * 2, seed + 31));
    }
    case BlockType::kPark: {
      const Eigen::Vector2d size = blk.max_city - blk.min_city;
      const double diag = std::abs(lo.x() * size.y() - lo.y() * size.x()) / size.norm();
      const double wave = 3.0 * std::sin(lo.x() * 0.08);
      if (diag < 1.3 || std::abs(lo.y() - 0.5 * size.y() - wave) < 1.1)
        return cv::Vec3f(150, 178, 195) * static_cast<float>(0.85 + 0.3 * ValueNoise(c.x() * 3, c.y() * 3, seed + 40));
      if (Tree(c.x(), c.y(), season, seed, 0.55, &tree)) return tree;
      return Grass(c.x(), c.y(), season, seed);
    }
    case BlockType::kParking: {
      cv::Vec3f a = Asphalt(c.x(), c.y(), seed, 72);
      const double v = std::fmod(lo.y(), 16.0);
      const bool bay_row = v < 5.0 || v > 11.0;
      if (bay_row && Frac(lo.x(), 2.5) < 0.05) return kWhite * 0.9f;
      if (std::abs(v - 5.0) < 0.06 || std::abs(v - 11.0) < 0.06) return kWhite * 0.85f;
      return a;
    }
    case BlockType::kPlaza: {
      const int64_t ix = static_cast<int64_t>(std::floor(c.x() / 0.6)), iy = static_cast<int64_t>(std::floor(c.y() / 0.6));
      if (Frac(c.x(), 0.6) < 0.06 || Frac(c.y(), 0.6) < 0.06) return cv::Vec3f(115, 120, 125);
      const double h = Hash2(ix, iy, seed + 50);
      const double big = Fbm(c.x(), c.y(), 0.1, 2, seed + 51);
      return cv::Vec3f(150, 165, 182) * static_cast<float>(0.75 + 0.3 * h + 0.2 * big);
    }
    case BlockType::kWater: {
      const double edge = std::min({lo.x(), lo.y(), blk.max_city.x() - c.x(), blk.max_city.y() - c.y()});
      if (edge < 2.0) return cv::Vec3f(140, 150, 155) * static_cast<float>(0.8 + 0.4 * ValueNoise(c.x() * 2, c.y() * 2, seed + 60));
      const double r = Fbm(c.x() + 0.3 * c.y(), c.y(), 0.35, 3, seed + 61);
      return cv::Vec3f(115, 88, 45) * static_cast<float>(0.85 + 0.3 * r);
    }
    default:
      break;
  }
  // Fields outside the city: 40 m patches of crops with furrows.
  const int64_t ix = static_cast<int64_t>(std::floor(c.x() / 40)), iy = static_cast<int64_t>(std::floor(c.y() / 40));
  const double h = Hash2(ix, iy, seed + 70);
  const cv::Vec3f crop = h < 0.33 ? cv::Vec3f(70, 140, 120) : h < 0.66 ? cv::Vec3f(80, 160, 175) : cv::Vec3f(50, 105, 75);
  const double furrow = 0.85 + 0.15 * std::sin((h > 0.5 ? c.x() : c.y()) * 4.0);
  return Mix(crop, Grass(c.x(), c.y(), season, seed), 0.3) * static_cast<float>(furrow);
}

// Tree density of the surface at a city point (0 where no trees grow).
double TreeDensityAt(const World& w, const Eigen::Vector2d& c) {
  const Block* blk = w.BlockAt(c);
  if (blk == nullptr) return 0;
  if (blk->type == BlockType::kPark) return 0.55;
  if (blk->type != BlockType::kBuildings) return 0;
  for (int bi : blk->buildings) {
    const Building& b = w.buildings[bi];
    if (c.x() >= b.min_city.x() && c.x() <= b.max_city.x() && c.y() >= b.min_city.y() &&
        c.y() <= b.max_city.y())
      return 0;
  }
  return 0.25;
}

// Entry distance of the horizontal ray c + t * d (t >= 0) into an axis-aligned box, or < 0.
double RayBoxEntry(const Eigen::Vector2d& c, const Eigen::Vector2d& d, const Eigen::Vector2d& lo,
                   const Eigen::Vector2d& hi) {
  double t0 = 0, t1 = 1e30;
  for (int k = 0; k < 2; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (c[k] < lo[k] || c[k] > hi[k]) return -1;
      continue;
    }
    double a = (lo[k] - c[k]) / d[k], b = (hi[k] - c[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return -1;
  }
  return t0;
}

}  // namespace

GroundStyle ReferenceStyle(const WorldOptions& o) {
  GroundStyle style;
  style.season = 0;
  style.sun = {o.reference_sun_azimuth_deg, o.reference_sun_elevation_deg,
               o.reference_shadow_strength};
  return style;
}

namespace {

// Shared set-up of the shadow tests: the point in the city frame, the horizontal direction
// towards the sun there (the city frame is a rotation of ENU), tan(elevation), and whether the
// point is a roof top (roofs are lit).
struct ShadowRay {
  Eigen::Vector2d c, d;
  double tan_el = 1;
  bool roof = false;
};

ShadowRay MakeShadowRay(const World& w, double east, double north, const SunLight& sun) {
  ShadowRay r;
  const double az = sun.azimuth_deg * M_PI / 180;
  r.tan_el = std::tan(std::clamp(sun.elevation_deg, 1.0, 90.0) * M_PI / 180);
  r.c = w.ToCity({east, north});
  r.d = w.ToCity({std::sin(az), std::cos(az)});
  if (const Block* here = w.BlockAt(r.c)) {
    for (int bi : here->buildings) {
      const Building& b = w.buildings[bi];
      if (r.c.x() >= b.min_city.x() && r.c.x() <= b.max_city.x() && r.c.y() >= b.min_city.y() &&
          r.c.y() <= b.max_city.y())
        r.roof = true;
    }
  }
  return r;
}

bool BuildingShadow(const World& w, const ShadowRay& r) {
  // Buildings of the blocks the ray crosses within the reach of a 40 m wall's shadow.
  const double reach = std::min(120.0, 40.0 / r.tan_el);
  const Block* last = nullptr;
  for (double s = 0; s <= reach; s += 0.5) {
    const Block* blk = w.BlockAt(r.c + s * r.d);
    if (blk == nullptr || blk == last) continue;
    last = blk;
    for (int bi : blk->buildings) {
      const Building& b = w.buildings[bi];
      const double t = RayBoxEntry(r.c, r.d, b.min_city, b.max_city);
      if (t >= 0 && t * r.tan_el < b.height_m) return true;
    }
  }
  return false;
}

}  // namespace

bool InBuildingShadow(const World& w, double east, double north, const SunLight& sun) {
  if (sun.shadow_strength <= 0) return false;
  const ShadowRay r = MakeShadowRay(w, east, north, sun);
  return !r.roof && BuildingShadow(w, r);
}

bool InShadow(const World& w, double east, double north, const SunLight& sun) {
  if (sun.shadow_strength <= 0) return false;
  const ShadowRay r = MakeShadowRay(w, east, north, sun);
  if (r.roof) return false;
  cv::Vec3f unused;
  const uint64_t seed = w.options.seed * 7919 + 1;
  const double density_here = TreeDensityAt(w, r.c);
  if (density_here > 0 && Tree(r.c.x(), r.c.y(), 0, seed, density_here, &unused)) return false;
  if (BuildingShadow(w, r)) return true;
  // Tree canopies: the disc at 7 m, cast along the sun direction.
  const Eigen::Vector2d canopy = r.c + (7.0 / r.tan_el) * r.d;
  const double density = TreeDensityAt(w, canopy);
  return density > 0 && Tree(canopy.x(), canopy.y(), 0, seed, density, &unused);
}

cv::Vec3f ShadeGround(const World& w, double east, double north, const GroundStyle& style) {
  const uint64_t seed = w.options.seed * 7919 + 1;
  const Eigen::Vector2d c = w.ToCity({east, north});
  const double season = style.season;
  cv::Vec3f out;
  bool done = false;
  for (const Landmark& l : w.landmarks) {
    if (l.kind != "roundabout") continue;
    const Eigen::Vector2d lc = w.ToCity(l.center_enu.head<2>());
    const double r = (c - lc).norm();
    if (r > l.radius_m) continue;
    const double island = l.radius_m - 4.5;
    if (r < island - 0.3) {
      out = Frac(std::atan2(c.y() - lc.y(), c.x() - lc.x()), M_PI / 6) < 0.5 && r > 0.5 * island
                ? cv::Vec3f(80, 60, 200) : Grass(c.x(), c.y(), season, seed);
    } else if (r < island) {
      out = kWhite;
    } else {
      out = Asphalt(c.x(), c.y(), seed, 88);
      if (std::abs(r - island - 2.3) < 0.08 && Frac(std::atan2(c.y() - lc.y(), c.x() - lc.x()) * r, 3.0) < 0.5)
        out = kWhite;
    }
    done = true;
    break;
  }
  if (!done) {
    auto nearest = [](const std::vector<Road>& roads, double v) {
      const Road* best = &roads[0];
      for (const Road& r : roads) if (std::abs(r.pos_m - v) < std::abs(best->pos_m - v)) best = &r;
      return best;
    };
    const Road* rx = nearest(w.roads_x, c.x());
    const Road* ry = nearest(w.roads_y, c.y());
    const double dx = c.x() - rx->pos_m, dy = c.y() - ry->pos_m;
    const double hx = 0.5 * rx->width_m, hy = 0.5 * ry->width_m;
    const bool on_x = std::abs(dx) < hx, on_y = std::abs(dy) < hy;
    if (on_x || on_y) {
      out = Asphalt(c.x(), c.y(), seed, 88);
      if (on_x && on_y) {
      } else {
        // Along-road coordinate a, across coordinate d, distance to crossing edge e.
        const double a = on_x ? c.y() : c.x(), d = on_x ? dx : dy, h = on_x ? hx : hy;
        const double e = on_x ? std::abs(dy) - hy : std::abs(dx) - hx;
        if (e > 0.8 && e < 4.0) {
          if (Frac(d + h, 1.0) < 0.5 && std::abs(d) < h - 0.3) out = kWhite;  // zebra crossing
        } else if (e >= 4.0) {
          if (std::abs(d) < 0.12 && Frac(a, 6.0) < 0.5) out = kWhite;  // dashed centre line
          if (std::abs(std::abs(d) - (h - 0.45)) < 0.11) out = kWhite;   // edge lines
        }
      }
    } else if (std::abs(dx) < hx + w.sidewalk_m || std::abs(dy) < hy + w.sidewalk_m) {
      const double kerb = std::min(std::abs(dx) - hx, std::abs(dy) - hy);
      if (kerb >= 0 && kerb < 0.25) {
        out = cv::Vec3f(195, 198, 200);
      } else if (Frac(c.x(), 0.5) < 0.05 || Frac(c.y(), 0.5) < 0.05) {
        out = cv::Vec3f(135, 140, 142);
      } else {
        out = cv::Vec3f(168, 174, 178) * static_cast<float>(0.9 + 0.2 * ValueNoise(c.x() * 2, c.y() * 2, seed + 80));
      }
    } else {
      const Block* blk = w.BlockAt(c);
      static const Block kOutside{};
      out = BlockSurface(w, blk ? *blk : kOutside, c, season, seed);
    }
  }
  const double grain = 0.93 + 0.14 * ValueNoise(c.x() * 1.7, c.y() * 1.7, seed + 90);
  out *= static_cast<float>(grain);
  if (InShadow(w, east, north, style.sun)) {
    // Shadowed ground keeps the sky's bluish light.
    const float k = static_cast<float>(1 - style.sun.shadow_strength);
    out = cv::Vec3f(out[0] * std::min(1.f, k * 1.15f), out[1] * k, out[2] * k * 0.92f);
  }
  for (int k = 0; k < 3; ++k) out[k] = std::clamp(out[k], 0.f, 255.f);
  return out;
}

namespace {

// A saturated-ish colour from three hashes (signs, posters, murals, curtains).
cv::Vec3f HashColour(uint64_t seed, int64_t a, int64_t b) {
  const double h1 = Hash2(a, b, seed + 11), h2 = Hash2(a, b, seed + 12), h3 = Hash2(a, b, seed + 13);
  // One channel strong, one weak: colours a sign painter would use, not greys.
  const int strong = static_cast<int>(h1 * 3), weak = (strong + 1 + static_cast<int>(h2 * 2)) % 3;
  cv::Vec3f c;
  for (int k = 0; k < 3; ++k) c[k] = static_cast<float>(90 + 100 * h3);
  c[strong] = static_cast<float>(200 + 50 * h2);
  c[weak] = static_cast<float>(20 + 60 * h1);
  return c;
}

// Block letters: a glyph is a 3 x 5 bit pattern drawn from the hash of its index.
bool GlyphBit(uint64_t seed, int64_t glyph, double fx, double fy) {
  const int col = std::clamp(static_cast<int>(fx * 3), 0, 2), row = std::clamp(static_cast<int>(fy * 5), 0, 4);
  return Hash2(glyph * 5 + row, col, seed + 17) < 0.55;
}

}  // namespace

FacadeStyle MakeFacadeStyle(const World& w, const Building& b, int face) {
  FacadeStyle s;
  s.seed = Mix64(w.options.seed * 7919 + 2 + 31 * static_cast<uint64_t>(b.id) + face);
  Rng rng(s.seed);
  s.length_m = face < 2 ? b.max_city.y() - b.min_city.y() : b.max_city.x() - b.min_city.x();
  s.height_m = b.height_m;
  const float tint = static_cast<float>(rng.Uniform(0.85, 1.12));
  s.wall = b.wall_bgr * tint;
  static const cv::Vec3f kFrames[] = {{225, 228, 230}, {50, 50, 55}, {40, 70, 110},
                                      {60, 110, 60},  {50, 50, 150}, {170, 175, 180}};
  static const cv::Vec3f kGlass[] = {{120, 95, 70}, {95, 100, 80}, {70, 80, 90}, {135, 120, 95}, {55, 55, 60}};
  static const cv::Vec3f kShutters[] = {{60, 120, 70}, {50, 60, 140}, {150, 150, 150}, {40, 90, 150},
                                        {120, 80, 50}, {200, 205, 210}};
  s.frame = kFrames[rng.Int(0, 5)];
  s.glass = kGlass[rng.Int(0, 4)];
  s.shutter = kShutters[rng.Int(0, 5)];
  s.accent = rng.Bernoulli(0.5) ? s.wall * 0.7f : HashColour(s.seed, 1, 2) * 0.8f;
  s.trim = rng.Bernoulli(0.5) ? cv::Vec3f(215, 218, 220) : s.wall * 0.65f;
  s.finish = rng.Int(0, 3);
  s.floor_h = rng.Uniform(2.8, 3.8);
  s.ground_h = s.floor_h + rng.Uniform(0.0, 1.2);
  s.bay_w = rng.Uniform(1.8, 4.2);
  s.bay_offset = rng.Uniform(0, s.bay_w);
  s.win_w = rng.Uniform(0.35, 0.7);
  s.win_h = rng.Uniform(0.38, 0.62);
  s.win_z0 = rng.Uniform(0.18, 0.92 - s.win_h);
  s.blank_bays = rng.Bernoulli(0.4) ? rng.Uniform(0.1, 0.35) : 0.0;
  s.shutter_p = rng.Bernoulli(0.45) ? rng.Uniform(0.1, 0.6) : 0.0;
  s.curtain_p = rng.Uniform(0.05, 0.4);
  s.balcony_p = rng.Bernoulli(0.35) ? rng.Uniform(0.2, 0.8) : 0.0;
  s.shops = b.shops && rng.Bernoulli(0.85);
  s.shop_w = rng.Uniform(4.0, 8.0);
  s.door_w = rng.Uniform(1.0, 1.8);
  s.door_u = rng.Uniform(0.15, 0.85) * s.length_m;
  s.mural = s.length_m > 8 && s.height_m > 7 && rng.Bernoulli(0.45);
  if (s.mural) {
    const double mw = std::min(s.length_m * 0.8, rng.Uniform(4, 11));
    s.mural_u0 = rng.Uniform(0.05 * s.length_m, s.length_m - mw - 0.05 * s.length_m + 1e-9);
    s.mural_u1 = s.mural_u0 + mw;
    s.mural_z0 = s.ground_h + rng.Uniform(0.2, 1.5);
    s.mural_z1 = std::min(s.height_m - 1.0, s.mural_z0 + rng.Uniform(3, 9));
    s.mural_freq = rng.Uniform(0.25, 0.6);
    for (int k = 0; k < 4; ++k) s.mural_colours[k] = HashColour(s.seed, 40 + k, 3);
  }
  s.posters = s.length_m > 6 ? rng.Int(0, 2) : 0;
  for (int k = 0; k < s.posters; ++k) {
    s.poster_u[k] = rng.Uniform(0.1, 0.9) * (s.length_m - 1.4);
    s.poster_colours[k][0] = HashColour(s.seed, 60 + k, 4);
    s.poster_colours[k][1] = HashColour(s.seed, 70 + k, 5) * 0.5f;
  }
  return s;
}

cv::Vec3f ShadeFacade(const FacadeStyle& s, double u, double z) {
  const uint64_t seed = s.seed;
  const double grime = Fbm(u, z, 0.35, 3, seed + 1);
  const float weather = static_cast<float>(0.8 + 0.32 * grime);
  if (z > s.height_m - 0.6) {  // cornice with a dentil row
    const bool dentil = z < s.height_m - 0.45 && Frac(u, 0.5) < 0.5;
    return s.trim * (dentil ? 0.75f : 1.0f) * weather;
  }
  if (z < 0.25) return cv::Vec3f(90, 95, 100) * weather;
  // A mural: an fBm picture quantised to four colours, unique to the wall.
  if (s.mural && u > s.mural_u0 && u < s.mural_u1 && z > s.mural_z0 && z < s.mural_z1) {
    const double n = Fbm(u - s.mural_u0, z, s.mural_freq, 3, seed + 77);
    const double m = ValueNoise(u * 0.9, z * 0.9, seed + 78);
    const int k = std::clamp(static_cast<int>((n - 0.25) * 8), 0, 3) ^ (m > 0.7 ? 1 : 0);
    return s.mural_colours[k];
  }
  // Posters at eye level: a two-colour picture and a line of lettering.
  for (int k = 0; k < s.posters; ++k) {
    const double pu = u - s.poster_u[k], pz = z - 0.7;
    if (pu > 0 && pu < 1.4 && pz > 0 && pz < 2.0) {
      if (pu < 0.05 || pu > 1.35 || pz < 0.05 || pz > 1.95) return cv::Vec3f(30, 30, 30);
      if (pz > 1.5 && pz < 1.85) {
        const double gx = (pu - 0.1) / 0.3;
        if (gx > 0 && gx < 4 && Frac(gx, 1.0) < 0.8 &&
            GlyphBit(seed + k, static_cast<int64_t>(gx), Frac(gx, 1.0) / 0.8, (1.85 - pz) / 0.35))
          return s.poster_colours[k][1];
        return cv::Vec3f(235, 235, 235);
      }
      const double n = Fbm(pu, pz, 1.6, 2, seed + 90 + k);
      return n > 0.5 ? s.poster_colours[k][0] : s.poster_colours[k][1];
    }
  }
  if (z < s.ground_h) {  // ground floor
    if (s.shops) {
      const double su = u / s.shop_w;
      const int64_t shop = static_cast<int64_t>(std::floor(su));
      const double fu = su - std::floor(su);
      const double h = Hash2(shop, 7, seed + 3);
      const double sign_z0 = s.ground_h - 0.85, sign_z1 = s.ground_h - 0.2;
      if (z > sign_z0 && z < sign_z1 && fu > 0.06 && fu < 0.94) {
        const cv::Vec3f bg = HashColour(seed, shop, 8);
        const cv::Vec3f fg = Hash2(shop, 9, seed) < 0.5 ? cv::Vec3f(240, 240, 240) : cv::Vec3f(25, 25, 30);
        // Lettering: glyphs 0.42 m wide with gaps, over a hashed part of the sign.
        const double text_u0 = 0.12 + 0.2 * h, text_u1 = 0.88 - 0.2 * Hash2(shop, 10, seed);
        const double pos = (fu - text_u0) * s.shop_w / 0.42;
        const double gz = (z - sign_z0 - 0.12) / (sign_z1 - sign_z0 - 0.24);
        if (fu > text_u0 && fu < text_u1 && gz > 0 && gz < 1 && Frac(pos, 1.0) < 0.75 &&
            GlyphBit(seed + 1000 * shop, static_cast<int64_t>(std::floor(pos)), Frac(pos, 1.0) / 0.75, 1 - gz))
          return fg;
        return bg;
      }
      const double door0 = 0.1 + 0.6 * Hash2(shop, 11, seed), door1 = door0 + 1.1 / s.shop_w;
      if (z > 0.3 && z < sign_z0 - 0.15 && fu > 0.06 && fu < 0.94) {
        if (fu > door0 && fu < door1 && z < 2.4) {
          return Frac(fu - door0, (door1 - door0) / 2) < 0.1 ? s.frame : cv::Vec3f(45, 40, 38);
        }
        // Shop window: goods behind the glass, coloured by shop.
        const double g = ValueNoise(u * 2.2, z * 2.2, seed + 4 + shop);
        const cv::Vec3f goods = HashColour(seed, shop, 12) * 0.55f;
        return Mix(cv::Vec3f(70, 62, 55), goods, g > 0.55 ? 1.0 : 0.2) * static_cast<float>(0.85 + 0.3 * grime);
      }
      return s.accent * weather;
    }
    if (std::abs(u - s.door_u) < 0.5 * s.door_w + 0.15 && z < 2.45) {
      if (std::abs(u - s.door_u) > 0.5 * s.door_w || z > 2.3) return s.trim;
      const bool panel = Frac(z, 0.55) < 0.12 || std::abs(u - s.door_u) < 0.04;
      return panel ? s.shutter * 0.6f : s.shutter * 0.85f;
    }
  }
  // Window grid: ground floor (when not shops) and upper floors.
  const bool ground = z < s.ground_h;
  const double fz = ground ? z / s.ground_h : Frac(z - s.ground_h, s.floor_h);
  const int64_t level = ground ? 0 : 1 + static_cast<int64_t>(std::floor((z - s.ground_h) / s.floor_h));
  const double bu = (u + s.bay_offset) / s.bay_w;
  const int64_t bay = static_cast<int64_t>(std::floor(bu));
  const double fu = bu - std::floor(bu);
  cv::Vec3f wall = s.wall;
  switch (s.finish) {
    case 1: {  // brick: 0.3 m courses, staggered, each brick its own shade
      const int64_t course = static_cast<int64_t>(std::floor(z / 0.3));
      const double bx = (u + (course % 2) * 0.35) / 0.7;
      if (Frac(z, 0.3) < 0.12 || Frac(bx, 1.0) < 0.06) wall = cv::Vec3f(175, 180, 185);
      else wall *= static_cast<float>(0.85 + 0.3 * Hash2(static_cast<int64_t>(std::floor(bx)), course, seed + 6));
      break;
    }
    case 2:
      if (!ground && fz < 0.1) wall = s.accent;
      break;
    case 3:
      if (fu < 0.07 || fu > 0.93) wall = s.accent;
      break;
    default: break;
  }
  wall *= weather;
  if (Hash2(bay, 0, seed + 7) < s.blank_bays) return wall;
  const double w0 = 0.5 - 0.5 * s.win_w, w1 = 0.5 + 0.5 * s.win_w;
  const double z0 = s.win_z0, z1 = s.win_z0 + s.win_h;
  const double state = Hash2(bay, level, seed + 5);
  // Balcony: a railing in front of the lower part of the window, wider than it.
  if (!ground && Hash2(bay, level, seed + 8) < s.balcony_p && fu > w0 - 0.12 && fu < w1 + 0.12 &&
      fz > z0 - 0.08 && fz < z0 + 0.3) {
    return (Frac(u, 0.15) < 0.35 || fz > z0 + 0.26) ? s.frame * 0.6f : wall * 0.6f;
  }
  if (fu > w0 && fu < w1 && fz > z0 && fz < z1) {
    const double wu = (fu - w0) / (w1 - w0), wz = (fz - z0) / (z1 - z0);
    if (std::abs(wu - 0.5) < 0.03 || (s.finish != 3 && std::abs(wz - 0.62) < 0.03)) return s.frame;  // muntins
    if (state < s.shutter_p) return s.shutter * static_cast<float>(Frac(z, 0.09) < 0.3 ? 0.8 : 1.0);
    if (state < s.shutter_p + s.curtain_p) {
      const cv::Vec3f c = HashColour(seed, bay, level) * 0.75f;
      const double half_drawn = Hash2(bay, level, seed + 9);
      if (wz > half_drawn) return c * static_cast<float>(0.85 + 0.15 * std::sin(wu * 40));
    }
    const double lit = Hash2(bay, level, seed + 10);
    const float grad = static_cast<float>(0.75 + 0.45 * wz);
    return (s.glass * static_cast<float>(0.75 + 0.5 * lit)) * grad;
  }
  const double m = 0.06;
  if (fu > w0 - m && fu < w1 + m && fz > z0 - m && fz < z1 + m) return s.frame;
  if (fu > w0 - m && fu < w1 + m && fz > z0 - m - 0.06 && fz <= z0 - m) return s.trim;  // sill
  return wall;
}

cv::Vec3f ShadeFacade(const World& w, const Building& b, double u, double z, int face) {
  return ShadeFacade(MakeFacadeStyle(w, b, face), u, z);
}

cv::Mat RasterizeGround(const World& w, double min_east, double max_north, double gsd, int width,
                        int height, const GroundStyle& style) {
  cv::Mat out(height, width, CV_8UC3);
  const int threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int r = t; r < height; r += threads) {
        cv::Vec3b* row = out.ptr<cv::Vec3b>(r);
        const double n = max_north - (r + 0.5) * gsd;
        for (int c = 0; c < width; ++c) {
          const cv::Vec3f v = ShadeGround(w, min_east + (c + 0.5) * gsd, n, style);
          row[c] = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]),
                             cv::saturate_cast<uchar>(v[2]));
        }
      }
    });
  }
  for (auto& th : pool) th.join();
  return out;
}

}  // namespace geoloc::sim
