// VO map points as a feature-based VO (ORB-SLAM) keeps them: a 3-D scene point keeps its id in
// every keyframe that sees it (projected inside the image, not occluded: the ray from the
// camera hits it first), until its VO segment ends (a tracking reset starts a new map) or a
// keyframe loses it. Per keyframe the image is divided into a grid of about `per_frame` cells:
// a tracked point keeps its cell (the older point wins a shared cell, the other's track ends),
// an empty cell gets a new point where the ray through a jittered pixel of the cell hits the
// scene. Observations are the true projection plus Gaussian pixel noise. Each point's VO
// position is what the VO's bundle adjustment would give with its keyframe poses fixed:
// triangulated from the VO poses of the keyframes that observe it (rays through the noisy
// pixels, weighted by inverse depth; so it carries the VO's drift and scale as the poses do);
// a point seen once, or with under `min_parallax_deg` between its rays, is placed as that
// keyframe's depth would put it (VoTrack::ToVo at its first keyframe).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/rigid3.h"
#include "tests/sim/camera_model.h"
#include "tests/sim/random.h"
#include "tests/sim/scene.h"
#include "tests/sim/vo_sim.h"

namespace geoloc::sim {

struct MapPointOptions {
  int per_frame = 80;           // grid cells per keyframe (<= 0: no map points)
  double sigma_px = 0.7;        // observation noise
  double max_range_m = 300;     // rays beyond this see nothing
  double min_parallax_deg = 1;  // below: no triangulation (the first keyframe's depth)
};

struct SimMapPoint {
  uint64_t id = 0;
  int segment = 0;                       // VO segment of its keyframes
  Eigen::Vector3d enu = Eigen::Vector3d::Zero();    // the true scene point
  Eigen::Vector3d in_vo = Eigen::Vector3d::Zero();  // its VO position (after Finish)
  std::vector<int> observations;         // indices into MapPointSimulator::observations()
};

struct MapPointObservationSim {
  int frame = 0;
  size_t point = 0;             // index into MapPointSimulator::points()
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // raw (distorted) pixel, with noise
};

class MapPointSimulator {
 public:
  MapPointSimulator(const CameraModel& camera, const MapPointOptions& options, Rng rng)
      : camera_(camera), options_(options), rng_(rng) {}

  // Frames in order (frame = 0, 1, ...): tracks the live points into `enu_from_cam` and seeds
  // new ones in empty cells. `segment` is the frame's VO segment.
  void AddFrame(int frame, const Rigid3d& enu_from_cam, int segment, const Scene& scene);
  // After the last frame: the points' VO positions from `vo` (the VO of the same frames) and
  // the true poses.
  void Finish(const VoTrack& vo, const std::vector<Rigid3d>& enu_from_cam);

  const std::vector<SimMapPoint>& points() const { return points_; }
  const std::vector<MapPointObservationSim>& observations() const { return observations_; }

 private:
  CameraModel camera_;
  MapPointOptions options_;
  Rng rng_;
  std::vector<SimMapPoint> points_;
  std::vector<MapPointObservationSim> observations_;
  std::vector<size_t> live_;  // points seen in the previous frame, oldest first
  int live_segment_ = -1;
};

}  // namespace geoloc::sim
