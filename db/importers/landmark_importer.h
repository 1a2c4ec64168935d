// Importer of landmark templates into the map store (geoloc-map import-landmarks, seed 003): a
// template image with a GCP file (CSV pixel_x,pixel_y,lat,lon[,h] or GeoJSON points with
// pixel_x / pixel_y properties), or a georeferenced GeoTIFF crop whose GCPs come from its
// geotransform (4 corners + centre). GCPs are validated (at least 3, not collinear, a well
// conditioned affine fit with small residuals); the template goes in as PNG with its ENU
// footprint and AKAZE features.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/feature_extractor.h"
#include "db/database.h"

namespace geoloc {

struct LandmarkImportOptions {
  FeatureOptions features;             // detector forced to AKAZE; max_features per template
  std::string name;                    // default: the image file name
  double min_spread_ratio = 0.05;      // minor / major principal spread of the GCP pixels
  double max_condition_number = 1e4;   // of the normalised affine design matrix
  double max_residual_px = 3.0;        // largest GCP residual of the affine fit, in template
                                       // pixels (metres / the fit's GSD)
  std::optional<double> height_m;      // GeoTIFF GCP height (WGS84 ellipsoidal); default the
                                       // map origin's
  std::string crs_override;            // GeoTIFF without a CRS
  int max_side_px = 4096;              // larger templates are refused

  LandmarkImportOptions() {
    features.detector = FeatureDetector::kAkaze;
    features.max_features = 1000;
    features.akaze_threshold = 0.0001;  // as the recognizer: aerial texture is low-contrast
  }
  absl::Status Validate() const;
};

struct LandmarkImportReport {
  int64_t landmark_id = 0;
  std::string name;
  int gcps = 0;
  int features = 0;
  double gsd_m = 0;               // metres per template pixel of the GCP fit
  double max_residual_m = 0;      // of the GCP affine fit
  double condition_number = 0;
  EnuBox footprint;
};

// GCPs of a CSV (header with pixel_x, pixel_y, lat, lon and optional h; '#' comments) or
// GeoJSON (.geojson / .json: FeatureCollection of Points [lon, lat(, h)] with properties
// pixel_x, pixel_y) file. INVALID_ARGUMENT naming the file and line / feature on bad content.
absl::StatusOr<std::vector<GroundControlPoint>> ReadGcpFile(const std::string& path);

// Checks GCPs against the options (count, spread, conditioning, residual) through `frame`;
// INVALID_ARGUMENT "<what>: ..." naming the failed check. Fills gsd / residual / condition.
absl::Status ValidateLandmarkGcps(const std::vector<GroundControlPoint>& gcps,
                                  const LocalFrame& frame, const LandmarkImportOptions& options,
                                  const std::string& what, LandmarkImportReport* report);

// Imports a decoded template (BGR or grey) with its GCPs; `valid` (CV_8U, optional) masks
// pixels without data (no features there).
absl::StatusOr<LandmarkImportReport> ImportLandmark(Database* db, const LocalFrame& frame,
                                                    const cv::Mat& image, const cv::Mat& valid,
                                                    const std::vector<GroundControlPoint>& gcps,
                                                    const std::string& name,
                                                    const LandmarkImportOptions& options);

// Template image file + GCP file.
absl::StatusOr<LandmarkImportReport> ImportLandmarkFiles(Database* db, const LocalFrame& frame,
                                                         const std::string& image_path,
                                                         const std::string& gcp_path,
                                                         const LandmarkImportOptions& options);

// Georeferenced GeoTIFF crop: GCPs at the 4 corner pixel centres and the centre pixel.
absl::StatusOr<LandmarkImportReport> ImportLandmarkGeoTiff(Database* db, const LocalFrame& frame,
                                                           const std::string& path,
                                                           const LandmarkImportOptions& options);

}  // namespace geoloc
