// The street-view place recognizer (seed 000 section 3) as an engine::Engine, run by the server
// when the map holds street views. At creation it loads every street view's pose, intrinsics
// and precomputed SIFT features from the store (geoloc-map import-streetview; nothing is
// recomputed) and builds the global FLANN index; prior-mode cell indices are built on first use.
// Per keyframe: the keyframe and its virtual views are recognized among the street views
// within sigma_factor * sigma + reach_m of the position prior (all of them without a prior:
// the global mode), then the relative pose of the best street view and the keyframe comes from
// the essential matrix of the verified correspondences. The street view's known geodetic pose
// turns it into a fix: the camera rotation, and the camera centre on the ray from the street
// view (its distance along the ray is unobservable from two views, so it is placed where the
// prior is nearest to the ray with an uninformative sigma along it; across the ray the sigma
// grows with the distance and the angular error).
// Not yet: seed 000 section 4.1's PnP of the street view against the keyframe's VO map points
// (the keyframe's map points do not reach engine::KeyframeInput yet).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/geo/geodetic.h"
#include "engine/core/engine.h"
#include "engine/localization/streetview/place_recognizer.h"

namespace geoloc {

struct StreetViewEngineOptions {
  streetview::PlaceRecognizerOptions recognizer;
  double search_sigma_factor = 3;
  double reach_m = 60;         // a street view this far from the camera may see the same facades
  bool global_search = true;   // without a position prior: every street view of the map
  size_t max_street_views = 200000;
  int min_pose_inliers = 15;   // essential-matrix inliers for a fix
  double pose_threshold_px = 2.0;
  double rotation_sigma_deg = 2.0;
  double angle_sigma_deg = 2.0;        // of the ray direction
  double street_view_sigma_m = 2.0;    // of the street views' own positions (GPS)
  double along_ray_sigma_m = 100;      // nearly uninformative
  double nominal_distance_m = 20;      // along the ray when there is no prior

  absl::Status Validate() const;
};

class StreetViewEngine final : public engine::Engine {
 public:
  // Loads the map's street views and their SIFT features. `store` must outlive the engine.
  // FAILED_PRECONDITION when a street view has no stored SIFT features (re-import it).
  static absl::StatusOr<std::unique_ptr<StreetViewEngine>> Create(
      ReferenceStore* store, const StreetViewEngineOptions& options);

  const char* name() const override { return "street-view"; }
  ReferenceKind kind() const override { return ReferenceKind::kStreetView; }
  absl::StatusOr<bool> HasDataNear(const engine::KeyframeInput& input) const override;
  absl::StatusOr<engine::EngineResult> Localize(const engine::KeyframeInput& input) const override;

  size_t street_views() const { return views_.size(); }

 private:
  struct View {
    int64_t id = 0;
    Eigen::Vector3d position_in_enu;
    Eigen::Quaterniond enu_from_cam;
    cv::Matx33d K;
  };
  StreetViewEngine(ReferenceStore* store, const StreetViewEngineOptions& options)
      : store_(store), options_(options) {}

  ReferenceStore* store_;
  StreetViewEngineOptions options_;
  std::vector<View> views_;  // by id order, as the recognizer's entries
  std::unique_ptr<streetview::PlaceRecognizer> recognizer_;
};

}  // namespace geoloc
