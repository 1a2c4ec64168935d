// Procedural surface appearance of the world: the top-down albedo of any ground point (roads
// with lane marks and crossings, sidewalks, parks with trees, parking bays, plazas, water, roofs,
// roundabouts) and building facades (windows, shop fronts, signs). Pure functions of position,
// so the orthophoto and every rendered view agree. Colours are BGR in [0, 255].
#pragma once

#include <cstdint>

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

// The look of one wall (building x face), drawn once from the world seed, the building id and
// the face: every wall its own window grid (bay width, floor height, window size), wall finish
// (plain, brick, floor bands, pilasters), frame / glass / shutter colours, ground floor (shops
// with their own signs and lettering, or a door), and on some walls a mural and posters, so a
// facade is recognisable from another viewpoint as a real one is, not a repeated texture.
struct FacadeStyle {
  uint64_t seed = 0;
  double length_m = 10, height_m = 10;  // wall extent: u in [0, length], z in [0, height]
  cv::Vec3f wall, accent, frame, glass, shutter, trim;
  int finish = 0;            // 0 plain render, 1 brick, 2 bands between floors, 3 pilasters
  double floor_h = 3.2, ground_h = 3.4;  // upper floor height; ground floor height
  double bay_w = 2.6, bay_offset = 0;    // window grid along the wall
  double win_w = 0.5, win_h = 0.5, win_z0 = 0.28;  // window size / sill, fractions of bay / floor
  double blank_bays = 0, shutter_p = 0, curtain_p = 0, balcony_p = 0;
  bool shops = false;
  double shop_w = 6, door_u = 2, door_w = 1.2;
  bool mural = false;
  double mural_u0 = 0, mural_u1 = 0, mural_z0 = 0, mural_z1 = 0, mural_freq = 0.3;
  cv::Vec3f mural_colours[4];
  int posters = 0;
  double poster_u[2] = {0, 0};
  cv::Vec3f poster_colours[2][2];
};

FacadeStyle MakeFacadeStyle(const World& world, const Building& b, int face);

// Facade colour of a wall (style) at horizontal position `u_m` along it and `z_m` above the
// ground at the building.
cv::Vec3f ShadeFacade(const FacadeStyle& style, double u_m, double z_m);
// The same with the style drawn on the fly (MakeFacadeStyle); `face` 0..3.
cv::Vec3f ShadeFacade(const World& world, const Building& b, double u_m, double z_m, int face);

// Rasterizes ShadeGround on a north-up ENU grid: pixel (c, r) centre at
// (min_east + (c + 0.5) * gsd, max_north - (r + 0.5) * gsd). Parallel over rows, deterministic.
cv::Mat RasterizeGround(const World& world, double min_east_m, double max_north_m, double gsd_m,
                        int width, int height, const GroundStyle& style);

}  // namespace geoloc::sim
