// The street-view place recognizer (seed 000 section 3) as an engine::Engine, run by the server
// when the map holds street views. Nothing is loaded at creation (start-up does not grow with
// the map): a query with a position prior loads the street views of its cell through the
// store's footprint R*Tree (their pose and precomputed SIFT features from geoloc-map
// import-streetview; nothing is recomputed), and the recognizer keeps the cells' indexes in a
// least-recently-used cache capped by recognizer.max_cache_bytes; a query without a prior
// loads every street view once (global mode, at most recognizer.max_global_views).
// Per keyframe: the keyframe and its virtual views (those the attitude prior says can help) are
// recognized among the street views within sigma_factor * sigma + reach_m of the position
// prior, then the relative pose of the best street view and the keyframe comes from the
// essential matrix of the verified correspondences. The street view's known geodetic pose
// turns it into a fix: the camera rotation, and the camera centre on the ray from the street
// view (its distance along the ray is unobservable from two views, so it is placed where the
// prior is nearest to the ray with an uninformative sigma along it; across the ray the sigma
// grows with the distance and the angular error).
// With the keyframe's VO map points (seed 000 section 4.1): the verified correspondences are
// associated with the observed map points and PnP-RANSAC gives the street view's camera in the
// VO frame; PnP of the map points against their own pixels gives the keyframe's. Their relative
// pose (rotation, and the direction from the street view to the keyframe, better than the
// essential matrix's) is anchored at the street view's known geodetic pose; the distance along
// that direction is the VO distance times the session's metric scale when the input has one
// (sigma: scale_sigma_fraction of it), else it is placed by the prior as above. Without map
// points, or when the PnP fails, the essential-matrix fix (the reason is in the summary).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/geo/geodetic.h"
#include "engine/core/engine.h"
#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/street_view_pnp.h"

namespace geoloc {

struct StreetViewEngineOptions {
  streetview::PlaceRecognizerOptions recognizer;
  double search_sigma_factor = 3;
  double reach_m = 60;         // a street view this far from the camera may see the same facades
  bool global_search = true;   // without a position prior: every street view of the map
                               // (up to recognizer.max_global_views; more: no fix, a reason)
  size_t max_street_views = 200000;  // per footprint query of the store
  int min_pose_inliers = 15;   // essential-matrix inliers for a fix
  double pose_threshold_px = 2.0;
  double rotation_sigma_deg = 2.0;
  double angle_sigma_deg = 2.0;        // of the ray direction
  double street_view_sigma_m = 2.0;    // of the street views' own positions (GPS)
  double along_ray_sigma_m = 100;      // nearly uninformative
  double nominal_distance_m = 20;      // along the ray when there is no prior
  // Seed 000 section 4.1: PnP against the keyframe's VO map points when it has them.
  bool use_map_points = true;
  int min_map_points = 12;             // fewer: the essential-matrix path
  streetview::StreetViewPnpOptions pnp;
  double pnp_angle_sigma_deg = 1.0;    // of the PnP direction from the street view
  double pnp_rotation_sigma_deg = 1.0;
  double scale_sigma_fraction = 0.05;  // of a VO distance scaled by the session's scale

  absl::Status Validate() const;
};

// The map's street views as the recognizer's source: ids by the footprint R*Tree, each view's
// camera centre (map ENU) and stored SIFT features. FAILED_PRECONDITION from Load when a street
// view has no stored SIFT features (re-import it). Thread-safe as the store is.
class StoreStreetViewSource final : public streetview::StreetViewSource {
 public:
  StoreStreetViewSource(ReferenceStore* store, const LocalFrame& frame, size_t limit)
      : store_(store), frame_(frame), limit_(limit) {}
  absl::StatusOr<std::vector<int64_t>> IdsIn(const streetview::PlaceBox& box) override;
  absl::StatusOr<streetview::StreetViewEntry> Load(int64_t id) override;

 private:
  ReferenceStore* store_;
  LocalFrame frame_;
  size_t limit_;
};

class StreetViewEngine final : public engine::Engine {
 public:
  // Reads the map's ENU origin only; street views are loaded by the queries that need them.
  // `store` must outlive the engine.
  static absl::StatusOr<std::unique_ptr<StreetViewEngine>> Create(
      ReferenceStore* store, const StreetViewEngineOptions& options);

  const char* name() const override { return "street-view"; }
  ReferenceKind kind() const override { return ReferenceKind::kStreetView; }
  absl::StatusOr<bool> HasDataNear(const engine::KeyframeInput& input) const override;
  absl::StatusOr<engine::EngineResult> Localize(const engine::KeyframeInput& input) const override;

  // The recognizer's cache: what the queries so far have loaded.
  streetview::PlaceCacheStats cache_stats() const { return recognizer_->cache_stats(); }

 private:
  StreetViewEngine(ReferenceStore* store, const StreetViewEngineOptions& options,
                   const LocalFrame& frame)
      : store_(store), options_(options), frame_(frame),
        source_(store, frame, options.max_street_views) {}

  ReferenceStore* store_;
  StreetViewEngineOptions options_;
  LocalFrame frame_;
  StoreStreetViewSource source_;
  std::unique_ptr<streetview::PlaceRecognizer> recognizer_;
};

}  // namespace geoloc
