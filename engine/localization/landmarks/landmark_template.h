// A landmark as the recognizer uses it (seed 003's "train image"): the grey template, its AKAZE
// keypoints and descriptors, its GCPs in the map's ENU frame and the template's pixel -> ENU
// fit; built from a map LandmarkRecord (+ stored FeatureRecord) or from an image in memory, and
// loaded from a ReferenceStore around a prior (R*Tree footprint lookup) or all at once.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "common/geo/geodetic.h"
#include "common/image/feature_extractor.h"
#include "common/map/reference_store.h"
#include "engine/localization/landmarks/gcp_fit.h"

namespace geoloc {

struct LandmarkTemplate {
  int64_t id = 0;
  std::string name;
  cv::Mat gray;                         // CV_8UC1 template image
  std::vector<cv::KeyPoint> keypoints;  // AKAZE, template pixels
  cv::Mat descriptors;                  // CV_8U MLDB rows
  std::vector<Eigen::Vector2d> gcp_px;  // template pixels (centres at integers)
  std::vector<Eigen::Vector3d> gcp_enu; // map ENU metres
  GcpFit enu_from_px;                   // affine template pixel -> (east, north)
  double ground_up_m = 0;               // mean ENU up of the GCPs
  double gsd_m = 0;                     // metres per template pixel (sqrt |det| of the fit)
  EnuBox footprint;
};

// Template from a decoded image and its GCPs (WGS84 -> ENU through `frame`). Features are
// extracted with `features` (AKAZE) unless `stored` holds AKAZE features of the record.
// INVALID_ARGUMENT for an empty image or GCPs the affine fit refuses (fewer than 3, collinear).
absl::StatusOr<LandmarkTemplate> MakeLandmarkTemplate(const LandmarkRecord& record,
                                                      const cv::Mat& image,
                                                      const LocalFrame& frame,
                                                      const FeatureOptions& features,
                                                      const FeatureRecord* stored = nullptr);

// As above, decoding record.image_png. INVALID_ARGUMENT when it does not decode.
absl::StatusOr<LandmarkTemplate> LandmarkTemplateFromRecord(const LandmarkRecord& record,
                                                            const LocalFrame& frame,
                                                            const FeatureOptions& features,
                                                            const FeatureRecord* stored);

// Templates whose footprint intersects `box` (all landmarks of the map when nullopt), at most
// `limit`, with their stored AKAZE features (extracted when none are stored). The map's ENU
// origin comes from store->GetMapMeta().
absl::StatusOr<std::vector<LandmarkTemplate>> LoadLandmarkTemplates(
    ReferenceStore* store, const std::optional<EnuBox>& box, size_t limit,
    const FeatureOptions& features);

}  // namespace geoloc
