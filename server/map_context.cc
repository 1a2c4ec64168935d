// MapContext loading and box conversions.
#include "server/map_context.h"

#include <algorithm>
#include <limits>

#include "common/util/status_macros.h"
#include "engine/localization/landmarks/landmark_engine.h"
#include "engine/localization/markers/marker_engine.h"
#include "engine/localization/ortho_engine.h"

namespace geoloc {

absl::StatusOr<std::unique_ptr<MapContext>> LoadMapContext(Database* db) {
  auto map = std::make_unique<MapContext>();
  map->db = db;
  GEOLOC_ASSIGN_OR_RETURN(map->meta, db->GetMapMeta());
  map->frame = LocalFrame({map->meta.origin_latitude_deg, map->meta.origin_longitude_deg,
                           map->meta.origin_height_m});
  return map;
}

absl::Status EnableOrthoEngine(MapContext* map, const OrthoRegistrarOptions& options) {
  GEOLOC_ASSIGN_OR_RETURN(map->ortho, OrthoRegistrar::Create(map->db, map->frame, options));
  map->engines.push_back(std::make_unique<OrthoEngine>(map->ortho.get(), map->db));
  return absl::OkStatus();
}

absl::Status EnableLandmarkEngine(MapContext* map, const LandmarkEngineOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  map->engines.push_back(std::make_unique<LandmarkEngine>(map->db, options));
  return absl::OkStatus();
}

absl::Status EnableMarkerEngine(MapContext* map, const MarkerEngineOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  map->engines.push_back(std::make_unique<MarkerEngine>(map->db, options));
  return absl::OkStatus();
}

absl::Status EnableStreetViewEngine(MapContext* map, const StreetViewEngineOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  GEOLOC_ASSIGN_OR_RETURN(ReferenceCounts counts, map->db->CountReferences());
  if (counts.street_views == 0) return absl::OkStatus();
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<StreetViewEngine> engine,
                          StreetViewEngine::Create(map->db, options));
  map->engines.push_back(std::move(engine));
  return absl::OkStatus();
}

absl::StatusOr<v1::MapInfo> BuildMapInfo(const MapContext& map) {
  v1::MapInfo info;
  info.set_map_id(map.meta.map_id);
  info.mutable_enu_origin()->set_latitude_deg(map.meta.origin_latitude_deg);
  info.mutable_enu_origin()->set_longitude_deg(map.meta.origin_longitude_deg);
  info.mutable_enu_origin()->set_height_m(map.meta.origin_height_m);
  info.set_crs(map.meta.crs);
  info.set_schema_version(map.meta.schema_version);
  GEOLOC_ASSIGN_OR_RETURN(ReferenceCounts counts, map.db->CountReferences());
  info.set_ortho_tiles(counts.ortho_tiles);
  info.set_street_views(counts.street_views);
  info.set_landmarks(counts.landmarks);
  info.set_markers(counts.markers);
  GEOLOC_ASSIGN_OR_RETURN(auto coverage, map.db->CoveragePerKind());
  for (const ReferenceFootprint& f : coverage) {
    *info.add_coverage() = EnuBoxToGeo(map, f.footprint);
  }
  return info;
}

EnuBox GeoBoxToEnu(const MapContext& map, const v1::GeoBox& box) {
  EnuBox out{std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
             std::numeric_limits<double>::lowest(), std::numeric_limits<double>::lowest()};
  const double lats[3] = {box.min_latitude_deg(),
                          0.5 * (box.min_latitude_deg() + box.max_latitude_deg()),
                          box.max_latitude_deg()};
  const double lons[3] = {box.min_longitude_deg(),
                          0.5 * (box.min_longitude_deg() + box.max_longitude_deg()),
                          box.max_longitude_deg()};
  for (double lat : lats) {
    for (double lon : lons) {
      const Eigen::Vector3d enu = map.frame.ToEnu({lat, lon, map.meta.origin_height_m});
      out.min_east_m = std::min(out.min_east_m, enu.x());
      out.max_east_m = std::max(out.max_east_m, enu.x());
      out.min_north_m = std::min(out.min_north_m, enu.y());
      out.max_north_m = std::max(out.max_north_m, enu.y());
    }
  }
  return out;
}

v1::GeoBox EnuBoxToGeo(const MapContext& map, const EnuBox& box) {
  double min_lat = 90, min_lon = 180, max_lat = -90, max_lon = -180;
  const double es[3] = {box.min_east_m, 0.5 * (box.min_east_m + box.max_east_m), box.max_east_m};
  const double ns[3] = {box.min_north_m, 0.5 * (box.min_north_m + box.max_north_m),
                        box.max_north_m};
  for (double e : es) {
    for (double n : ns) {
      const GeodeticPoint g = map.frame.ToGeodetic({e, n, 0});
      min_lat = std::min(min_lat, g.latitude_deg);
      max_lat = std::max(max_lat, g.latitude_deg);
      min_lon = std::min(min_lon, g.longitude_deg);
      max_lon = std::max(max_lon, g.longitude_deg);
    }
  }
  v1::GeoBox out;
  out.set_min_latitude_deg(min_lat);
  out.set_min_longitude_deg(min_lon);
  out.set_max_latitude_deg(max_lat);
  out.set_max_longitude_deg(max_lon);
  return out;
}

}  // namespace geoloc
