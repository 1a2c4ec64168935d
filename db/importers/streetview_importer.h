// Importer of geotagged street-level reference images into the map store (geoloc-map
// import-streetview, seed 000, issue 11). Inputs:
//  - a CSV with one image per row: the image (column `image`, a path relative to the CSV, or
//    `name`, looked up next to the CSV and in its streetview/ folder: the simulator's
//    streetview.csv), the WGS84 camera position (latitude_deg/lat, longitude_deg/lon,
//    height_m/h, ellipsoidal), its orientation either as qw,qx,qy,qz (enu_from_cam, OpenCV
//    camera axes) or heading_deg [pitch_deg roll_deg] of the optical axis (gimbal angles,
//    common/geo/attitude.h), and optionally the intrinsics fx,fy,cx,cy (pixels; default from
//    the options' horizontal field of view);
//  - the simulator's street views (its streetview.csv, as above).
// Each image is stored as JPEG with its pose, intrinsics, an R*Tree footprint (the ground the
// view can see up to view_range_m inside its horizontal field of view) and precomputed SIFT
// features, so the server never recomputes them. One input file = one transaction; names are
// "<source>/<image file>" and a re-import of a source replaces its views (idempotent).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/feature_extractor.h"
#include "db/database.h"

namespace geoloc {

struct StreetViewImportOptions {
  FeatureOptions features;        // SIFT (the street-view engine's detector)
  double view_range_m = 60;       // footprint depth along the view
  double default_hfov_deg = 60;   // intrinsics when the CSV has none
  int max_side_px = 4096;         // larger images are refused
  std::string source;             // name prefix; default: the CSV file's stem

  StreetViewImportOptions() { features.max_features = 3000; }
  absl::Status Validate() const;
};

// One street view to import (a CSV row).
struct StreetViewInput {
  std::string image_path;
  std::string file_name;  // the name's part after "<source>/"
  GeodeticPoint position;
  Eigen::Quaterniond enu_from_cam = Eigen::Quaterniond::Identity();
  std::optional<double> fx_px, fy_px, cx_px, cy_px;
};

struct StreetViewImportReport {
  std::string source;
  int imported = 0;
  int replaced = 0;       // views of the same source deleted first
  int features = 0;       // total stored
  EnuBox coverage;        // union of the footprints
};

// Rows of a street-view CSV; INVALID_ARGUMENT naming file and line on bad content, NOT_FOUND
// for an image that does not exist.
absl::StatusOr<std::vector<StreetViewInput>> ReadStreetViewCsv(const std::string& path);

// Footprint of a view (camera centre plus the wedge of its horizontal field of view up to
// `range_m`), in `frame`'s ENU.
EnuBox StreetViewFootprint(const Eigen::Vector3d& camera_in_enu,
                           const Eigen::Quaterniond& enu_from_cam, double hfov_deg,
                           double range_m);

// Imports `inputs` under `source` in one transaction (all or nothing).
absl::StatusOr<StreetViewImportReport> ImportStreetViews(Database* db, const LocalFrame& frame,
                                                         const std::vector<StreetViewInput>& inputs,
                                                         const std::string& source,
                                                         const StreetViewImportOptions& options);

// ReadStreetViewCsv + ImportStreetViews (source: options.source or the CSV's stem).
absl::StatusOr<StreetViewImportReport> ImportStreetViewCsv(Database* db, const LocalFrame& frame,
                                                           const std::string& csv_path,
                                                           const StreetViewImportOptions& options);

}  // namespace geoloc
