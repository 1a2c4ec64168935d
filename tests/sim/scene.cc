// Scene: ground raster, uniform-grid ray casting through boxes, marker plates, shading.
#include "tests/sim/scene.h"

#include <algorithm>
#include <cmath>

#include <opencv2/aruco.hpp>

#include "tests/sim/random.h"

namespace geoloc::sim {
namespace {

const Eigen::Vector3d kSun = Eigen::Vector3d(-0.55, -0.45, 0.70).normalized();

// Slab test of a ray against a vertical box; returns t of entry (or -1) and the face.
double IntersectBox(const SceneBox& b, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                    int* face, double* lx_out, double* ly_out) {
  const double px = o.x() - b.center.x(), py = o.y() - b.center.y();
  const double lo[3] = {b.cos_yaw * px + b.sin_yaw * py, -b.sin_yaw * px + b.cos_yaw * py, o.z()};
  const double ld[3] = {b.cos_yaw * d.x() + b.sin_yaw * d.y(), -b.sin_yaw * d.x() + b.cos_yaw * d.y(),
                        d.z()};
  const double mn[3] = {-b.half_x, -b.half_y, b.z_min}, mx[3] = {b.half_x, b.half_y, b.z_max};
  double t_near = -1e30, t_far = 1e30;
  int near_face = -1;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(ld[a]) < 1e-12) {
      if (lo[a] < mn[a] || lo[a] > mx[a]) return -1;
      continue;
    }
    double t0 = (mn[a] - lo[a]) / ld[a], t1 = (mx[a] - lo[a]) / ld[a];
    int f = 2 * a;  // entering through the min face
    if (t0 > t1) { std::swap(t0, t1); f = 2 * a + 1; }
    if (t0 > t_near) { t_near = t0; near_face = f; }
    t_far = std::min(t_far, t1);
    if (t_near > t_far) return -1;
  }
  if (t_near <= 1e-6) return -1;
  *face = near_face;
  *lx_out = lo[0] + t_near * ld[0];
  *ly_out = lo[1] + t_near * ld[1];
  return t_near;
}

}  // namespace

Scene::Scene(const World& world, const GroundStyle& style, double gsd_m, double margin_m,
             bool texture)
    : world_(&world), style_(style), gsd_(gsd_m) {
  const double half = world.half_m() + margin_m;
  const int n = static_cast<int>(std::ceil(2 * half / gsd_m));
  ground_min_east_ = -half;
  ground_max_north_ = half;
  if (texture) ground_ = RasterizeGround(world, -half, half, gsd_m, n, n, style);
  grid_min_ = -half;
  grid_n_ = static_cast<int>(std::ceil(2 * half / cell_m_));
  cells_.resize(static_cast<size_t>(grid_n_) * grid_n_);
  for (size_t i = 0; i < world.buildings.size(); ++i) {
    const Building& b = world.buildings[i];
    SceneBox box;
    box.center = world.FromCity(0.5 * (b.min_city + b.max_city));
    box.cos_yaw = std::cos(world.city_rotation_rad);
    box.sin_yaw = std::sin(world.city_rotation_rad);
    box.half_x = 0.5 * (b.max_city.x() - b.min_city.x());
    box.half_y = 0.5 * (b.max_city.y() - b.min_city.y());
    box.z_min = b.base_z;
    box.z_max = b.top_z;
    box.kind = HitKind::kBuilding;
    box.index = static_cast<int>(i);
    statics_.push_back(box);
    Insert(box, static_cast<int>(statics_.size()) - 1, false);
    for (int face = 0; face < 4; ++face) facades_.push_back(MakeFacadeStyle(world, b, face));
    max_top_ = std::max(max_top_, b.top_z);
  }
  const cv::Ptr<cv::aruco::Dictionary> dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  for (size_t i = 0; i < world.markers.size(); ++i) {
    const Marker& m = world.markers[i];
    cv::Mat bits;
    cv::aruco::drawMarker(dict, m.id, 6, bits, 1);
    marker_bits_.push_back(bits);
    const double r = 0.75 * m.size_m;
    int x0, y0, x1, y1;
    if (!CellOf(m.center_enu.x() - r, m.center_enu.y() - r, &x0, &y0) ||
        !CellOf(m.center_enu.x() + r, m.center_enu.y() + r, &x1, &y1))
      continue;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) cells_[static_cast<size_t>(y) * grid_n_ + x].markers.push_back(static_cast<int>(i));
  }
  SetVehicles(0, false);
}

bool Scene::CellOf(double east, double north, int* cx, int* cy) const {
  *cx = static_cast<int>(std::floor((east - grid_min_) / cell_m_));
  *cy = static_cast<int>(std::floor((north - grid_min_) / cell_m_));
  const bool inside = *cx >= 0 && *cy >= 0 && *cx < grid_n_ && *cy < grid_n_;
  *cx = std::clamp(*cx, 0, grid_n_ - 1);
  *cy = std::clamp(*cy, 0, grid_n_ - 1);
  return inside;
}

void Scene::Insert(const SceneBox& box, int id, bool dynamic) {
  const double r = std::abs(box.half_x * box.cos_yaw) + std::abs(box.half_y * box.sin_yaw);
  const double s = std::abs(box.half_x * box.sin_yaw) + std::abs(box.half_y * box.cos_yaw);
  int x0, y0, x1, y1;
  const bool a = CellOf(box.center.x() - r, box.center.y() - s, &x0, &y0);
  const bool b = CellOf(box.center.x() + r, box.center.y() + s, &x1, &y1);
  if (!a && !b && (x0 == x1 || y0 == y1)) return;  // wholly outside the grid
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      Cell& c = cells_[static_cast<size_t>(y) * grid_n_ + x];
      (dynamic ? c.dynamics : c.statics).push_back(id);
      c.max_z = std::max(c.max_z, box.z_max);
      if (!dynamic) c.static_max_z = c.max_z;
    }
  }
}

void Scene::SetVehicles(double t_s, bool reference) {
  for (Cell& c : cells_) {
    c.dynamics.clear();
    c.max_z = c.static_max_z;
  }
  vehicles_.clear();
  for (size_t i = 0; i < world_->vehicles.size(); ++i) {
    const Vehicle& v = world_->vehicles[i];
    if (reference && (!v.in_reference || v.moving)) continue;
    Eigen::Vector2d xy;
    double yaw;
    v.PoseAt(reference ? 0 : t_s, &xy, &yaw);
    if (!world_->InWorld(xy, 90)) continue;
    SceneBox box;
    box.center = xy;
    box.cos_yaw = std::cos(yaw);
    box.sin_yaw = std::sin(yaw);
    box.half_x = 0.5 * v.length_m;
    box.half_y = 0.5 * v.width_m;
    const double ground = world_->terrain.Height(xy.x(), xy.y());
    box.z_min = ground - 0.05;
    box.z_max = ground + v.height_m;
    box.kind = HitKind::kVehicle;
    box.index = static_cast<int>(i);
    vehicles_.push_back(box);
    Insert(box, static_cast<int>(vehicles_.size()) - 1, true);
    max_top_ = std::max(max_top_, box.z_max);
  }
}

double Scene::GroundT(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max) const {
  if (d.z() > -1e-9) return -1;
  const Terrain& terrain = world_->terrain;
  double t = (terrain.Height(o.x(), o.y()) - o.z()) / d.z();
  for (int it = 0; it < 8; ++it) {
    t = std::clamp(t, 0.0, t_max * 1.01);
    const double h = terrain.Height(o.x() + t * d.x(), o.y() + t * d.y());
    const double next = (h - o.z()) / d.z();
    if (std::abs(next - t) < 1e-5) { t = next; break; }
    t = next;
  }
  return t > 0 && t <= t_max ? t : -1;
}

RayHit Scene::CastRay(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max) const {
  RayHit hit;
  hit.t = t_max;
  const double tg = GroundT(o, d, t_max);
  if (tg > 0) { hit.kind = HitKind::kGround; hit.t = tg; }
  // Only the part of the ray below the tallest box can hit one.
  double t_start = 0;
  if (o.z() > max_top_) t_start = d.z() < -1e-9 ? (max_top_ - o.z()) / d.z() : 1e30;
  if (t_start < hit.t) {
    // 2D DDA through the grid from the ray point at t_start.
    const double ox = o.x() + t_start * d.x(), oy = o.y() + t_start * d.y();
    int cx, cy;
    const bool inside = CellOf(ox, oy, &cx, &cy);
    if (inside) {
      const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
      const double inf = 1e30;
      double tmx = std::abs(d.x()) < 1e-12 ? inf
          : t_start + ((grid_min_ + (cx + (sx > 0)) * cell_m_) - ox) / d.x();
      double tmy = std::abs(d.y()) < 1e-12 ? inf
          : t_start + ((grid_min_ + (cy + (sy > 0)) * cell_m_) - oy) / d.y();
      const double dtx = std::abs(d.x()) < 1e-12 ? inf : cell_m_ / std::abs(d.x());
      const double dty = std::abs(d.y()) < 1e-12 ? inf : cell_m_ / std::abs(d.y());
      // A rising ray above the tallest box cannot hit one any more (sky rays of street-level
      // views used to walk the whole grid).
      const double t_above = d.z() > 1e-12 ? (max_top_ - o.z()) / d.z() : 1e30;
      double t_enter = t_start;
      while (true) {
        if (t_enter > t_above) break;
        const Cell& cell = cells_[static_cast<size_t>(cy) * grid_n_ + cx];
        const double t_exit_cell = std::min(std::min(tmx, tmy), hit.t);
        // The ray's lowest point in this cell: where it leaves (falling) or enters (rising).
        const double z_low = o.z() + d.z() * (d.z() < 0 ? t_exit_cell : t_enter);
        for (int pass = z_low > cell.max_z ? 2 : 0; pass < 2; ++pass) {
          const std::vector<int>& ids = pass == 0 ? cell.statics : cell.dynamics;
          const std::vector<SceneBox>& boxes = pass == 0 ? statics_ : vehicles_;
          for (int id : ids) {
            int face;
            double lx, ly;
            const SceneBox& b = boxes[id];
            const double t = IntersectBox(b, o, d, &face, &lx, &ly);
            if (t > 0 && t < hit.t) {
              hit.t = t;
              hit.kind = b.kind;
              hit.index = b.index;
              hit.face = face;
              hit.u = face < 2 ? ly + b.half_y : lx + b.half_x;
            }
          }
        }
        const double t_exit = std::min(tmx, tmy);
        if (hit.t <= t_exit) break;
        t_enter = t_exit;
        if (tmx < tmy) { cx += sx; tmx += dtx; } else { cy += sy; tmy += dty; }
        if (cx < 0 || cy < 0 || cx >= grid_n_ || cy >= grid_n_) break;
      }
    }
  }
  hit.point = o + hit.t * d;
  if (hit.kind == HitKind::kGround) {
    int cx, cy;
    if (CellOf(hit.point.x(), hit.point.y(), &cx, &cy)) {
      for (int mi : cells_[static_cast<size_t>(cy) * grid_n_ + cx].markers) {
        const Marker& m = world_->markers[mi];
        const double t = (m.center_enu.z() - o.z()) / d.z();
        if (t <= 0 || t > hit.t + 0.3) continue;
        const Eigen::Vector3d p = o + t * d;
        const double ex = p.x() - m.center_enu.x(), ny = p.y() - m.center_enu.y();
        const double c = std::cos(m.yaw_rad), s = std::sin(m.yaw_rad);
        const double lx = c * ex + s * ny, ly = -s * ex + c * ny;
        if (std::max(std::abs(lx), std::abs(ly)) > 0.7 * m.size_m) continue;
        hit.kind = HitKind::kMarker;
        hit.t = t;
        hit.point = p;
        hit.index = mi;
        hit.face = 5;
        break;
      }
    }
  }
  return hit;
}

cv::Vec3f Scene::SampleGround(double east, double north) const {
  const double fx = std::clamp((east - ground_min_east_) / gsd_ - 0.5, 0.0, ground_.cols - 1.001);
  const double fy = std::clamp((ground_max_north_ - north) / gsd_ - 0.5, 0.0, ground_.rows - 1.001);
  const int c = static_cast<int>(fx), r = static_cast<int>(fy);
  const float ax = static_cast<float>(fx - c), ay = static_cast<float>(fy - r);
  const cv::Vec3b* r0 = ground_.ptr<cv::Vec3b>(r) + c;
  const cv::Vec3b* r1 = ground_.ptr<cv::Vec3b>(r + 1) + c;
  cv::Vec3f out;
  for (int k = 0; k < 3; ++k) {
    const float top = r0[0][k] + (r0[1][k] - r0[0][k]) * ax;
    const float bottom = r1[0][k] + (r1[1][k] - r1[0][k]) * ax;
    out[k] = top + (bottom - top) * ay;
  }
  return out;
}

cv::Vec3f Scene::Shade(const RayHit& hit, const Eigen::Vector3d& d, double footprint_m) const {
  const World& w = *world_;
  const Eigen::Vector3d& p = hit.point;
  cv::Vec3f col;
  switch (hit.kind) {
    case HitKind::kSky: {
      const double e = std::clamp(d.z(), 0.0, 1.0);
      return cv::Vec3f(235, 225, 215) * static_cast<float>(1 - e) +
             cv::Vec3f(225, 170, 120) * static_cast<float>(e);
    }
    case HitKind::kGround:
    case HitKind::kBuilding:
      if (hit.kind == HitKind::kGround || hit.face == 5) {
        col = SampleGround(p.x(), p.y());
        // Close up, evaluate the texture itself (sharper than the raster), blended in.
        const double direct = std::clamp((0.5 * gsd_ - footprint_m) / (0.25 * gsd_), 0.0, 1.0);
        if (direct > 0) {
          const cv::Vec3f sharp = ShadeGround(w, p.x(), p.y(), style_);
          col = col * static_cast<float>(1 - direct) + sharp * static_cast<float>(direct);
        }
        const double fade = std::clamp(1.0 - footprint_m * 12.0, 0.0, 1.0);
        if (fade > 0) {
          const double n = ValueNoise(p.x() * 25, p.y() * 25, w.options.seed + 991) - 0.5;
          col *= static_cast<float>(1.0 + 0.16 * fade * n);
        }
        break;
      } else {
        const Building& b = w.buildings[hit.index];
        const double ground = b.top_z - b.height_m;
        col = ShadeFacade(facades_[4 * static_cast<size_t>(hit.index) + std::clamp(hit.face, 0, 3)],
                          hit.u, p.z() - ground);
        const SceneBox& box = statics_[hit.index];
        Eigen::Vector3d n;
        const double sgn = hit.face % 2 == 0 ? -1 : 1;
        if (hit.face < 2) n = Eigen::Vector3d(sgn * box.cos_yaw, sgn * box.sin_yaw, 0);
        else n = Eigen::Vector3d(-sgn * box.sin_yaw, sgn * box.cos_yaw, 0);
        col *= static_cast<float>((0.55 + 0.45 * std::max(0.0, n.dot(kSun))) / (0.55 + 0.45 * kSun.z()));
        break;
      }
    case HitKind::kVehicle: {
      const Vehicle& v = w.vehicles[hit.index];
      const SceneBox* box = nullptr;
      for (const SceneBox& b : vehicles_) if (b.index == hit.index) { box = &b; break; }
      const double zr = p.z() - (box ? box->z_min : 0);
      const double px = p.x() - box->center.x(), py = p.y() - box->center.y();
      const double lx = box->cos_yaw * px + box->sin_yaw * py;  // + = front
      col = v.colour_bgr;
      if (hit.face == 5) {
        if (lx > 0.1 * v.length_m && lx < 0.3 * v.length_m) col = cv::Vec3f(45, 40, 40);
        if (lx < -0.3 * v.length_m && lx > -0.42 * v.length_m) col = cv::Vec3f(50, 45, 45);
      } else {
        if (zr < 0.35) col = cv::Vec3f(28, 28, 30);
        else if (zr > 0.58 * v.height_m && zr < 0.92 * v.height_m) col = cv::Vec3f(55, 48, 45);
        col *= 0.8f;
      }
      break;
    }
    case HitKind::kMarker: {
      const Marker& m = w.markers[hit.index];
      const double ex = p.x() - m.center_enu.x(), ny = p.y() - m.center_enu.y();
      const double c = std::cos(m.yaw_rad), s = std::sin(m.yaw_rad);
      const double lx = c * ex + s * ny, ly = -s * ex + c * ny;
      const double h = 0.5 * m.size_m;
      col = cv::Vec3f(232, 232, 232);
      if (std::abs(lx) < h && std::abs(ly) < h) {
        const int cc = std::clamp(static_cast<int>(std::floor((lx + h) / m.size_m * 6)), 0, 5);
        const int rr = std::clamp(static_cast<int>(std::floor((h - ly) / m.size_m * 6)), 0, 5);
        if (marker_bits_[hit.index].at<uchar>(rr, cc) < 128) col = cv::Vec3f(22, 22, 22);
      }
      break;
    }
  }
  const float haze = static_cast<float>(1.0 - std::exp(-hit.t / 1500.0));
  return col * (1 - haze) + cv::Vec3f(230, 220, 212) * haze;
}

}  // namespace geoloc::sim
