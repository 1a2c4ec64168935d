// Flight profiles: the true camera trajectory of a flight over a World, sampled at keyframe
// times. survey (seed 001: lawnmower at 35 m, 20 deg off nadir), street (seed 000: along
// streets at 15 m, forward-oblique), markers (seed 002: 8 m nadir pass with a right-angle turn
// over the origin and target markers 16 m apart), transit (seed 003: nadir at 30 m over the
// landmarks), long (5 km over the street grid, 30-55 m, oblique), landmarks (issue 12: a
// lawnmower over the world at 30 m, nadir, then eight crossings of every roundabout).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "tests/sim/random.h"
#include "tests/sim/world.h"

namespace geoloc::sim {

struct ProfileInfo {
  std::string name;
  double speed_mps = 8, frame_interval_s = 1, tilt_deg = 90, nominal_agl_m = 30;
  double length_m = 0;  // path length before any frame cap
};

struct FlightPose {
  double t_s = 0;
  Rigid3d enu_from_cam;
  Eigen::Vector3d attitude_rad = Eigen::Vector3d::Zero();  // body roll, pitch, yaw (cw from north)
  double agl_m = 0;  // camera height above the terrain (not roofs)
};

// Names of the profiles MakeTrajectory accepts.
const std::vector<std::string>& ProfileNames();

// The true trajectory of `profile`; at most `max_frames` poses when max_frames > 0.
// INVALID_ARGUMENT for an unknown profile or a world too small for it.
absl::StatusOr<std::vector<FlightPose>> MakeTrajectory(const World& world, const std::string& profile,
                                                       uint64_t seed, int max_frames,
                                                       ProfileInfo* info);

}  // namespace geoloc::sim
