// Street-view import (db/importers/streetview_importer.h).
#include "db/importers/streetview_importer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/geo/attitude.h"
#include "common/util/csv.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

namespace fs = std::filesystem;

// The first of `names` the table has, or "".
std::string Column(const CsvTable& t, std::initializer_list<const char*> names) {
  for (const char* n : names) {
    if (t.HasColumn(n)) return n;
  }
  return "";
}

absl::StatusOr<std::string> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool IsJpeg(const std::string& bytes) {
  return bytes.size() > 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
         static_cast<unsigned char>(bytes[1]) == 0xD8;
}

}  // namespace

absl::Status StreetViewImportOptions::Validate() const {
  GEOLOC_RETURN_IF_ERROR(features.Validate());
  if (features.detector != FeatureDetector::kSift) {
    return absl::InvalidArgumentError("street views store SIFT features (the engine's detector)");
  }
  if (!(view_range_m > 0) || !(default_hfov_deg > 1 && default_hfov_deg < 179) ||
      max_side_px < 16) {
    return absl::InvalidArgumentError(
        "street-view import needs view_range_m > 0, default_hfov_deg in (1, 179), "
        "max_side_px >= 16");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<StreetViewInput>> ReadStreetViewCsv(const std::string& path) {
  CsvReadOptions read;
  read.comments = true;
  GEOLOC_ASSIGN_OR_RETURN(CsvTable table, CsvTable::Read(path, read));
  const std::string image_col = Column(table, {"image", "name"});
  const std::string lat_col = Column(table, {"latitude_deg", "lat"});
  const std::string lon_col = Column(table, {"longitude_deg", "lon"});
  const std::string h_col = Column(table, {"height_m", "h"});
  if (image_col.empty() || lat_col.empty() || lon_col.empty() || h_col.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": a street-view CSV needs columns image (or name), latitude_deg (or lat), "
              "longitude_deg (or lon), height_m (or h)"));
  }
  const bool quaternion = table.HasColumn("qw");
  if (quaternion) {
    GEOLOC_RETURN_IF_ERROR(table.RequireColumns({"qw", "qx", "qy", "qz"}));
  } else if (!table.HasColumn("heading_deg")) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": a street-view CSV needs the orientation: qw,qx,qy,qz (enu_from_cam) or "
              "heading_deg [pitch_deg roll_deg]"));
  }
  const fs::path dir = fs::path(path).parent_path();
  std::vector<StreetViewInput> out;
  for (size_t r = 0; r < table.num_rows(); ++r) {
    StreetViewInput in;
    const std::string image = table.Cell(r, image_col);
    if (image.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(r), ": empty ", image_col));
    }
    fs::path p = fs::path(image).is_absolute() ? fs::path(image) : dir / image;
    if (!fs::exists(p) && image_col == "name" && fs::exists(dir / "streetview" / image)) {
      p = dir / "streetview" / image;
    }
    if (!fs::exists(p)) {
      return absl::NotFoundError(absl::StrCat(table.Where(r), ": image ", p.string(),
                                              " does not exist"));
    }
    in.image_path = p.string();
    in.file_name = fs::path(image).filename().string();
    GEOLOC_ASSIGN_OR_RETURN(in.position.latitude_deg, table.Double(r, lat_col));
    GEOLOC_ASSIGN_OR_RETURN(in.position.longitude_deg, table.Double(r, lon_col));
    GEOLOC_ASSIGN_OR_RETURN(in.position.height_m, table.Double(r, h_col));
    if (!(std::abs(in.position.latitude_deg) <= 90) ||
        !(std::abs(in.position.longitude_deg) <= 180) || !std::isfinite(in.position.height_m)) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(r), ": position out of range"));
    }
    if (quaternion) {
      double q[4];
      const char* names[4] = {"qw", "qx", "qy", "qz"};
      for (int i = 0; i < 4; ++i) {
        GEOLOC_ASSIGN_OR_RETURN(q[i], table.Double(r, names[i]));
      }
      const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
      if (!(std::abs(n - 1) < 1e-3)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s: quaternion norm %g is not 1", table.Where(r), n));
      }
      in.enu_from_cam = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
    } else {
      GEOLOC_ASSIGN_OR_RETURN(const double heading, table.Double(r, "heading_deg"));
      GEOLOC_ASSIGN_OR_RETURN(std::optional<double> pitch, table.OptionalDouble(r, "pitch_deg"));
      GEOLOC_ASSIGN_OR_RETURN(std::optional<double> roll, table.OptionalDouble(r, "roll_deg"));
      if (!(std::abs(pitch.value_or(0)) <= 90) || !(std::abs(roll.value_or(0)) <= 180)) {
        return absl::InvalidArgumentError(
            absl::StrCat(table.Where(r), ": pitch_deg / roll_deg out of range"));
      }
      in.enu_from_cam =
          Eigen::Quaterniond(EnuFromGimbalCam(roll.value_or(0), pitch.value_or(0), heading));
    }
    const char* k[4] = {"fx", "fy", "cx", "cy"};
    std::optional<double>* dst[4] = {&in.fx_px, &in.fy_px, &in.cx_px, &in.cy_px};
    for (int i = 0; i < 4; ++i) {
      if (!table.HasColumn(k[i])) continue;
      GEOLOC_ASSIGN_OR_RETURN(std::optional<double> v, table.OptionalDouble(r, k[i]));
      *dst[i] = v;
    }
    if (in.fx_px && !(*in.fx_px > 0)) {
      return absl::InvalidArgumentError(absl::StrCat(table.Where(r), ": fx must be > 0"));
    }
    out.push_back(std::move(in));
  }
  if (out.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": no street views"));
  return out;
}

EnuBox StreetViewFootprint(const Eigen::Vector3d& camera_in_enu,
                           const Eigen::Quaterniond& enu_from_cam, double hfov_deg,
                           double range_m) {
  Eigen::Vector3d forward = enu_from_cam * Eigen::Vector3d::UnitZ();
  Eigen::Vector2d f(forward.x(), forward.y());
  if (f.norm() < 1e-6) {  // looking straight up / down: a disc
    f = Eigen::Vector2d(1, 0);
    hfov_deg = 360;
  }
  f.normalize();
  const double half = std::min(180.0, hfov_deg / 2) * M_PI / 180.0;
  EnuBox b{camera_in_enu.x(), camera_in_enu.y(), camera_in_enu.x(), camera_in_enu.y()};
  auto add = [&](const Eigen::Vector2d& p) {
    b.min_east_m = std::min(b.min_east_m, p.x());
    b.max_east_m = std::max(b.max_east_m, p.x());
    b.min_north_m = std::min(b.min_north_m, p.y());
    b.max_north_m = std::max(b.max_north_m, p.y());
  };
  for (int i = -8; i <= 8; ++i) {
    const double a = half * i / 8.0;
    const Eigen::Vector2d d(std::cos(a) * f.x() - std::sin(a) * f.y(),
                            std::sin(a) * f.x() + std::cos(a) * f.y());
    add(camera_in_enu.head<2>() + range_m * d);
  }
  return b;
}

absl::StatusOr<StreetViewImportReport> ImportStreetViews(
    Database* db, const LocalFrame& frame, const std::vector<StreetViewInput>& inputs,
    const std::string& source, const StreetViewImportOptions& options) {
  GEOLOC_RETURN_IF_ERROR(options.Validate());
  if (source.empty()) return absl::InvalidArgumentError("street-view source name is empty");
  if (source.find('/') != std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("street-view source '", source,
                                                   "' must not contain '/'"));
  }
  StreetViewImportReport report;
  report.source = source;
  // Decode and extract outside the transaction; then write everything in one.
  std::vector<StreetViewRecord> records;
  std::vector<FeatureRecord> features;
  for (const StreetViewInput& in : inputs) {
    GEOLOC_ASSIGN_OR_RETURN(std::string bytes, ReadBytes(in.image_path));
    cv::Mat grey = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, bytes.data()),
                                cv::IMREAD_GRAYSCALE);
    if (grey.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(in.image_path, ": not a decodable image"));
    }
    if (grey.cols > options.max_side_px || grey.rows > options.max_side_px) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: %dx%d exceeds max_side_px %d", in.image_path, grey.cols, grey.rows,
          options.max_side_px));
    }
    if (!IsJpeg(bytes)) {
      std::vector<uchar> jpeg;
      cv::Mat colour = cv::imdecode(
          cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, bytes.data()), cv::IMREAD_COLOR);
      if (!cv::imencode(".jpg", colour, jpeg, {cv::IMWRITE_JPEG_QUALITY, 92})) {
        return absl::InternalError(absl::StrCat(in.image_path, ": cannot encode JPEG"));
      }
      bytes.assign(jpeg.begin(), jpeg.end());
    }
    StreetViewRecord r;
    r.name = absl::StrCat(source, "/", in.file_name);
    r.latitude_deg = in.position.latitude_deg;
    r.longitude_deg = in.position.longitude_deg;
    r.height_m = in.position.height_m;
    const Eigen::Quaterniond q = in.enu_from_cam.normalized();
    r.enu_from_cam_q[0] = q.w();
    r.enu_from_cam_q[1] = q.x();
    r.enu_from_cam_q[2] = q.y();
    r.enu_from_cam_q[3] = q.z();
    r.width_px = grey.cols;
    r.height_px = grey.rows;
    const double default_f =
        0.5 * grey.cols / std::tan(0.5 * options.default_hfov_deg * M_PI / 180.0);
    r.fx_px = in.fx_px.value_or(default_f);
    r.fy_px = in.fy_px.value_or(r.fx_px);
    r.cx_px = in.cx_px.value_or(0.5 * grey.cols - 0.5);
    r.cy_px = in.cy_px.value_or(0.5 * grey.rows - 0.5);
    const double hfov = 2 * std::atan(0.5 * grey.cols / r.fx_px) * 180.0 / M_PI;
    r.footprint = StreetViewFootprint(frame.ToEnu(in.position), q, hfov, options.view_range_m);
    r.image_jpeg = std::move(bytes);
    GEOLOC_ASSIGN_OR_RETURN(Features f, ExtractFeatures(grey, options.features));
    FeatureRecord fr;
    fr.kind = ReferenceKind::kStreetView;
    fr.detector = FeatureDetectorName(FeatureDetector::kSift);
    fr.params = options.features.ToParams();
    fr.count = static_cast<int>(f.keypoints.size());
    fr.keypoints = EncodeKeypoints(f.keypoints);
    fr.descriptors = EncodeDescriptors(f.descriptors);
    fr.descriptor_bytes = f.descriptors.empty() ? 128 : f.descriptors.cols;
    report.features += fr.count;
    const EnuBox& b = r.footprint;
    EnuBox& c = report.coverage;
    if (records.empty()) {
      c = b;
    } else {
      c.min_east_m = std::min(c.min_east_m, b.min_east_m);
      c.max_east_m = std::max(c.max_east_m, b.max_east_m);
      c.min_north_m = std::min(c.min_north_m, b.min_north_m);
      c.max_north_m = std::max(c.max_north_m, b.max_north_m);
    }
    records.push_back(std::move(r));
    features.push_back(std::move(fr));
  }
  GEOLOC_ASSIGN_OR_RETURN(std::unique_ptr<ReferenceBatch> batch, db->BeginReferenceBatch());
  GEOLOC_ASSIGN_OR_RETURN(report.replaced,
                          batch->DeleteStreetViewsByPrefix(absl::StrCat(source, "/")));
  for (size_t i = 0; i < records.size(); ++i) {
    absl::StatusOr<int64_t> id = batch->InsertStreetView(records[i]);
    if (!id.ok()) {
      return absl::Status(id.status().code(),
                          absl::StrCat(records[i].name, ": ", id.status().message()));
    }
    features[i].reference_id = *id;
    GEOLOC_RETURN_IF_ERROR(batch->InsertFeatures(features[i]));
  }
  GEOLOC_RETURN_IF_ERROR(batch->Commit());
  report.imported = static_cast<int>(records.size());
  return report;
}

absl::StatusOr<StreetViewImportReport> ImportStreetViewCsv(
    Database* db, const LocalFrame& frame, const std::string& csv_path,
    const StreetViewImportOptions& options) {
  GEOLOC_ASSIGN_OR_RETURN(std::vector<StreetViewInput> inputs, ReadStreetViewCsv(csv_path));
  const std::string source =
      options.source.empty() ? fs::path(csv_path).stem().string() : options.source;
  return ImportStreetViews(db, frame, inputs, source, options);
}

}  // namespace geoloc
