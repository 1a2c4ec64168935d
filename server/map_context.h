// What every service handler shares about the loaded map: the store, its metadata and the local
// ENU working frame. Also the conversions between wire boxes (WGS84) and store boxes (ENU).
#pragma once

#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "engine/core/engine.h"
#include "engine/localization/landmarks/landmark_engine.h"
#include "engine/localization/markers/marker_engine.h"
#include "engine/localization/streetview/streetview_engine.h"
#include "engine/localization/ortho_registrar.h"
#include "db/database.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

struct MapContext {
  Database* db = nullptr;  // not owned
  MapMeta meta;
  LocalFrame frame{GeodeticPoint{}};
  // The ortho registrar behind the ortho engine (thread-safe); null when disabled.
  std::unique_ptr<OrthoRegistrar> ortho;
  // Localization engines shared by every session and LocalizeFrame (thread-safe), in the order
  // they run; a keyframe runs those with data near its priors.
  std::vector<std::unique_ptr<engine::Engine>> engines;
};

// Reads the map's metadata; FAILED_PRECONDITION for an uninitialised map file.
absl::StatusOr<std::unique_ptr<MapContext>> LoadMapContext(Database* db);

// Creates the ortho registrar over the map's store and appends its engine to `map->engines`.
// INVALID_ARGUMENT when the options do not validate.
absl::Status EnableOrthoEngine(MapContext* map, const OrthoRegistrarOptions& options);

// Appends the landmark engine (seed 003) over the map's store; it runs only where the map holds
// landmarks (HasDataNear). INVALID_ARGUMENT when the options do not validate.
absl::Status EnableLandmarkEngine(MapContext* map, const LandmarkEngineOptions& options);

// Appends the surveyed-marker engine (seed 002's known markers) over the map's store; it runs
// only where the map holds markers. INVALID_ARGUMENT when the options do not validate.
absl::Status EnableMarkerEngine(MapContext* map, const MarkerEngineOptions& options);

// Appends the street-view engine (seed 000) when the map holds street views (loads their
// stored features and builds the FLANN index; nothing when there are none). INVALID_ARGUMENT
// for bad options, FAILED_PRECONDITION for street views without stored SIFT features.
absl::Status EnableStreetViewEngine(MapContext* map, const StreetViewEngineOptions& options);

// Fresh MapInfo: metadata, counts per kind and coverage boxes (queried from the store).
absl::StatusOr<v1::MapInfo> BuildMapInfo(const MapContext& map);

// Bounding box in the map's ENU frame of a WGS84 box (its four corners and edge midpoints).
EnuBox GeoBoxToEnu(const MapContext& map, const v1::GeoBox& box);
// Bounding WGS84 box of an ENU box.
v1::GeoBox EnuBoxToGeo(const MapContext& map, const EnuBox& box);

}  // namespace geoloc
