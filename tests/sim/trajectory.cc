// Waypoint generation per profile and sampling along the polyline with smoothed heading.
#include "tests/sim/trajectory.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include "absl/strings/str_cat.h"
#include "tests/sim/pose_util.h"

namespace geoloc::sim {
namespace {

using Path = std::vector<Eigen::Vector2d>;

double PathLength(const Path& p) {
  double l = 0;
  for (size_t i = 1; i < p.size(); ++i) l += (p[i] - p[i - 1]).norm();
  return l;
}

Eigen::Vector2d PointAt(const Path& p, double s) {
  s = std::max(0.0, s);
  for (size_t i = 1; i < p.size(); ++i) {
    const double l = (p[i] - p[i - 1]).norm();
    if (s <= l || i + 1 == p.size()) return p[i - 1] + (p[i] - p[i - 1]) * std::min(1.0, s / std::max(l, 1e-9));
    s -= l;
  }
  return p.back();
}

// Random walk over the road grid's intersections (city frame), `length_m` long.
Path StreetWalk(const World& w, Rng& rng, double length_m) {
  const int nx = static_cast<int>(w.roads_x.size()), ny = static_cast<int>(w.roads_y.size());
  auto node = [&](int i, int j) { return w.FromCity({w.roads_x[i].pos_m, w.roads_y[j].pos_m}); };
  auto ok = [&](int i, int j) { return i >= 0 && j >= 0 && i < nx && j < ny && w.InWorld(node(i, j), -15); };
  int bi = 0, bj = 0;
  double best = 1e18;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      if (ok(i, j) && node(i, j).norm() < best) { best = node(i, j).norm(); bi = i; bj = j; }
  Path path = {node(bi, bj)};
  const int dirs[4][2] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
  int d = rng.Int(0, 3);
  double total = 0;
  for (int step = 0; step < 2000 && total < length_m; ++step) {
    const int options[3] = {d, (d + 1) % 4, (d + 3) % 4};
    const double r = rng.Uniform();
    int order[3] = {0, 1, 2};
    if (r > 0.6) std::swap(order[0], order[r > 0.8 ? 2 : 1]);
    bool moved = false;
    for (int k : order) {
      const int nd = options[k];
      if (ok(bi + dirs[nd][0], bj + dirs[nd][1])) {
        d = nd;
        bi += dirs[d][0];
        bj += dirs[d][1];
        moved = true;
        break;
      }
    }
    if (!moved) {  // dead end: turn around
      d = (d + 2) % 4;
      if (!ok(bi + dirs[d][0], bj + dirs[d][1])) break;
      bi += dirs[d][0];
      bj += dirs[d][1];
    }
    total += (node(bi, bj) - path.back()).norm();
    path.push_back(node(bi, bj));
  }
  return path;
}

}  // namespace

const std::vector<std::string>& ProfileNames() {
  static const std::vector<std::string> names = {"survey", "street", "markers", "transit", "long",
                                                 "landmarks"};
  return names;
}

absl::StatusOr<std::vector<FlightPose>> MakeTrajectory(const World& w, const std::string& profile,
                                                       uint64_t seed, int max_frames,
                                                       ProfileInfo* info_out) {
  Rng rng(seed * 0x2545F4914F6CDD1Dull + 99);
  ProfileInfo info;
  info.name = profile;
  Path path;
  std::function<double(double)> agl = [](double) { return 30.0; };
  if (profile == "street") {
    info = {profile, 8.0, 1.0, 35.0, 15.0};
    path = StreetWalk(w, rng, 2000);
    agl = [](double s) { return 15.0 + 3.0 * std::sin(s / 150.0); };
  } else if (profile == "long") {
    info = {profile, 12.0, 1.5, 60.0, 42.0};
    path = StreetWalk(w, rng, 5000);
    agl = [](double s) { return 42.0 + 12.0 * std::sin(s / 400.0); };
  } else if (profile == "survey") {
    info = {profile, 5.0, 1.0, 70.0, 35.0};
    const Block* park = nullptr;
    for (const Block& b : w.blocks)
      if (b.type == BlockType::kParking && w.InWorld(w.FromCity(0.5 * (b.min_city + b.max_city)), 0) &&
          (!park || w.FromCity(0.5 * (b.min_city + b.max_city)).norm() <
                        w.FromCity(0.5 * (park->min_city + park->max_city)).norm()))
        park = &b;
    const Eigen::Vector2d c = park ? 0.5 * (park->min_city + park->max_city) : w.ToCity({0, 0});
    const double half_len = std::min(100.0, 0.35 * w.options.size_m);
    for (int k = 0; k < 3; ++k) {
      const double y = c.y() + (k - 1) * 35.0, sx = k % 2 == 0 ? -1 : 1;
      path.push_back(w.FromCity({c.x() + sx * half_len, y}));
      path.push_back(w.FromCity({c.x() - sx * half_len, y}));
    }
    agl = [](double s) { return 35.0 + 4.0 * std::sin(s / 90.0); };
  } else if (profile == "markers") {
    info = {profile, 2.0, 0.5, 90.0, 8.0};
    const Marker* o = nullptr;
    const Marker* t = nullptr;
    for (const Marker& m : w.markers) {
      if (m.role == "origin") o = &m;
      if (m.role == "target") t = &m;
    }
    if (!o || !t) return absl::InvalidArgumentError("world has no origin/target markers");
    const Eigen::Vector2d oc = w.ToCity(o->center_enu.head<2>()), tc = w.ToCity(t->center_enu.head<2>());
    path = {w.FromCity({oc.x() - 15, oc.y()}), w.FromCity({tc.x(), oc.y()}),
            w.FromCity({tc.x(), tc.y() + 15})};
    agl = [](double) { return 8.0; };
  } else if (profile == "transit") {
    info = {profile, 8.0, 1.0, 90.0, 30.0};
    std::vector<Eigen::Vector2d> left;
    for (const Landmark& l : w.landmarks) left.push_back(l.center_enu.head<2>());
    if (left.empty()) return absl::InvalidArgumentError("world has no landmarks");
    std::sort(left.begin(), left.end(), [](const auto& a, const auto& b) { return a.x() < b.x(); });
    Path order = {left.front()};
    left.erase(left.begin());
    while (!left.empty()) {
      auto it = std::min_element(left.begin(), left.end(), [&](const auto& a, const auto& b) {
        return (a - order.back()).norm() < (b - order.back()).norm();
      });
      order.push_back(*it);
      left.erase(it);
    }
    const Eigen::Vector2d d0 = order.size() > 1 ? (order[1] - order[0]).normalized() : Eigen::Vector2d(1, 0);
    const Eigen::Vector2d d1 = order.size() > 1 ? (order.back() - order[order.size() - 2]).normalized() : d0;
    path.push_back(order.front() - 60 * d0);
    for (const auto& p : order) path.push_back(p);
    path.push_back(order.back() + 60 * d1);
    agl = [](double s) { return 30.0 + 2.0 * std::sin(s / 70.0); };
  } else if (profile == "landmarks") {
    // Seed 003's landmark flight, issue 12: nadir at 30 m AGL, 12.5 m/s, a frame every 2 s
    // (25 m: the 28 m along-track footprint tiles the ground). First a lawnmower over the
    // whole world (long stretches with no landmark, over every look-alike), then eight 60 m
    // crossings (four directions, both ways) over every ground-level landmark (roundabouts;
    // 30 m above the terrain is too close to a roof), each padded so that a frame falls within
    // a few metres of the landmark's centre (offsets 0, +-2.5, +-5 m along track).
    info = {profile, 12.5, 2.0, 90.0, 30.0};
    const double step = info.speed_mps * info.frame_interval_s;
    const double half = 0.4 * w.options.size_m;
    const double spacing = std::max(100.0, 0.3 * w.options.size_m);
    int row = 0;
    for (double y = -half; y <= half + 1e-6; y += spacing, ++row) {
      const double x0 = row % 2 == 0 ? -half : half;
      path.push_back({x0, y});
      path.push_back({-x0, y});
    }
    const double offsets[8] = {0, 2.5, -2.5, 5, -5, 1.25, -1.25, 3.75};
    for (const Landmark& l : w.landmarks) {
      if (l.kind != "roundabout") continue;
      const Eigen::Vector2d c = l.center_enu.head<2>();
      for (int k = 0; k < 8; ++k) {
        const double a = (k % 4) * M_PI / 4 + (k >= 4 ? M_PI : 0);
        const Eigen::Vector2d d(std::cos(a), std::sin(a)), n(-d.y(), d.x());
        const Eigen::Vector2d start = c - 30 * d;
        // Arc length at the centre if flown straight to `start`; pad with a sideways dogleg
        // (out by pad / 2 and back) so that it lands on a frame plus the offset.
        const double arc = PathLength(path) + (start - path.back()).norm() + 30;
        const double pad = std::fmod(std::fmod(offsets[k] - arc, step) + 2 * step, step);
        if (pad > 1e-3) {
          // Out and back perpendicular to the approach, away from the crossing line.
          const Eigen::Vector2d mid = 0.5 * (path.back() + start);
          const Eigen::Vector2d to = start - path.back();
          const Eigen::Vector2d side =
              to.norm() > 1e-6 ? Eigen::Vector2d(-to.y(), to.x()).normalized() : n;
          // Replace the straight leg by path.back() -> mid + h * side -> start, h chosen so
          // that the two legs are longer than the straight one by exactly `pad`.
          const double half_leg = 0.5 * to.norm(), target = half_leg + 0.5 * pad;
          const double h = std::sqrt(std::max(0.0, target * target - half_leg * half_leg));
          path.push_back(mid + h * side);
        }
        path.push_back(start);
        path.push_back(c + 30 * d);
      }
    }
    agl = [](double s) { return 30.0 + 1.0 * std::sin(s / 90.0); };
  } else {
    return absl::InvalidArgumentError(absl::StrCat("unknown profile '", profile, "'"));
  }
  info.length_m = PathLength(path);
  if (info.length_m < 10) return absl::InvalidArgumentError("world too small for profile " + profile);
  const double step = info.speed_mps * info.frame_interval_s;
  int n = static_cast<int>(std::floor(info.length_m / step)) + 1;
  if (max_frames > 0) n = std::min(n, max_frames);
  const double phase[3] = {rng.Uniform(0, 6.28), rng.Uniform(0, 6.28), rng.Uniform(0, 6.28)};
  const Eigen::Matrix3d body_from_cam = BodyFromCam(DegToRad(info.tilt_deg));
  std::vector<FlightPose> poses;
  for (int i = 0; i < n; ++i) {
    const double s = i * step, t = i * info.frame_interval_s;
    const Eigen::Vector2d p = PointAt(path, s);
    const Eigen::Vector2d ahead = PointAt(path, s + 6) - PointAt(path, s - 6);
    const double yaw = YawOfDirection(ahead.norm() > 1e-6 ? ahead : Eigen::Vector2d(0, 1));
    const double roll = DegToRad(2.0) * std::sin(0.7 * t + phase[0]);
    const double pitch = DegToRad(-2.0 + 1.5 * std::sin(0.45 * t + phase[1]));
    FlightPose pose;
    pose.t_s = t;
    pose.agl_m = agl(s) + 0.5 * std::sin(0.3 * t + phase[2]);
    pose.attitude_rad = Eigen::Vector3d(roll, pitch, yaw);
    const Eigen::Matrix3d enu_from_body = EnuFromBody(roll, pitch, yaw);
    pose.enu_from_cam.rotation = Eigen::Quaterniond(enu_from_body * body_from_cam).normalized();
    pose.enu_from_cam.translation = Eigen::Vector3d(p.x(), p.y(), w.terrain.Height(p.x(), p.y()) + pose.agl_m);
    poses.push_back(pose);
  }
  if (info_out) *info_out = info;
  return poses;
}

}  // namespace geoloc::sim
