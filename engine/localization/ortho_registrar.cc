// OrthoRegistrar (engine/localization/ortho_registrar.h). Coordinates: keypoints are OpenCV
// pixels (centres at integers) of a KeyframeView; the robust model maps EnuGrid pixels of the
// search region (at the ortho's GSD) to "model" pixels: rectified view pixels, or undistorted
// keyframe pixels at the scaled view's scale (u_s = s * (u + 0.5) - 0.5).
#include "engine/localization/ortho_registrar.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"
#include "engine/localization/ground_pose.h"
#include "engine/localization/keyframe_view.h"
#include "engine/localization/ortho_model.h"
#include "engine/localization/point_refinement.h"
#include "engine/localization/registration_checks.h"
#include "engine/localization/terrain.h"

namespace geoloc {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

struct Attempt {
  OrthoStatus status = OrthoStatus::kTooFewFeatures;
  std::string reason;
  int score = -1;  // how far it got, to report the most informative failure
};

}  // namespace

absl::StatusOr<std::unique_ptr<OrthoRegistrar>> OrthoRegistrar::Create(
    ReferenceStore* store, const LocalFrame& frame, const OrthoRegistrarOptions& options) {
  if (store == nullptr) return absl::InvalidArgumentError("OrthoRegistrar needs a map store");
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  return std::unique_ptr<OrthoRegistrar>(new OrthoRegistrar(store, frame, options));
}

OrthoRegistrar::OrthoRegistrar(ReferenceStore* store, const LocalFrame& frame,
                               const OrthoRegistrarOptions& options)
    : store_(store), frame_(frame), options_(options), cache_(store, frame, [&] {
        OrthoTileCacheOptions c;
        c.tile_features = options.features;
        c.tile_features.max_features = options.tile_max_features;
        c.tile_features.affine_tilts = 0;
        c.root_sift = options.root_sift;
        c.capacity_tiles = options.cache_tiles;
        c.capacity_bytes = static_cast<size_t>(options.cache_mib) << 20;
        return c;
      }()),
      rendered_(&cache_, [&] {
        RenderedReferenceCacheOptions r;
        r.features = options.features;
        r.features.affine_tilts = 0;
        r.root_sift = options.root_sift;
        r.features.max_features = std::max(
            1, static_cast<int>(options.upsampled_max_features * std::pow(r.cell_px / 1024.0, 2)));
        r.capacity_cells = options.rendered_cache_cells;
        r.capacity_bytes = static_cast<size_t>(options.rendered_cache_mib) << 20;
        return r;
      }()) {}

absl::StatusOr<std::shared_ptr<const Terrain>> OrthoRegistrar::TerrainAround(
    const Eigen::Vector2d& east_north, double radius_m, double fallback_up_m) const {
  absl::StatusOr<std::vector<std::shared_ptr<const DemRaster>>> dems =
      cache_.Dems({east_north.x() - radius_m, east_north.y() - radius_m, east_north.x() + radius_m,
                   east_north.y() + radius_m});
  if (!dems.ok()) return dems.status();
  return std::shared_ptr<const Terrain>(std::make_shared<DemTerrain>(*dems, fallback_up_m));
}

absl::StatusOr<OrthoRegistration> OrthoRegistrar::RegisterEncoded(
    const std::string& bytes, const CameraModel& camera, const OrthoPrior& prior,
    const std::vector<DetectionBox>& detections) const {
  const Clock::time_point start = Clock::now();
  cv::Mat image;
  try {
    image = cv::imdecode(std::vector<uchar>(bytes.begin(), bytes.end()),
                         cv::IMREAD_GRAYSCALE | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception&) {
    image = cv::Mat();
  }
  if (image.empty()) return absl::InvalidArgumentError("keyframe image does not decode");
  const double decode_ms = MsSince(start);
  absl::StatusOr<OrthoRegistration> result = Register(image, camera, prior, detections);
  if (result.ok()) {
    result->timings.decode_ms = decode_ms;
    result->timings.total_ms += decode_ms;
  }
  return result;
}

absl::StatusOr<OrthoRegistration> OrthoRegistrar::Register(
    const cv::Mat& image, const CameraModel& camera, const OrthoPrior& prior,
    const std::vector<DetectionBox>& detections) const {
  const Clock::time_point start = Clock::now();
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  if (absl::Status s = prior.Validate(); !s.ok()) return s;
  if (image.empty() || image.depth() != CV_8U || image.cols != camera.width ||
      image.rows != camera.height) {
    return absl::InvalidArgumentError(
        absl::StrFormat("keyframe must be an 8-bit image of the camera's %dx%d, got %dx%d",
                        camera.width, camera.height, image.cols, image.rows));
  }
  OrthoRegistration out;
  OrthoTimings& times = out.timings;
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  if (image.channels() == 4) cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  const double focal = std::sqrt(camera.K(0, 0) * camera.K(1, 1));
  const Eigen::Vector2d prior_en = prior.position_in_enu.head<2>();

  // ---- Map: ground height, expected scale, search region, tiles, reference features.
  Clock::time_point t = Clock::now();
  const double r_search = std::clamp(options_.search_sigma_factor * prior.horizontal_sigma_m,
                                     options_.min_search_radius_m, options_.max_search_radius_m);
  out.search_radius_m = r_search;
  const double r_coarse = r_search + options_.max_footprint_radius_m;
  absl::StatusOr<std::vector<std::shared_ptr<const DemRaster>>> dems =
      cache_.Dems({prior_en.x() - r_coarse, prior_en.y() - r_coarse, prior_en.x() + r_coarse,
                   prior_en.y() + r_coarse});
  if (!dems.ok()) return dems.status();
  std::optional<double> ground_up =
      DemTerrain(*dems, std::nullopt).UpAt(prior_en.x(), prior_en.y());
  if (!ground_up && prior.height_known && prior.agl_m) {
    ground_up = prior.position_in_enu.z() - *prior.agl_m;
  }
  const double ground_up_prior = ground_up.value_or(options_.flat_ground_up_m);
  const DemTerrain terrain(*dems, ground_up_prior);
  std::optional<double> agl = prior.agl_m;
  if (!agl && prior.height_known && prior.position_in_enu.z() - ground_up_prior > 1.0) {
    agl = prior.position_in_enu.z() - ground_up_prior;
  }
  // Tilt of the optical axis from nadir (attitude prior), else nadir.
  double cos_tilt = 1.0;
  if (prior.enu_from_cam) cos_tilt = -(*prior.enu_from_cam * Eigen::Vector3d::UnitZ()).z();
  cos_tilt = std::max(cos_tilt, 0.3);
  double footprint_r = options_.default_footprint_radius_m;
  if (agl) {
    const double half_diag = std::hypot(camera.width, camera.height) / (2 * focal);
    const double tilt = std::acos(cos_tilt) + (prior.enu_from_cam ? 0.0 : 0.35);  // 20 deg slack
    const double far = std::min(1.4, tilt + std::atan(half_diag));
    footprint_r = std::min(options_.max_footprint_radius_m, *agl * std::tan(far) + 5.0);
  }
  const double reach = r_search + footprint_r;
  const EnuBox box{prior_en.x() - reach, prior_en.y() - reach, prior_en.x() + reach,
                   prior_en.y() + reach};
  absl::StatusOr<std::vector<std::shared_ptr<const OrthoTileData>>> tiles =
      cache_.Tiles(box, prior_en, options_.max_tiles);
  if (!tiles.ok()) return tiles.status();
  out.tiles_used = static_cast<int>(tiles->size());
  if (tiles->empty()) {
    out.status = OrthoStatus::kNoCoverage;
    out.reason = absl::StrFormat("no ortho tiles within %.0f m of the prior", reach);
    times.map_ms = MsSince(t);
    times.total_ms = MsSince(start);
    return out;
  }
  const ReferenceSet reference = GatherReference(*tiles, box, options_.max_reference_features);
  out.reference_features = static_cast<int>(reference.enu.size());
  std::vector<double> gsds;
  for (const auto& tile : *tiles) gsds.push_back(tile->gsd_m);
  std::nth_element(gsds.begin(), gsds.begin() + gsds.size() / 2, gsds.end());
  const double ortho_gsd = gsds[gsds.size() / 2];
  out.ortho_gsd_m = ortho_gsd;
  // The map side at one resolution: features, their grid pixels (the model's source) and their
  // offsets from the prior (guided matching).
  struct MapSide {
    ReferenceSet set;
    EnuGrid grid;
    std::vector<cv::Point2f> px, xy;
  };
  auto make_side = [&](ReferenceSet set, double gsd) {
    MapSide side;
    side.set = std::move(set);
    side.grid.min_east_m = box.min_east_m;
    side.grid.max_north_m = box.max_north_m;
    side.grid.gsd_m = gsd;
    side.grid.width = static_cast<int>(std::ceil((box.max_east_m - box.min_east_m) / gsd));
    side.grid.height = static_cast<int>(std::ceil((box.max_north_m - box.min_north_m) / gsd));
    const cv::Matx33d grid_from_enu = side.grid.PixelFromEnu();
    for (const Eigen::Vector2d& e : side.set.enu) {
      const cv::Vec3d g = grid_from_enu * cv::Vec3d(e.x(), e.y(), 1);
      side.px.emplace_back(static_cast<float>(g[0]), static_cast<float>(g[1]));
      side.xy.emplace_back(static_cast<float>(e.x() - prior_en.x()),
                           static_cast<float>(e.y() - prior_en.y()));
    }
    return side;
  };
  const MapSide native = make_side(reference, ortho_gsd);
  std::optional<MapSide> upsampled;  // rendered on first use
  times.map_ms = MsSince(t);
  if (static_cast<int>(reference.enu.size()) < options_.min_inliers) {
    out.status = OrthoStatus::kTooFewFeatures;
    out.reason = absl::StrFormat("only %d map features near the prior", out.reference_features);
    times.total_ms = MsSince(start);
    return out;
  }

  // ---- Hypotheses: with altitude and attitude the keyframe rectified onto the ground by the
  // prior (guided matching), then the resized raw keyframe; without altitude a scale search.
  // Working resolution from both GSDs: a footprint that would span fewer than min_view_px
  // pixels at the ortho's resolution is matched finer, against the ortho crop upsampled (at
  // most max_ortho_upsample times), so the keyframe's detail is not thrown away; when the GSDs
  // differ by more than that factor the native resolution is tried as well (multi-scale).
  const double native_gsd = options_.matching_gsd_ratio * ortho_gsd;
  double fine_gsd = native_gsd;
  bool try_native = true;
  if (agl && options_.max_ortho_upsample > 1) {
    const double kf_gsd = *agl / cos_tilt / focal;
    const double footprint_m = std::max(camera.width, camera.height) * kf_gsd;
    const double finest = std::max(kf_gsd, native_gsd / options_.max_ortho_upsample);
    const double wanted = std::clamp(footprint_m / options_.min_view_px, finest, native_gsd);
    if (wanted < native_gsd / 1.25) {
      fine_gsd = wanted;
      try_native = ortho_gsd / kf_gsd > options_.max_ortho_upsample;
    }
  }
  struct Hypothesis {
    double agl;
    bool rectify;
    bool upsampled;
  };
  std::vector<Hypothesis> hypotheses;
  if (agl) {
    for (bool rectify : {true, false}) {
      if (rectify && !(prior.enu_from_cam && options_.rectify_with_attitude)) continue;
      if (fine_gsd < native_gsd) hypotheses.push_back({*agl, rectify, true});
      if (try_native) hypotheses.push_back({*agl, rectify, false});
    }
  } else {
    for (double a : options_.scale_search_agl_m) hypotheses.push_back({a, false, false});
  }
  // Attitude prior: the tilt (pitch / roll of the optical axis) is trusted with its sigma; the
  // heading only when its sigma is small (guided matching), otherwise the data decide it.
  const double tilt_sigma_rad = prior.attitude_sigma_deg * M_PI / 180;
  const double yaw_sigma_deg =
      prior.yaw_sigma_deg > 0 ? prior.yaw_sigma_deg : prior.attitude_sigma_deg;
  const bool yaw_known = yaw_sigma_deg < 180;
  const bool yaw_trusted = yaw_sigma_deg <= options_.max_guided_yaw_sigma_deg;
  const double yaw_sigma_rad = std::min(yaw_sigma_deg, 180.0) * M_PI / 180;
  MatchOptions matching = options_.matching;
  matching.seed = options_.rng_seed;
  const std::vector<DetectionBox> no_boxes;
  const std::vector<DetectionBox>& masked = options_.filter_vehicles ? detections : no_boxes;
  Attempt best;
  for (Hypothesis hypothesis : hypotheses) {
    const double agl_h = hypothesis.agl;
    const double kf_gsd = agl_h / cos_tilt / focal;
    if (hypothesis.upsampled && !upsampled) {
      t = Clock::now();
      // Only what the keyframe can see: with an attitude prior its footprint under the prior,
      // grown by the search radius and the tilt uncertainty (rendering and extracting the
      // whole search box would cost several SIFT passes over the keyframe).
      EnuBox region = box;
      if (prior.enu_from_cam) {
        const Eigen::Matrix3d rotation = prior.enu_from_cam->toRotationMatrix();
        const cv::Matx33d k_inv = camera.K.inv();
        const double range = agl_h / cos_tilt;
        const double grow = r_search + 3 * range * tilt_sigma_rad + 0.05 * range + 2;
        EnuBox seen{1e300, 1e300, -1e300, -1e300};
        bool hits = true;
        for (int i = 0; i <= 4 && hits; ++i) {
          const double f = i / 4.0, w = camera.width - 1.0, h = camera.height - 1.0;
          for (const cv::Vec3d& px : {cv::Vec3d(f * w, 0, 1), cv::Vec3d(w, f * h, 1),
                                      cv::Vec3d((1 - f) * w, h, 1), cv::Vec3d(0, (1 - f) * h, 1)}) {
            const cv::Vec3d r = k_inv * px;
            const Eigen::Vector3d ray = rotation * Eigen::Vector3d(r[0], r[1], r[2]);
            if (ray.z() >= -1e-3) {
              hits = false;
              break;
            }
            const Eigen::Vector2d g = prior_en + (-agl_h / ray.z()) * ray.head<2>();
            seen.min_east_m = std::min(seen.min_east_m, g.x());
            seen.max_east_m = std::max(seen.max_east_m, g.x());
            seen.min_north_m = std::min(seen.min_north_m, g.y());
            seen.max_north_m = std::max(seen.max_north_m, g.y());
          }
        }
        if (hits) {
          region.min_east_m = std::max(box.min_east_m, seen.min_east_m - grow);
          region.max_east_m = std::min(box.max_east_m, seen.max_east_m + grow);
          region.min_north_m = std::max(box.min_north_m, seen.min_north_m - grow);
          region.max_north_m = std::min(box.max_north_m, seen.max_north_m + grow);
        }
      }
      // Map grid as much coarser than the keyframe as natively (matching_gsd_ratio), at most
      // kMaxRenderPx a side: a wide search without attitude would otherwise cost seconds.
      constexpr double kMaxRenderPx = 1024;
      const double side_m = std::max(region.max_east_m - region.min_east_m,
                                     region.max_north_m - region.min_north_m);
      const double map_gsd =
          std::max(fine_gsd / options_.matching_gsd_ratio, side_m / kMaxRenderPx);
      // Cells of the rendered ortho at a quantised GSD, shared with the keyframes before.
      const double level_gsd = RenderedReferenceCache::LevelGsd(map_gsd);
      if (level_gsd > ortho_gsd / 1.25) {
        // Not meaningfully finer than the stored features: the native attempt stands alone.
        upsampled = MapSide();
      } else {
        absl::StatusOr<ReferenceSet> rendered = rendered_.Gather(region, level_gsd);
        if (!rendered.ok()) return rendered.status();
        upsampled = make_side(std::move(*rendered), level_gsd);
      }
      times.map_ms += MsSince(t);
    }
    if (hypothesis.upsampled && upsampled->set.enu.empty()) {
      if (!try_native) {
        // The native attempt was left out for this upsampled one: run it instead.
        hypothesis.upsampled = false;
      } else {
        continue;
      }
    }
    const double matching_gsd = hypothesis.upsampled ? fine_gsd : native_gsd;
    const MapSide& side = hypothesis.upsampled ? *upsampled : native;
    const ReferenceSet& reference = side.set;
    const EnuGrid& grid = side.grid;
    const std::vector<cv::Point2f>& reference_px = side.px;
    const std::vector<cv::Point2f>& reference_xy = side.xy;
    t = Clock::now();
    std::optional<KeyframeView> view;
    if (hypothesis.rectify) {
      const Rigid3d prior_pose(*prior.enu_from_cam, Eigen::Vector3d(prior_en.x(), prior_en.y(),
                                                                    ground_up_prior + agl_h));
      view = MakeRectifiedView(gray, camera, prior_pose, ground_up_prior,
                               std::max(matching_gsd, kf_gsd), options_.max_footprint_radius_m,
                               2048, masked, options_.vehicle_margin_px, options_.rectify_north_up);
      if (!view) {  // e.g. the horizon is in view: the scaled view follows
        out.attempts.push_back("rectified view: the prior's footprint does not fit (horizon?)");
        continue;
      }
    } else {
      const double min_scale = std::min(1.0, 240.0 / std::max(camera.width, camera.height));
      view = MakeScaledView(gray, std::clamp(kf_gsd / matching_gsd, min_scale, 1.0), masked,
                            options_.vehicle_margin_px);
    }
    absl::StatusOr<Features> features = ExtractFeatures(view->gray, options_.features, view->mask);
    if (!features.ok()) return features.status();
    times.features_ms += MsSince(t);
    const char* kind = hypothesis.rectify ? "rectified" : "scaled";
    auto fail = [&](OrthoStatus status, int score, std::string reason) {
      out.attempts.push_back(absl::StrFormat("%s view at %.3f m/px%s: %s", kind, matching_gsd,
                                             hypothesis.upsampled ? " (ortho upsampled)" : "",
                                             reason));
      if (score > best.score) {
        best = {status,
                absl::StrFormat("%s (%s view at %.3f m/px, AGL %.0f m)", reason, kind,
                                matching_gsd, agl_h),
                score};
      }
    };
    if (static_cast<int>(reference.enu.size()) < options_.min_inliers) {
      fail(OrthoStatus::kTooFewFeatures, 0,
           absl::StrFormat("only %d map features near the prior", reference.enu.size()));
      continue;
    }
    if (static_cast<int>(features->keypoints.size()) < options_.min_inliers) {
      fail(OrthoStatus::kTooFewFeatures, 0,
           absl::StrFormat("only %d keyframe features", features->keypoints.size()));
      continue;
    }
    t = Clock::now();
    const cv::Mat query =
        MatchableDescriptors(features->descriptors, options_.features.detector, options_.root_sift);
    std::vector<cv::Point2f> view_px(features->keypoints.size());
    for (size_t i = 0; i < view_px.size(); ++i) view_px[i] = features->keypoints[i].pt;
    absl::StatusOr<std::vector<cv::DMatch>> matches;
    const bool guided = hypothesis.rectify && options_.guided_matching && yaw_trusted;
    const int min_inliers = guided ? options_.min_inliers_guided : options_.min_inliers;
    double guided_radius = 0, match_radius = 0;
    if (guided) {
      // Predicted ENU of each keyframe feature under the prior; candidates within the radius
      // the prior's position and attitude (tilt and heading) uncertainty allow.
      const double range = agl_h / cos_tilt;
      const double radius =
          std::max(options_.guided_min_radius_m,
                   3 * prior.horizontal_sigma_m +
                       3 * range * std::max(tilt_sigma_rad, yaw_sigma_rad));
      guided_radius = radius;
      std::vector<cv::Point2f> query_xy(view_px.size());
      for (size_t i = 0; i < view_px.size(); ++i) {
        const cv::Vec3d e = view->enu_from_view * cv::Vec3d(view_px[i].x, view_px[i].y, 1);
        query_xy[i] = cv::Point2f(static_cast<float>(e[0] - prior_en.x()),
                                  static_cast<float>(e[1] - prior_en.y()));
      }
      MatchOptions guided = matching;
      guided.ratio = options_.guided_ratio;
      match_radius = radius;
      if (radius > options_.recentre_radius_m) {
        // A coarse prior (faulty GNSS): the rectified view is right but shifted. Vote for the
        // shift, recentre the predictions and match within what the attitude alone allows.
        // Cells of 2 m, or two view pixels when coarser (a 2.6 km radius over 6 m pixels
        // would otherwise fill a 2,600-cell-wide histogram).
        const double cell = std::max(2.0, 2 * view->gsd_m);
        absl::StatusOr<TranslationVote> vote = VoteTranslation(
            query, query_xy, reference.descriptors, reference_xy, radius, 4, cell, matching);
        if (!vote.ok()) return vote.status();
        if (vote->votes >= min_inliers && vote->votes >= 1.5 * vote->runner_up_votes) {
          for (cv::Point2f& q : query_xy) q += vote->offset;
          match_radius =
              std::max(options_.guided_min_radius_m,
                       4.0 + 3 * range * std::max(tilt_sigma_rad, yaw_sigma_rad));
        }
      }
      matches = MatchDescriptorsGuided(query, query_xy, reference.descriptors, reference_xy,
                                       match_radius, guided);
    } else {
      matches = MatchDescriptors(query, reference.descriptors, matching);
    }
    if (!matches.ok()) return matches.status();
    std::stable_sort(
        matches->begin(), matches->end(),
        [](const cv::DMatch& a, const cv::DMatch& b) { return a.distance < b.distance; });
    times.matching_ms += MsSince(t);
    const int n_matches = static_cast<int>(matches->size());
    if (n_matches < min_inliers) {
      fail(OrthoStatus::kTooFewMatches, 1, absl::StrFormat("only %d matches", n_matches));
      continue;
    }
    // Model: grid pixels -> model pixels (rectified: view pixels; scaled: undistorted pixels
    // at the view's scale), full-resolution undistorted = model_to_image * model pixels.
    t = Clock::now();
    std::vector<cv::Point2f> matched_px(n_matches), grid_px(n_matches), model_px(n_matches);
    for (int i = 0; i < n_matches; ++i) {
      matched_px[i] = view_px[(*matches)[i].queryIdx];
      grid_px[i] = reference_px[(*matches)[i].trainIdx];
    }
    const std::vector<cv::Point2d> raw = view->RawPixels(matched_px, camera);
    cv::Matx33d image_from_model = view->UndistortedFromViewHomography();
    if (view->rectified) {
      model_px = matched_px;
    } else {
      const std::vector<cv::Point2d> undistorted = view->UndistortedPixels(matched_px, camera);
      const double sv = view->scale;
      for (int i = 0; i < n_matches; ++i) {
        model_px[i] = cv::Point2f(static_cast<float>(sv * (undistorted[i].x + 0.5) - 0.5),
                                  static_cast<float>(sv * (undistorted[i].y + 0.5) - 0.5));
      }
    }
    std::vector<uchar> inlier_mask;
    cv::Mat model;
    try {
      model = FitModel(grid_px, model_px, options_, &inlier_mask);
    } catch (const cv::Exception& e) {
      model = cv::Mat();
    }
    times.model_ms += MsSince(t);
    if (model.empty()) {
      fail(OrthoStatus::kModelFailed, 2, absl::StrFormat("no model from %d matches", n_matches));
      continue;
    }
    const int inliers = cv::countNonZero(inlier_mask);
    const double ratio = static_cast<double>(inliers) / n_matches;
    if (inliers < min_inliers) {
      fail(OrthoStatus::kTooFewInliers, 3 + inliers,
           absl::StrFormat("%d inliers of %d matches (need %d)", inliers, n_matches, min_inliers));
      continue;
    }
    // Evidence: how many inlier sets this large a wrong place would give by chance. Random
    // matches land within the matched points' hull (guided: within the match radius of their
    // prediction), so that is the background area.
    std::vector<cv::Point2f> hull;
    cv::convexHull(model_px, hull);
    double background_px2 = std::max(1.0, cv::contourArea(hull));
    if (guided && view->gsd_m > 0) {
      background_px2 = std::min(background_px2, M_PI * std::pow(match_radius / view->gsd_m, 2));
    }
    const int sample_size = options_.model == OrthoModel::kHomography ? 4 : 3;
    const double log_nfa =
        LogNfa(n_matches, inliers, sample_size, options_.ransac_threshold_px, background_px2);
    if (log_nfa > options_.max_log_nfa) {
      fail(OrthoStatus::kTooFewInliers, 3 + inliers,
           absl::StrFormat("%d inliers of %d matches are not significant (log10 NFA %.1f > %.1f)",
                           inliers, n_matches, log_nfa, options_.max_log_nfa));
      continue;
    }
    if (ratio < options_.min_inlier_ratio) {
      fail(OrthoStatus::kLowInlierRatio, 3 + inliers,
           absl::StrFormat("inlier ratio %.2f (%d of %d) below %.2f", ratio, inliers, n_matches,
                           options_.min_inlier_ratio));
      continue;
    }
    // Verification: conditioning, then edge correlation of the warped keyframe.
    t = Clock::now();
    const cv::Matx33d model_from_grid(model);
    const cv::Matx33d ground_from_image =
        grid.EnuFromPixel() * model_from_grid.inv() * image_from_model.inv();
    const std::optional<double> expected_gsd = agl ? std::optional<double>(kf_gsd) : std::nullopt;
    const GroundModelCheck check =
        CheckGroundModel(ground_from_image, cv::Size(camera.width, camera.height), expected_gsd,
                         options_.max_anisotropy, options_.max_scale_error);
    if (!check.ok) {
      times.verify_ms += MsSince(t);
      fail(OrthoStatus::kIllConditioned, 1000 + inliers, check.reason);
      continue;
    }
    const bool check_edges = !guided || options_.edge_check_guided;
    const double edge =
        ViewEdgeCorrelation(*tiles, box, ortho_gsd, grid.EnuFromPixel() * model_from_grid.inv(),
                            ground_from_image, camera, *view);
    times.verify_ms += MsSince(t);
    if (check_edges && edge < options_.min_edge_correlation) {
      fail(OrthoStatus::kLowEdgeCorrelation, 2000 + inliers,
           absl::StrFormat("edge correlation %.3f below %.3f (%d inliers)", edge,
                           options_.min_edge_correlation, inliers));
      continue;
    }

    // ---- Pose: PnP on the inliers' ground points (DEM heights, else flat ground).
    t = Clock::now();
    // Vehicles stand above the ground the ortho shows them on (and may have moved): their
    // inliers help the model but would bias the pose, so PnP leaves them out while enough
    // other points remain.
    auto on_vehicle = [&](const cv::Point2d& p) {
      const double m = options_.vehicle_margin_px;
      for (const DetectionBox& d : detections) {
        if (p.x >= d.x_min_px - m && p.x <= d.x_max_px + m && p.y >= d.y_min_px - m &&
            p.y <= d.y_max_px + m) {
          return true;
        }
      }
      return false;
    };
    // Ortho position of each match: the reference feature's, or (refinement) where dense local
    // alignment puts the keyframe point's content in the ortho.
    std::vector<Eigen::Vector2d> match_enu(n_matches);
    for (int i = 0; i < n_matches; ++i) match_enu[i] = reference.enu[(*matches)[i].trainIdx];
    std::optional<RefinedPoints> refined;
    if (options_.refine_points && view->rectified) {
      std::vector<cv::Point2f> inlier_view_px;
      std::vector<Eigen::Vector2d> inlier_enu;
      for (int i = 0; i < n_matches; ++i) {
        if (!inlier_mask[i]) continue;
        inlier_view_px.push_back(matched_px[i]);
        inlier_enu.push_back(match_enu[i]);
      }
      refined = RefineOrthoPositions(*tiles, box, *view,
                                     grid.EnuFromPixel() * model_from_grid.inv(), inlier_view_px,
                                     inlier_enu, options_.refinement);
    }
    auto ground_points = [&](bool use_refined, std::vector<cv::Point2d>* pixels,
                             std::vector<Eigen::Vector3d>* points,
                             std::vector<cv::Point2d>* vehicle_pixels,
                             std::vector<Eigen::Vector3d>* vehicle_points) {
      for (int i = 0, k = 0; i < n_matches; ++i) {
        if (!inlier_mask[i]) continue;
        const Eigen::Vector2d en = use_refined ? refined->enu[k] : match_enu[i];
        ++k;
        const Eigen::Vector3d point(en.x(), en.y(),
                                    terrain.UpAt(en.x(), en.y()).value_or(ground_up_prior));
        const bool vehicle = options_.exclude_vehicles_from_pose && on_vehicle(raw[i]);
        (vehicle ? vehicle_pixels : pixels)->push_back(raw[i]);
        (vehicle ? vehicle_points : points)->push_back(point);
      }
      if (static_cast<int>(pixels->size()) < options_.min_pose_points) {
        pixels->insert(pixels->end(), vehicle_pixels->begin(), vehicle_pixels->end());
        points->insert(points->end(), vehicle_points->begin(), vehicle_points->end());
      }
    };
    std::vector<cv::Point2d> pixels;
    std::vector<Eigen::Vector3d> points;
    std::vector<cv::Point2d> vehicle_pixels;
    std::vector<Eigen::Vector3d> vehicle_points;
    ground_points(false, &pixels, &points, &vehicle_pixels, &vehicle_points);
    GroundPoseOptions pose_options;
    pose_options.min_sigma_px = options_.min_reprojection_sigma_px;
    pose_options.min_points = std::min(options_.min_pose_points, static_cast<int>(pixels.size()));
    if (prior.enu_from_cam && options_.use_attitude_prior_in_pose) {
      pose_options.prior_enu_from_cam = *prior.enu_from_cam;
      pose_options.prior_sigma_rad = tilt_sigma_rad;
      pose_options.prior_yaw_sigma_rad = yaw_known ? yaw_sigma_rad : M_PI;
    }
    const double image_px_per_model_px = view->rectified ? view->gsd_m / kf_gsd : 1.0 / view->scale;
    pose_options.outlier_threshold_px =
        std::max(2.0, options_.ransac_threshold_px * image_px_per_model_px);
    absl::StatusOr<GroundPose> pose = EstimateGroundPose(pixels, points, camera, pose_options);
    if (!pose.ok() && !vehicle_pixels.empty() &&
        static_cast<int>(pixels.size()) >= options_.min_pose_points) {
      // Too few non-vehicle points fit: fall back to every inlier.
      pixels.insert(pixels.end(), vehicle_pixels.begin(), vehicle_pixels.end());
      points.insert(points.end(), vehicle_points.begin(), vehicle_points.end());
      pose_options.min_points = std::min(options_.min_pose_points, static_cast<int>(pixels.size()));
      pose = EstimateGroundPose(pixels, points, camera, pose_options);
    }
    bool used_refined = false;
    if (pose.ok() && refined && refined->refined_count >= options_.min_pose_points) {
      // The refined correspondences, kept only when they fit the camera better.
      std::vector<cv::Point2d> r_pixels, r_vehicle_pixels;
      std::vector<Eigen::Vector3d> r_points, r_vehicle_points;
      ground_points(true, &r_pixels, &r_points, &r_vehicle_pixels, &r_vehicle_points);
      GroundPoseOptions r_options = pose_options;
      r_options.min_points = std::min(options_.min_pose_points, static_cast<int>(r_pixels.size()));
      absl::StatusOr<GroundPose> r_pose = EstimateGroundPose(r_pixels, r_points, camera, r_options);
      if (r_pose.ok() && r_pose->rms_px < pose->rms_px &&
          r_pose->inliers.size() + 2 >= pose->inliers.size()) {
        pose = std::move(r_pose);
        pixels = std::move(r_pixels);
        points = std::move(r_points);
        used_refined = true;
      }
    }
    const cv::Vec3d centre =
        ground_from_image * cv::Vec3d(camera.width / 2.0, camera.height / 2.0, 1);
    const double centre_up =
        terrain.UpAt(centre[0] / centre[2], centre[1] / centre[2]).value_or(ground_up_prior);
    double surface_lift = 0;
    // Only a pose that already stands above the ground is lifted: the lift must not turn a
    // registration refused below (camera under the ground, typically a wrong place) into one
    // that passes.
    if (pose.ok() && prior.height_known && options_.raised_surface_sigmas > 0 &&
        pose->enu_from_cam.translation.z() >= centre_up + 0.5) {
      // Raised surface: inliers on roofs (a terrain-only DEM) put the camera too low by the
      // roof's height; lifted by the difference, the same rays fit with the prior's height.
      const double prior_sigma = prior.vertical_sigma_m > 0 ? prior.vertical_sigma_m
                                                            : 2 * prior.horizontal_sigma_m;
      const double combined = std::sqrt(prior_sigma * prior_sigma + pose->covariance(2, 2));
      const double below = prior.position_in_enu.z() - pose->enu_from_cam.translation.z();
      if (below > std::max(options_.raised_surface_min_m,
                           options_.raised_surface_sigmas * combined)) {
        std::vector<Eigen::Vector3d> lifted = points;
        for (Eigen::Vector3d& p : lifted) p.z() += below;
        absl::StatusOr<GroundPose> l_pose = EstimateGroundPose(pixels, lifted, camera, pose_options);
        if (l_pose.ok() && l_pose->rms_px <= 1.5 * pose->rms_px + 0.5 &&
            l_pose->inliers.size() + 2 >= pose->inliers.size()) {
          l_pose->covariance(2, 2) += prior_sigma * prior_sigma;
          pose = std::move(l_pose);
          points = std::move(lifted);
          surface_lift = below;
        }
      }
    }
    times.pose_ms += MsSince(t);
    if (!pose.ok() || pose->enu_from_cam.translation.z() < centre_up + 0.5) {
      fail(OrthoStatus::kPoseFailed, 3000 + inliers,
           pose.ok() ? std::string("PnP puts the camera below the ground")
                     : std::string(pose.status().message()));
      continue;
    }
    if (guided) {
      const double offset = (pose->enu_from_cam.translation.head<2>() - prior_en).norm();
      if (offset > guided_radius) {
        fail(OrthoStatus::kPoseFailed, 3000 + inliers,
             absl::StrFormat("pose %.1f m from the prior, beyond the guided radius %.1f m", offset,
                             guided_radius));
        continue;
      }
    }
    if (prior.enu_from_cam) {
      // Tilt and heading separately: the heading only when the prior claims to know it.
      Eigen::Vector2d tilt;
      double yaw = 0;
      SplitTiltYaw(pose->enu_from_cam.rotation, *prior.enu_from_cam, &tilt, &yaw);
      const double tilt_deg = tilt.norm() * 180 / M_PI, yaw_deg = std::abs(yaw) * 180 / M_PI;
      const double tilt_allowed =
          std::max(options_.max_attitude_deviation_deg, 6 * prior.attitude_sigma_deg);
      const double yaw_allowed = std::max(options_.max_attitude_deviation_deg, 6 * yaw_sigma_deg);
      if (tilt_deg > tilt_allowed || (yaw_known && yaw_deg > yaw_allowed)) {
        fail(OrthoStatus::kPoseFailed, 3000 + inliers,
             absl::StrFormat("pose disagrees with the attitude prior: tilt %.1f deg (<= %.1f), "
                             "heading %.1f deg (<= %.1f%s)",
                             tilt_deg, tilt_allowed, yaw_deg, yaw_allowed,
                             yaw_known ? "" : ", unknown"));
        continue;
      }
    }
    out.success = true;
    out.status = OrthoStatus::kOk;
    out.enu_from_cam = pose->enu_from_cam;
    out.covariance = pose->covariance;
    // The ortho's own error moves every ground point together, so it does not average out over
    // the inliers: added to the horizontal position (and to nothing else).
    const double map_variance = std::pow(options_.ortho_georeference_sigma_m, 2) +
                                std::pow(options_.ortho_gsd_sigma_fraction * ortho_gsd, 2);
    out.covariance(0, 0) += map_variance;
    out.covariance(1, 1) += map_variance;
    out.matches = n_matches;
    out.inliers = inliers;
    out.pose_inliers = static_cast<int>(pose->inliers.size());
    out.inlier_ratio = ratio;
    out.log_nfa = log_nfa;
    out.working_gsd_m = view->rectified ? view->gsd_m : kf_gsd / view->scale;
    out.ortho_upsampled = hypothesis.upsampled;
    out.edge_correlation = edge;
    out.reprojection_rms_px = pose->rms_px;
    out.refined_points = used_refined ? refined->refined_count : 0;
    out.surface_lift_m = surface_lift;
    out.ground_from_image = ground_from_image;
    out.ground_up_m = centre_up;
    out.keyframe_gsd_m = check.gsd_m;
    for (int i : pose->inliers) {
      out.inlier_pixels.push_back(pixels[i]);
      out.inlier_points_enu.push_back(points[i]);
    }
    out.reason = absl::StrFormat(
        "registered: %d/%d inliers (log10 NFA %.0f), edge correlation %.2f, reprojection %.2f px, "
        "%d tiles, %s view at %.3f m/px%s%s",
        inliers, n_matches, log_nfa, edge, pose->rms_px, out.tiles_used, kind, out.working_gsd_m,
        hypothesis.upsampled ? " (ortho upsampled)" : "",
        surface_lift > 0
            ? absl::StrFormat("; inliers %.1f m above the DEM (roofs, or another vertical "
                              "datum): height from the prior",
                              surface_lift)
            : std::string());
    times.total_ms = MsSince(start);
    return out;
  }
  out.status = best.status;
  out.reason = best.reason;
  times.total_ms = MsSince(start);
  return out;
}

}  // namespace geoloc
