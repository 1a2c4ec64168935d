// What every service handler shares about the loaded map: the store, its metadata and the local
// ENU working frame. Also the conversions between wire boxes (WGS84) and store boxes (ENU).
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/localization/ortho_registrar.h"
#include "db/database.h"
#include "geoloc/v1/localization.pb.h"

namespace geoloc {

struct MapContext {
  Database* db = nullptr;  // not owned
  MapMeta meta;
  LocalFrame frame{GeodeticPoint{}};
  // Engines shared by every session (thread-safe); null when disabled.
  std::unique_ptr<OrthoRegistrar> ortho;
};

// Reads the map's metadata; FAILED_PRECONDITION for an uninitialised map file.
absl::StatusOr<std::unique_ptr<MapContext>> LoadMapContext(Database* db);

// Fresh MapInfo: metadata, counts per kind and coverage boxes (queried from the store).
absl::StatusOr<v1::MapInfo> BuildMapInfo(const MapContext& map);

// Bounding box in the map's ENU frame of a WGS84 box (its four corners and edge midpoints).
EnuBox GeoBoxToEnu(const MapContext& map, const v1::GeoBox& box);
// Bounding WGS84 box of an ENU box.
v1::GeoBox EnuBoxToGeo(const MapContext& map, const EnuBox& box);

}  // namespace geoloc
