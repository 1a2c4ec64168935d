// Landmark template import (db/importers/landmark_importer.h). The GCP checks mirror
// engine/localization/landmarks/gcp_fit (db and engine may not include each other).
#include "db/importers/landmark_importer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geo/raster_georeference.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"
#include "db/importers/gdal_raster.h"

namespace geoloc {
namespace {

absl::Status Invalid(const std::string& what, const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat(what, ": ", message));
}

absl::StatusOr<std::vector<GroundControlPoint>> ReadGcpCsv(const std::string& path) {
  CsvReadOptions read;
  read.comments = true;
  GEOLOC_ASSIGN_OR_RETURN(CsvTable table, CsvTable::Read(path, read));
  GEOLOC_RETURN_IF_ERROR(table.RequireColumns({"pixel_x", "pixel_y", "lat", "lon"}));
  std::vector<GroundControlPoint> gcps;
  for (size_t r = 0; r < table.num_rows(); ++r) {
    GroundControlPoint g;
    GEOLOC_ASSIGN_OR_RETURN(g.u_px, table.Double(r, "pixel_x"));
    GEOLOC_ASSIGN_OR_RETURN(g.v_px, table.Double(r, "pixel_y"));
    GEOLOC_ASSIGN_OR_RETURN(g.latitude_deg, table.Double(r, "lat"));
    GEOLOC_ASSIGN_OR_RETURN(g.longitude_deg, table.Double(r, "lon"));
    if (table.HasColumn("h") && !table.Cell(r, "h").empty()) {
      GEOLOC_ASSIGN_OR_RETURN(g.height_m, table.Double(r, "h"));
    }
    gcps.push_back(g);
  }
  return gcps;
}

absl::StatusOr<std::vector<GroundControlPoint>> ReadGcpGeoJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, false);
  if (doc.is_discarded() || !doc.is_object()) return Invalid(path, "not a JSON object");
  const nlohmann::json* features = doc.contains("features") ? &doc["features"] : nullptr;
  if (features == nullptr || !features->is_array()) {
    return Invalid(path, "no 'features' array (a GeoJSON FeatureCollection is expected)");
  }
  std::vector<GroundControlPoint> gcps;
  for (size_t i = 0; i < features->size(); ++i) {
    const nlohmann::json& f = (*features)[i];
    const std::string where = absl::StrCat("feature ", i);
    if (!f.is_object() || !f.contains("geometry") || !f["geometry"].is_object() ||
        f["geometry"].value("type", "") != "Point" || !f["geometry"].contains("coordinates") ||
        !f["geometry"]["coordinates"].is_array()) {
      return Invalid(path, where + ": not a Point feature");
    }
    const nlohmann::json& c = f["geometry"]["coordinates"];
    const nlohmann::json p = f.value("properties", nlohmann::json::object());
    if (c.size() < 2 || !c[0].is_number() || !c[1].is_number() || !p.is_object() ||
        !p.contains("pixel_x") || !p.contains("pixel_y") || !p["pixel_x"].is_number() ||
        !p["pixel_y"].is_number()) {
      return Invalid(path, where + ": needs numeric coordinates [lon, lat(, h)] and "
                               "properties pixel_x, pixel_y");
    }
    GroundControlPoint g;
    g.longitude_deg = c[0].get<double>();
    g.latitude_deg = c[1].get<double>();
    if (c.size() > 2 && c[2].is_number()) g.height_m = c[2].get<double>();
    g.u_px = p["pixel_x"].get<double>();
    g.v_px = p["pixel_y"].get<double>();
    gcps.push_back(g);
  }
  return gcps;
}

}  // namespace

absl::Status LandmarkImportOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(features.Validate());
  if (!(min_spread_ratio >= 0 && min_spread_ratio < 1)) {
    return absl::InvalidArgumentError("min_spread_ratio must be in [0, 1)");
  }
  if (!(max_condition_number > 1)) {
    return absl::InvalidArgumentError("max_condition_number must be > 1");
  }
  if (!(max_residual_px > 0)) return absl::InvalidArgumentError("max_residual_px must be > 0");
  if (height_m && !std::isfinite(*height_m)) return absl::InvalidArgumentError("height_m");
  if (max_side_px < 16) return absl::InvalidArgumentError("max_side_px must be >= 16");
  return absl::OkStatus();
}

absl::StatusOr<std::vector<GroundControlPoint>> ReadGcpFile(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  absl::StatusOr<std::vector<GroundControlPoint>> gcps =
      (ext == ".geojson" || ext == ".json") ? ReadGcpGeoJson(path) : ReadGcpCsv(path);
  if (!gcps.ok()) return gcps.status();
  for (size_t i = 0; i < gcps->size(); ++i) {
    const GroundControlPoint& g = (*gcps)[i];
    if (!(std::isfinite(g.u_px) && std::isfinite(g.v_px) && std::isfinite(g.height_m)) ||
        ValidateGeodetic({g.latitude_deg, g.longitude_deg, g.height_m}).code() !=
            absl::StatusCode::kOk) {
      return Invalid(path, absl::StrFormat("GCP %d: pixel or lat/lon/h out of range", i));
    }
  }
  return gcps;
}

absl::Status ValidateLandmarkGcps(const std::vector<GroundControlPoint>& gcps,
                                  const LocalFrame& frame, const LandmarkImportOptions& options,
                                  const std::string& what, LandmarkImportReport* report) {
  const size_t n = gcps.size();
  if (n < 3) {
    return Invalid(what, absl::StrFormat("%d GCPs; a landmark needs at least 3", n));
  }
  std::vector<Eigen::Vector2d> px(n), en(n);
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (size_t i = 0; i < n; ++i) {
    px[i] = {gcps[i].u_px, gcps[i].v_px};
    en[i] = frame.ToEnu({gcps[i].latitude_deg, gcps[i].longitude_deg, gcps[i].height_m}).head<2>();
    c += px[i];
  }
  c /= static_cast<double>(n);
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  double mean_d = 0;
  for (const auto& p : px) {
    scatter += (p - c) * (p - c).transpose();
    mean_d += (p - c).norm();
  }
  mean_d /= static_cast<double>(n);
  const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(scatter).eigenvalues();
  const double spread = ev(1) > 0 ? std::sqrt(std::max(0.0, ev(0)) / ev(1)) : 0;
  if (spread <= options.min_spread_ratio) {
    return Invalid(what, absl::StrFormat("GCPs are collinear (pixel spread ratio %.3g <= %.3g)",
                                         spread, options.min_spread_ratio));
  }
  // Normalised design: centroid 0, mean distance sqrt(2).
  const double s = mean_d > 0 ? std::sqrt(2.0) / mean_d : 1.0;
  Eigen::MatrixXd a(n, 3), b(n, 2);
  for (size_t i = 0; i < n; ++i) {
    a.row(i) << s * (px[i].x() - c.x()), s * (px[i].y() - c.y()), 1;
    b.row(i) << en[i].x(), en[i].y();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  const double cond = sv(2) > 0 ? sv(0) / sv(2) : 1e300;
  if (cond > options.max_condition_number) {
    return Invalid(what, absl::StrFormat("badly conditioned GCP fit (condition number %.3g > %.3g)",
                                         cond, options.max_condition_number));
  }
  const Eigen::MatrixXd x = svd.solve(b);  // 3 x 2: rows d/du', d/dv', offset
  const double gsd = std::sqrt(std::abs(x(0, 0) * x(1, 1) - x(1, 0) * x(0, 1))) * s;
  if (!(gsd > 0) || !std::isfinite(gsd)) {
    return Invalid(what, "GCPs map the template onto a degenerate ground area");
  }
  double worst = 0;
  for (size_t i = 0; i < n; ++i) {
    worst = std::max(worst, (a.row(i) * x - b.row(i)).norm());
  }
  if (worst > options.max_residual_px * gsd) {
    return Invalid(what, absl::StrFormat(
        "GCPs disagree with an affine fit: largest residual %.2f m = %.2f px > %.2f px",
        worst, worst / gsd, options.max_residual_px));
  }
  if (report != nullptr) {
    report->gcps = static_cast<int>(n);
    report->gsd_m = gsd;
    report->max_residual_m = worst;
    report->condition_number = cond;
  }
  return absl::OkStatus();
}

absl::StatusOr<LandmarkImportReport> ImportLandmark(Database* db, const LocalFrame& frame,
                                                    const cv::Mat& image, const cv::Mat& valid,
                                                    const std::vector<GroundControlPoint>& gcps,
                                                    const std::string& name,
                                                    const LandmarkImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  if (name.empty()) return absl::InvalidArgumentError("landmark name must not be empty");
  if (image.empty() || image.depth() != CV_8U) {
    return Invalid(name, "template image is empty or not 8-bit");
  }
  if (image.cols > options.max_side_px || image.rows > options.max_side_px) {
    return Invalid(name, absl::StrFormat("template %dx%d exceeds max_side_px %d", image.cols,
                                         image.rows, options.max_side_px));
  }
  LandmarkImportReport report;
  report.name = name;
  GEOLOC_RETURN_IF_ERROR(ValidateLandmarkGcps(gcps, frame, options, name, &report));
  // Footprint: the template's corners through the GCP affine.
  std::vector<Eigen::Vector2d> px, en;
  for (const GroundControlPoint& g : gcps) {
    px.emplace_back(g.u_px, g.v_px);
    en.push_back(frame.ToEnu({g.latitude_deg, g.longitude_deg, g.height_m}).head<2>());
  }
  Eigen::MatrixXd a(px.size(), 3), b(px.size(), 2);
  for (size_t i = 0; i < px.size(); ++i) {
    a.row(i) << px[i].x(), px[i].y(), 1;
    b.row(i) << en[i].x(), en[i].y();
  }
  const Eigen::MatrixXd x = a.colPivHouseholderQr().solve(b);
  LandmarkRecord record;
  record.name = name;
  record.gcps = gcps;
  bool first = true;
  for (double u : {-0.5, image.cols - 0.5}) {
    for (double v : {-0.5, image.rows - 0.5}) {
      const Eigen::Vector2d p = (Eigen::RowVector3d(u, v, 1) * x).transpose();
      EnuBox& f = record.footprint;
      f.min_east_m = first ? p.x() : std::min(f.min_east_m, p.x());
      f.max_east_m = first ? p.x() : std::max(f.max_east_m, p.x());
      f.min_north_m = first ? p.y() : std::min(f.min_north_m, p.y());
      f.max_north_m = first ? p.y() : std::max(f.max_north_m, p.y());
      first = false;
    }
  }
  report.footprint = record.footprint;
  cv::Mat gray, mask;
  std::vector<uchar> png;
  try {
    if (image.channels() == 1) {
      gray = image;
    } else {
      cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    }
    if (!valid.empty()) cv::erode(valid, mask, cv::Mat(), cv::Point(-1, -1), 4);
    if (!cv::imencode(".png", image, png)) return Invalid(name, "cannot encode the template");
  } catch (const cv::Exception& e) {
    return Invalid(name, e.what());
  }
  record.image_png.assign(png.begin(), png.end());
  FeatureOptions fo = options.features;
  fo.detector = FeatureDetector::kAkaze;
  GEOLOC_ASSIGN_OR_RETURN(Features features, ExtractFeatures(gray, fo, mask));
  // TODO(lead): Database has no batched InsertLandmark; the landmark and its features are two
  // transactions (a failed feature insert leaves a landmark without features).
  GEOLOC_ASSIGN_OR_RETURN(report.landmark_id, db->InsertLandmark(record));
  FeatureRecord fr;
  fr.kind = ReferenceKind::kLandmark;
  fr.reference_id = report.landmark_id;
  fr.detector = FeatureDetectorName(FeatureDetector::kAkaze);
  fr.params = fo.ToParams();
  fr.count = static_cast<int>(features.keypoints.size());
  fr.keypoints = EncodeKeypoints(features.keypoints);
  fr.descriptors = EncodeDescriptors(features.descriptors);
  fr.descriptor_bytes = features.descriptors.cols;
  GEOLOC_RETURN_IF_ERROR(db->InsertFeatures(fr));
  report.features = fr.count;
  return report;
}

absl::StatusOr<LandmarkImportReport> ImportLandmarkFiles(Database* db, const LocalFrame& frame,
                                                         const std::string& image_path,
                                                         const std::string& gcp_path,
                                                         const LandmarkImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  GEOLOC_ASSIGN_OR_RETURN(std::vector<GroundControlPoint> gcps, ReadGcpFile(gcp_path));
  cv::Mat image;
  try {
    image = cv::imread(image_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception&) {
    image.release();
  }
  if (image.empty()) return Invalid(image_path, "cannot read the template image");
  const std::string name = options.name.empty()
                               ? std::filesystem::path(image_path).filename().string()
                               : options.name;
  absl::Status gcp_check = ValidateLandmarkGcps(gcps, frame, options, gcp_path, nullptr);
  if (!gcp_check.ok()) return gcp_check;
  return ImportLandmark(db, frame, image, cv::Mat(), gcps, name, options);
}

absl::StatusOr<LandmarkImportReport> ImportLandmarkGeoTiff(Database* db, const LocalFrame& frame,
                                                           const std::string& path,
                                                           const LandmarkImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<RasterSource> raster,
                          OpenGdalRaster(path, options.crs_override));
  const RasterGrid& grid = raster->grid();
  if (grid.width_px > options.max_side_px || grid.height_px > options.max_side_px) {
    return Invalid(path, absl::StrFormat("crop %dx%d exceeds max_side_px %d", grid.width_px,
                                         grid.height_px, options.max_side_px));
  }
  GEOLOC_ASSIGN_OR_RETURN(RasterToEnu to_enu, RasterToEnu::Create(grid, frame, 16));
  cv::Mat bgr, valid;
  GEOLOC_RETURN_IF_ERROR(raster->ReadImage(cv::Rect(0, 0, grid.width_px, grid.height_px), &bgr,
                                           &valid));
  const double h = options.height_m.value_or(frame.origin().height_m);
  const double w1 = grid.width_px - 1.0, h1 = grid.height_px - 1.0;
  std::vector<GroundControlPoint> gcps;
  for (const auto& [u, v] : std::vector<std::pair<double, double>>{
           {0, 0}, {w1, 0}, {w1, h1}, {0, h1}, {w1 / 2, h1 / 2}}) {
    // OpenCV pixel centre (u, v) is GDAL's continuous (u + 0.5, v + 0.5).
    const Eigen::Vector2d en = to_enu.EnuAt(u + 0.5, v + 0.5);
    const double up = to_enu.CurvatureUpAt(u + 0.5, v + 0.5) + (h - frame.origin().height_m);
    const GeodeticPoint p = frame.ToGeodetic({en.x(), en.y(), up});
    gcps.push_back({u, v, p.latitude_deg, p.longitude_deg, p.height_m});
  }
  const std::string name =
      options.name.empty() ? std::filesystem::path(path).filename().string() : options.name;
  absl::Status gcp_check = ValidateLandmarkGcps(gcps, frame, options, path, nullptr);
  if (!gcp_check.ok()) return gcp_check;
  return ImportLandmark(db, frame, bgr, valid, gcps, name, options);
}

}  // namespace geoloc
