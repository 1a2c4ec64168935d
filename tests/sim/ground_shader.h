// Procedural surface appearance of the world: the top-down albedo of any ground point (roads
// with lane marks and crossings, sidewalks, parks with trees, parking bays, plazas, water, roofs,
// roundabouts) and building facades (windows, shop fronts, signs). Pure functions of position,
// so the orthophoto and every rendered view agree. Colours are BGR in [0, 255].
#pragma once

#include <opencv2/core.hpp>

#include "tests/sim/world.h"

namespace geoloc::sim {

// Sunlight for cast shadows: buildings and tree canopies darken the ground on the side away
// from the sun. The reference ortho and a flight can be lit from different directions (another
// time of day), which moves every shadow edge between them.
struct SunLight {
  double azimuth_deg = 180;   // where the light comes from, clockwise from north
  double elevation_deg = 45;  // above the horizon, (0, 90]
  double shadow_strength = 0; // fraction of the light a shadow takes away; 0 = no shadows
};

// Appearance of the ground that changes between reference and flight time.
struct GroundStyle {
  double season = 0;  // 0 = summer (reference); 1 = late autumn (yellow grass, orange trees)
  SunLight sun;
};

// The reference-time style of a world: summer, lit by its reference sun.
GroundStyle ReferenceStyle(const WorldOptions& options);

// True when the ground point at ENU (east, north) lies in the shadow of a building (exact ray
// test against the box) or of a tree canopy (canopy disc cast from 7 m). Roof tops are lit.
bool InShadow(const World& world, double east_m, double north_m, const SunLight& sun);
// The building part of InShadow alone (false on roofs).
bool InBuildingShadow(const World& world, double east_m, double north_m, const SunLight& sun);

// Albedo of the top surface (ground or roof) seen from above at ENU (east, north).
cv::Vec3f ShadeGround(const World& world, double east_m, double north_m, const GroundStyle& style);

// Facade colour of building `b` at horizontal position `u_m` along the wall and `z_m` above
// the ground at the building; `face` (0..3) varies the pattern per wall.
cv::Vec3f ShadeFacade(const World& world, const Building& b, double u_m, double z_m, int face);

// Rasterizes ShadeGround on a north-up ENU grid: pixel (c, r) centre at
// (min_east + (c + 0.5) * gsd, max_north - (r + 0.5) * gsd). Parallel over rows, deterministic.
cv::Mat RasterizeGround(const World& world, double min_east_m, double max_north_m, double gsd_m,
                        int width, int height, const GroundStyle& style);

}  // namespace geoloc::sim
