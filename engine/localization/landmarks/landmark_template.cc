// Landmark templates from map records (engine/localization/landmarks/landmark_template.h).
#include "engine/localization/landmarks/landmark_template.h"

#include <cmath>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace geoloc {

absl::StatusOr<LandmarkTemplate> MakeLandmarkTemplate(const LandmarkRecord& record,
                                                      const cv::Mat& image,
                                                      const LocalFrame& frame,
                                                      const FeatureOptions& features,
                                                      const FeatureRecord* stored) {
  if (image.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("landmark '", record.name, "': empty image"));
  }
  LandmarkTemplate t;
  t.id = record.id;
  t.name = record.name;
  t.footprint = record.footprint;
  try {
    if (image.channels() == 1) {
      t.gray = image.clone();
    } else {
      cv::cvtColor(image, t.gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
    }
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("landmark '", record.name, "': ", e.what()));
  }
  std::vector<Eigen::Vector2d> en;
  for (const GroundControlPoint& g : record.gcps) {
    t.gcp_px.emplace_back(g.u_px, g.v_px);
    t.gcp_enu.push_back(frame.ToEnu({g.latitude_deg, g.longitude_deg, g.height_m}));
    en.push_back(t.gcp_enu.back().head<2>());
    t.ground_up_m += t.gcp_enu.back().z();
  }
  if (!record.gcps.empty()) t.ground_up_m /= static_cast<double>(record.gcps.size());
  absl::StatusOr<GcpFit> fit = FitGcps(t.gcp_px, en, GcpFitOptions());
  if (!fit.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("landmark '", record.name, "': ", fit.status().message()));
  }
  t.enu_from_px = *std::move(fit);
  t.gsd_m = std::sqrt(std::abs(t.enu_from_px.target_from_source.topLeftCorner<2, 2>().determinant()));
  if (stored != nullptr && stored->detector == "AKAZE" && stored->count > 0) {
    GEOLOC_ASSIGN_OR_RETURN(t.keypoints, DecodeKeypoints(stored->keypoints, stored->count));
    GEOLOC_ASSIGN_OR_RETURN(
        t.descriptors,
        DecodeDescriptors(stored->descriptors, stored->count, stored->descriptor_bytes));
  } else {
    FeatureOptions o = features;
    o.detector = FeatureDetector::kAkaze;
    GEOLOC_ASSIGN_OR_RETURN(Features f, ExtractFeatures(t.gray, o));
    t.keypoints = std::move(f.keypoints);
    t.descriptors = f.descriptors;
  }
  return t;
}

absl::StatusOr<LandmarkTemplate> LandmarkTemplateFromRecord(const LandmarkRecord& record,
                                                            const LocalFrame& frame,
                                                            const FeatureOptions& features,
                                                            const FeatureRecord* stored) {
  cv::Mat image;
  try {
    const std::vector<uchar> bytes(record.image_png.begin(), record.image_png.end());
    image = cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    image.release();
  }
  if (image.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("landmark '", record.name, "' (id ", record.id, "): image does not decode"));
  }
  return MakeLandmarkTemplate(record, image, frame, features, stored);
}

absl::StatusOr<std::vector<LandmarkTemplate>> LoadLandmarkTemplates(
    ReferenceStore* store, const std::optional<EnuBox>& box, size_t limit,
    const FeatureOptions& features) {
  GEOLOC_ASSIGN_OR_RETURN(MapMeta meta, store->GetMapMeta());
  const LocalFrame frame(
      {meta.origin_latitude_deg, meta.origin_longitude_deg, meta.origin_height_m});
  constexpr double kWorld = 4e7;  // metres: every footprint of a map
  const EnuBox query = box.value_or(EnuBox{-kWorld, -kWorld, kWorld, kWorld});
  GEOLOC_ASSIGN_OR_RETURN(std::vector<ReferenceFootprint> rows,
                          store->QueryFootprints(query, ReferenceKind::kLandmark, limit));
  std::vector<LandmarkTemplate> templates;
  templates.reserve(rows.size());
  for (const ReferenceFootprint& row : rows) {
    GEOLOC_ASSIGN_OR_RETURN(LandmarkRecord record, store->GetLandmark(row.id));
    absl::StatusOr<FeatureRecord> stored =
        store->GetFeatures(ReferenceKind::kLandmark, row.id, "AKAZE");
    if (!stored.ok() && !absl::IsNotFound(stored.status())) return stored.status();
    GEOLOC_ASSIGN_OR_RETURN(
        LandmarkTemplate t,
        LandmarkTemplateFromRecord(record, frame, features, stored.ok() ? &*stored : nullptr));
    templates.push_back(std::move(t));
  }
  return templates;
}

}  // namespace geoloc
