// The engines' read-only view of the map: reference records (ortho tiles, street views,
// landmarks, markers, their features, DEM tiles) and the ReferenceStore interface that looks
// them up by footprint. Engines depend on this interface only; db::SqliteDatabase implements
// it (db/database.h), so engines never link SQLite and the store never links an engine.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

// Kinds of reference data; values match geoloc.v1.ReferenceKind.
enum class ReferenceKind : int {
  kUnspecified = 0,
  kOrthoTile = 1,
  kStreetView = 2,
  kLandmark = 3,
  kMarker = 4,
};

// Axis-aligned box in the map's local ENU frame, metres.
struct EnuBox {
  double min_east_m = 0, min_north_m = 0, max_east_m = 0, max_north_m = 0;
};

// Map-wide metadata (table map_meta). The ENU origin anchors every footprint.
struct MapMeta {
  std::string map_id;             // random id chosen at init
  double origin_latitude_deg = 0;
  double origin_longitude_deg = 0;
  double origin_height_m = 0;     // WGS84 ellipsoidal
  std::string crs;                // default CRS of stored rasters, e.g. "EPSG:32632"
  int schema_version = 0;
  std::string created_utc;        // ISO 8601
};


// One row of the footprint index, joined with its reference's name.
struct ReferenceFootprint {
  int64_t id = 0;                 // id in the kind's own table
  ReferenceKind kind = ReferenceKind::kUnspecified;
  std::string name;
  EnuBox footprint;
};

// Georectified raster tile. geotransform is GDAL's 6 coefficients in `crs` units.
struct OrthoTileRecord {
  int64_t id = 0;                 // set by the store on insert
  std::string name;               // source file + tile index; unique
  std::string crs;                // e.g. "EPSG:32632" or WKT
  double geotransform[6] = {0, 1, 0, 0, 0, -1};
  int width_px = 0, height_px = 0;
  std::string image_png;          // encoded tile image (PNG or JPEG bytes)
  EnuBox footprint;
};

// Geotagged street-level image (camera pose WGS84, ellipsoidal height).
struct StreetViewRecord {
  int64_t id = 0;
  std::string name;
  double latitude_deg = 0, longitude_deg = 0, height_m = 0;
  double enu_from_cam_q[4] = {1, 0, 0, 0};  // w, x, y, z
  double fx_px = 0, fy_px = 0, cx_px = 0, cy_px = 0;
  int width_px = 0, height_px = 0;
  std::string image_jpeg;
  EnuBox footprint;
};

// A ground control point of a landmark: pixel in the template -> WGS84 ellipsoidal.
struct GroundControlPoint {
  double u_px = 0, v_px = 0;
  double latitude_deg = 0, longitude_deg = 0, height_m = 0;
};

struct LandmarkRecord {
  int64_t id = 0;
  std::string name;
  std::string image_png;
  std::vector<GroundControlPoint> gcps;
  EnuBox footprint;
};

// Surveyed fiducial marker; pose of the marker frame (x right, y up in the marker plane,
// z out of it) in ENU at the marker centre.
struct MarkerRecord {
  int64_t id = 0;
  std::string dictionary;         // e.g. "DICT_4X4_50"
  int marker_id = 0;
  double size_m = 0;              // black-border side length
  double latitude_deg = 0, longitude_deg = 0, height_m = 0;
  double enu_from_marker_q[4] = {1, 0, 0, 0};
  EnuBox footprint;
};

// Precomputed features of one reference image.
struct FeatureRecord {
  ReferenceKind kind = ReferenceKind::kUnspecified;
  int64_t reference_id = 0;
  std::string detector;           // e.g. "SIFT"
  std::string params;             // detector parameters, free text / JSON
  int count = 0;
  std::string keypoints;          // blob: count * (x, y, size, angle) float32
  std::string descriptors;        // blob: count * descriptor bytes
  int descriptor_bytes = 0;       // bytes per descriptor
};

// Terrain heights of one DEM tile (schema version 2). Not a reference kind: DEM tiles have
// their own table and bounds, outside the footprint R*Tree.
struct DemTileRecord {
  int64_t id = 0;                 // set by the store on insert
  std::string name;               // source file + tile index; unique
  std::string crs;                // e.g. "EPSG:32632" or WKT
  double geotransform[6] = {0, 1, 0, 0, 0, -1};  // GDAL's, pixel-corner convention, crs units
  int width_px = 0, height_px = 0;
  std::string heights;            // width * height float32 little endian, row-major; WGS84
                                  // ellipsoidal metres, NaN = no data
  EnuBox footprint;               // bounding box in the map's ENU frame
};

// Read-only lookups the engines need. Implementations are thread-safe: every method may be
// called from any thread.
class ReferenceStore {
 public:
  virtual ~ReferenceStore() = default;

  // Map metadata; FAILED_PRECONDITION when the file was never initialised.
  virtual absl::StatusOr<MapMeta> GetMapMeta() = 0;
  // References whose footprint intersects `box` (R*Tree), kind kUnspecified = all kinds;
  // at most `limit` rows, ordered by (kind, id).
  virtual absl::StatusOr<std::vector<ReferenceFootprint>> QueryFootprints(
      const EnuBox& box, ReferenceKind kind, size_t limit) = 0;
  virtual absl::StatusOr<OrthoTileRecord> GetOrthoTile(int64_t id) = 0;
  virtual absl::StatusOr<StreetViewRecord> GetStreetView(int64_t id) = 0;
  virtual absl::StatusOr<LandmarkRecord> GetLandmark(int64_t id) = 0;
  virtual absl::StatusOr<MarkerRecord> GetMarker(int64_t id) = 0;
  // NOT_FOUND when no features with that detector are stored for the reference.
  virtual absl::StatusOr<FeatureRecord> GetFeatures(ReferenceKind kind, int64_t reference_id,
                                                    const std::string& detector) = 0;
  // DEM tiles whose ENU bounds intersect `box` (closed), ordered by id, at most `limit`.
  virtual absl::StatusOr<std::vector<DemTileRecord>> QueryDemTiles(const EnuBox& box,
                                                                   size_t limit) = 0;
};

}  // namespace geoloc
