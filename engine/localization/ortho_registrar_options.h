// Parameters of orthophoto registration (OrthoRegistrar), defaults that work on 0.1-0.3 m
// orthophotos and keyframes from 20-120 m AGL. Every random choice is seeded from rng_seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "absl/status/status.h"
#include "common/image/feature_extractor.h"
#include "common/image/feature_matcher.h"
#include "engine/localization/point_refinement.h"

namespace geoloc {

enum class OrthoModel { kHomography, kAffine };

struct OrthoRegistrarOptions {
  // Keyframe features; the map side uses the stored features of the same detector, or
  // extracts them from the tile images (cached) when none are stored. CLAHE (clip 2) before
  // detection on the keyframe and the upsampled ortho: on the simulator's strongest appearance
  // gap 84 % registered instead of 69.5 %, and smaller errors on the real NGI / ODM pairs.
  FeatureOptions features = [] {
    FeatureOptions f;
    f.clahe_clip_limit = 2;
    return f;
  }();
  bool root_sift = true;
  int tile_max_features = 4000;  // map-side extraction when no features are stored
  MatchOptions matching;         // ratio 0.8 + mutual check

  OrthoModel model = OrthoModel::kHomography;
  int usac_method = cv::USAC_MAGSAC;  // or USAC_DEFAULT / ACCURATE / PROSAC, cv::RANSAC
  double ransac_threshold_px = 3.0;   // in keyframe pixels at matching resolution
  int ransac_max_iterations = 5000;
  double ransac_confidence = 0.999;

  // Verification. A registration is accepted on evidence: its inlier set must be unlikely by
  // chance (a-contrario number of false alarms, registration_checks.h LogNfa, below
  // 10^max_log_nfa; calibrated on wrong-place trials in ortho_acceptance_test) and pass the
  // edge-correlation (unguided) or prior-agreement (guided) check. min_inliers is only the
  // floor below which no count is evidence (PnP and the NFA need a few spare points).
  int min_inliers = 8;
  double max_log_nfa = -8;
  double min_inlier_ratio = 0.08;
  double min_edge_correlation = 0.10;
  double max_anisotropy = 8;     // singular value ratio of the image->ground Jacobian
  double max_scale_error = 2.5;  // footprint scale vs expectation (when altitude known)

  // Search region: radius = clamp(search_sigma_factor * sigma, min, max) around the prior,
  // grown by the footprint radius (from altitude and field of view, else the default).
  double search_sigma_factor = 3;
  double min_search_radius_m = 10;
  double max_search_radius_m = 100;
  double default_footprint_radius_m = 60;
  double max_footprint_radius_m = 5000;  // aerial frames from 5 km see 4 km

  // Resolution matching: the keyframe is resampled to matching_gsd_ratio * ortho GSD (never
  // enlarged). Without altitude, each AGL hypothesis of scale_search_agl_m is tried in turn.
  double matching_gsd_ratio = 0.7;
  // With altitude and an attitude prior the keyframe is first rectified onto the ground by the
  // prior (same scale, orientation and perspective as the ortho) and matched guided by the
  // prior: each feature only against map features within 3 sigma of its predicted position.
  bool rectify_with_attitude = true;
  bool rectify_north_up = true;  // false: view along the image axes (faster, less robust)
  // Working resolution from both GSDs: when the footprint would span fewer than min_view_px
  // pixels at the ortho's resolution (e.g. a 4000 px photo over a 0.5 m ortho), the keyframe
  // keeps more detail and the ortho crop is upsampled (at most max_ortho_upsample times) to
  // match, its features extracted per registration (upsampled_max_features). When the GSDs
  // differ by more than max_ortho_upsample, the ortho's native resolution is tried as well.
  double min_view_px = 480;
  double max_ortho_upsample = 4;
  int upsampled_max_features = 16000;  // per 1024 x 1024 rendered pixels
  // The upsampled ortho is rendered and its features extracted in 512 px cells, cached (LRU)
  // so consecutive keyframes (and drones of a fleet) over the same ground reuse them; 0 = render
  // every time. Cells keep 8-bit SIFT (about 0.45 MiB a cell on the simulator's ortho), so the
  // byte cap usually binds first.
  int rendered_cache_cells = 384;
  int rendered_cache_mib = 256;  // and at most this many MiB of cells (0: no byte cap)
  // Heading sigma above which the prior's yaw is not trusted for guided matching (the
  // rectified view is then matched over the whole search region and the yaw verified by the
  // data; consumer gimbal yaw can be 180 degrees off).
  double max_guided_yaw_sigma_deg = 10;
  bool guided_matching = true;
  double guided_min_radius_m = 4;
  double guided_ratio = 0.9;     // Lowe ratio among the few guided candidates
  double recentre_radius_m = 8;  // guided radius beyond which a voted shift recentres it
  int min_inliers_guided = 8;    // guided registrations must also agree with the prior
  // Guided registrations are verified by agreement with the prior (position within the guided
  // radius, attitude within max_attitude_deviation_deg) instead of the edge correlation, which
  // fails on fine random textures (paving) seen at a different resolution; true checks both.
  bool edge_check_guided = false;
  double max_attitude_deviation_deg = 3;   // vs the attitude prior (at least 6 prior sigmas)
  bool use_attitude_prior_in_pose = true;  // PnP with the prior's attitude as a soft constraint
  // Sub-pixel refinement of the inliers' ortho positions by local gradient alignment
  // (point_refinement.h) on rectified views; the refined pose is kept only when its
  // reprojection RMS is lower than the unrefined pose's.
  bool refine_points = true;
  PointRefinementOptions refinement;
  std::vector<double> scale_search_agl_m = {30, 60, 120, 15};

  // Keypoint filters of seed 001 (off by default). The vehicle filter drops keyframe keypoints
  // inside detection boxes grown by vehicle_margin_px; road / building filters need semantic
  // layers in the map, which no importer writes yet (enabling them fails the registration).
  bool filter_roads = false;
  bool filter_buildings = false;
  bool filter_vehicles = false;
  double vehicle_margin_px = 4;
  bool exclude_vehicles_from_pose = true;  // PnP skips inliers inside detection boxes
  int min_pose_points = 8;                 // ... unless fewer than this would remain
  // Raised surface: a terrain-only DEM puts roof inliers on the ground, and a roof-dominated
  // PnP then puts the camera about the roof's height too low while its horizontal position and
  // rotation stay right (coplanar points). When the prior height is known and the PnP camera is
  // more than max(raised_surface_min_m, raised_surface_sigmas x the combined vertical sigma)
  // below it, the inlier points are lifted by the difference and the pose re-solved; its
  // height then comes from the prior and so does its vertical variance. 0 sigmas: off.
  double raised_surface_sigmas = 4;
  double raised_surface_min_m = 3;

  int max_tiles = 64;  // nearest tiles kept per registration
  int max_reference_features = 60000;
  int cache_tiles = 128;                   // decoded tiles (image + features) kept in the LRU cache
  int cache_mib = 1024;                    // and at most this many MiB of them (0: no byte cap)
  double flat_ground_up_m = 0;             // ground height without DEM and without prior AGL
  double min_reprojection_sigma_px = 0.5;  // floor of the covariance's pixel sigma
  // Map error in the position covariance (added per horizontal axis, in quadrature): the
  // ortho's georeference accuracy (correlated over the whole footprint, so it does not average
  // out over inliers) and a fraction of its GSD (feature localisation on the ortho).
  double ortho_georeference_sigma_m = 0;
  double ortho_gsd_sigma_fraction = 0.5;
  uint32_t rng_seed = 0;

  absl::Status Validate() const;
};

}  // namespace geoloc
