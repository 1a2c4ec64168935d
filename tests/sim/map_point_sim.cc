// MapPointSimulator (tests/sim/map_point_sim.h).
#include "tests/sim/map_point_sim.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace geoloc::sim {
namespace {

struct Grid {
  int gx = 1, gy = 1;
};

Grid MakeGrid(int per_frame) {
  Grid g;
  g.gx = std::max(1, static_cast<int>(std::round(std::sqrt(per_frame * 4.0 / 3.0))));
  g.gy = std::max(1, per_frame / g.gx);
  return g;
}

}  // namespace

void MapPointSimulator::AddFrame(int frame, const Rigid3d& pose, int segment, const Scene& scene) {
  if (options_.per_frame <= 0) return;
  if (segment != live_segment_) {  // a VO reset: the new segment starts a new map
    live_.clear();
    live_segment_ = segment;
  }
  const Grid g = MakeGrid(options_.per_frame);
  const double cell_w = static_cast<double>(camera_.width) / g.gx;
  const double cell_h = static_cast<double>(camera_.height) / g.gy;
  std::vector<char> taken(static_cast<size_t>(g.gx) * g.gy, 0);
  const Rigid3d cam_from_enu = pose.Inverse();
  std::vector<size_t> still_live;
  auto observe = [&](size_t point, const Eigen::Vector2d& true_px) {
    MapPointObservationSim o;
    o.frame = frame;
    o.point = point;
    o.pixel = true_px + Eigen::Vector2d(rng_.Normal(0, options_.sigma_px),
                                        rng_.Normal(0, options_.sigma_px));
    points_[point].observations.push_back(static_cast<int>(observations_.size()));
    observations_.push_back(o);
    still_live.push_back(point);
  };
  // Tracked points (oldest first keep their cells).
  for (size_t p : live_) {
    const Eigen::Vector3d x = points_[p].enu;
    Eigen::Vector2d px;
    if (!camera_.Project(cam_from_enu * x, &px)) continue;
    if (!(px.x() >= -0.5 && px.x() < camera_.width - 0.5 && px.y() >= -0.5 &&
          px.y() < camera_.height - 0.5))
      continue;
    const Eigen::Vector3d to = x - pose.translation;
    const double dist = to.norm();
    if (!(dist > 1e-3) || dist > options_.max_range_m) continue;
    const RayHit hit = scene.CastRay(pose.translation, to / dist, dist + 1.0);
    // Visible when the ray hits the point itself (not an occluder in front, not the empty
    // place a moving vehicle left).
    if (hit.kind == HitKind::kSky || std::abs(hit.t - dist) > std::max(0.05, 0.003 * dist)) continue;
    const int cx = std::clamp(static_cast<int>((px.x() + 0.5) / cell_w), 0, g.gx - 1);
    const int cy = std::clamp(static_cast<int>((px.y() + 0.5) / cell_h), 0, g.gy - 1);
    char& t = taken[static_cast<size_t>(cy) * g.gx + cx];
    if (t) continue;
    t = 1;
    observe(p, px);
  }
  // New points in the empty cells.
  for (int a = 0; a < g.gy; ++a) {
    for (int b = 0; b < g.gx; ++b) {
      if (taken[static_cast<size_t>(a) * g.gx + b]) continue;
      const double u = (b + rng_.Uniform(0.1, 0.9)) * cell_w - 0.5;
      const double v = (a + rng_.Uniform(0.1, 0.9)) * cell_h - 0.5;
      const Eigen::Vector3d d = (pose.rotation * camera_.PixelRay(u, v)).normalized();
      const RayHit hit = scene.CastRay(pose.translation, d, options_.max_range_m);
      if (hit.kind == HitKind::kSky) continue;
      SimMapPoint mp;
      mp.id = points_.size() + 1;
      mp.segment = segment;
      mp.enu = hit.point;
      points_.push_back(mp);
      observe(points_.size() - 1, Eigen::Vector2d(u, v));
    }
  }
  std::sort(still_live.begin(), still_live.end());
  live_ = std::move(still_live);
}

void MapPointSimulator::Finish(const VoTrack& vo, const std::vector<Rigid3d>& truth) {
  const double min_parallax = options_.min_parallax_deg * M_PI / 180.0;
  for (SimMapPoint& mp : points_) {
    if (mp.observations.empty()) continue;
    const int first = observations_[mp.observations.front()].frame;
    const Eigen::Vector3d fallback = vo.ToVo(first, truth[first], mp.enu);
    mp.in_vo = fallback;
    if (mp.observations.size() < 2) continue;
    // Rays of the observations in the VO frame.
    std::vector<Eigen::Vector3d> centres, rays;
    for (int oi : mp.observations) {
      const MapPointObservationSim& o = observations_[oi];
      const Rigid3d& v = vo.vo_from_cam[o.frame];
      centres.push_back(v.translation);
      rays.push_back((v.rotation * camera_.PixelRay(o.pixel.x(), o.pixel.y())).normalized());
    }
    double parallax = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      for (size_t j = i + 1; j < rays.size(); ++j) {
        parallax = std::max(parallax, std::acos(std::clamp(rays[i].dot(rays[j]), -1.0, 1.0)));
      }
    }
    if (parallax < min_parallax) continue;
    // min sum_j |(I - r_j r_j^T)(X - c_j)|^2 / depth_j^2 (an angular error), reweighted.
    Eigen::Vector3d x = fallback;
    bool ok = true;
    for (int iter = 0; iter < 4 && ok; ++iter) {
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
      for (size_t j = 0; j < rays.size(); ++j) {
        const double depth = std::max(1e-6, (x - centres[j]).dot(rays[j]));
        const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - rays[j] * rays[j].transpose();
        A += P / (depth * depth);
        rhs += P * centres[j] / (depth * depth);
      }
      const Eigen::Vector3d next = A.ldlt().solve(rhs);
      ok = next.allFinite();
      for (size_t j = 0; j < rays.size() && ok; ++j) ok = (next - centres[j]).dot(rays[j]) > 0;
      if (ok) x = next;
    }
    if (ok) mp.in_vo = x;
  }
}

}  // namespace geoloc::sim
