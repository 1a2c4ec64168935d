// Seed 002's markers experiment as a synthetic run (see marker_seed_scenario_test_util.h).
#include "engine/localization/markers/marker_seed_scenario_test_util.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "engine/localization/markers/ground_plane_scale.h"
#include "engine/localization/markers/line_convergence.h"
#include "engine/localization/markers/marker_frames.h"
#include "engine/localization/markers/marker_point_fusion.h"
#include "engine/localization/markers/marker_scene_test_util.h"
#include "engine/localization/markers/plane_alignment.h"
#include "engine/localization/markers/vo_path_correction.h"

namespace geoloc::testing {
namespace {

constexpr double kDeg = M_PI / 180;
constexpr int kOriginId = 0, kTargetId = 1;

Eigen::Quaterniond SmallRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

// world_from_cam looking along horizontal `heading` (unit, world xy), pitched down.
Eigen::Quaterniond CameraAttitude(const Eigen::Vector3d& heading, double pitch_down_rad) {
  const Eigen::Vector3d forward =
      (std::cos(pitch_down_rad) * heading - std::sin(pitch_down_rad) * Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d m;
  m << right, down, forward;
  return Eigen::Quaterniond(m);
}

// Chordal mean of rotations, then again without those > 10 degrees off (mirror PnP solutions).
Eigen::Quaterniond RobustMeanRotation(const std::vector<Eigen::Quaterniond>& rotations) {
  auto mean_of = [](const std::vector<Eigen::Quaterniond>& rs) {
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (const auto& r : rs) sum += r.toRotationMatrix();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
    if (r.determinant() < 0) {
      Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
      d(2, 2) = -1;
      r = svd.matrixU() * d * svd.matrixV().transpose();
    }
    return Eigen::Quaterniond(r);
  };
  Eigen::Quaterniond mean = mean_of(rotations);
  for (int round = 0; round < 2; ++round) {
    std::vector<Eigen::Quaterniond> kept;
    for (const auto& r : rotations) {
      if (r.angularDistance(mean) < 10 * kDeg) kept.push_back(r);
    }
    if (kept.empty()) break;
    mean = mean_of(kept);
  }
  return mean;
}

}  // namespace

Eigen::Vector3d SeedTargetTruth() { return Eigen::Vector3d(0.532, 15.70, 0); }

MarkerDetectorOptions SeedDetectorOptions() {
  MarkerDetectorOptions options;
  options.dictionary = "DICT_4X4_50";
  options.size_m_by_id = {{kOriginId, 0.20}, {kTargetId, 0.20}};
  return options;
}

SeedRunResult RunSeedScenario(const SeedScenarioOptions& options, const MarkerDetector& detector) {
  SeedRunResult result;
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uniform(0, 1);
  const CameraModel camera = SyntheticCamera640(500);
  const auto dictionary = MarkerDictionaryByName("DICT_4X4_50");
  if (!dictionary.ok()) return {false, "dictionary"};

  // The floor: z = A sin(2 pi y / L1 + p1) + x tan(B) sin(2 pi y / L2 + p2) (own stream).
  std::mt19937_64 terrain_rng(options.seed * 613 + 17);
  const double l1 = 20 + 20 * uniform(terrain_rng), p1 = 2 * M_PI * uniform(terrain_rng);
  const double l2 = 20 + 20 * uniform(terrain_rng), p2 = 2 * M_PI * uniform(terrain_rng);
  const double undulation = options.floor_undulation_m, cross = std::tan(options.floor_cross_slope_deg * kDeg);
  auto floor_z = [&](double x, double y) {
    return undulation * std::sin(2 * M_PI * y / l1 + p1) + x * cross * std::sin(2 * M_PI * y / l2 + p2);
  };
  auto floor_tilt = [&](double x, double y) {  // rotation taking +z onto the floor normal there
    const double dzdx = cross * std::sin(2 * M_PI * y / l2 + p2);
    const double dzdy = undulation * 2 * M_PI / l1 * std::cos(2 * M_PI * y / l1 + p1) +
                        x * cross * 2 * M_PI / l2 * std::cos(2 * M_PI * y / l2 + p2);
    return Eigen::Quaterniond(NormalAlignmentRotation(Eigen::Vector3d::UnitZ(), Eigen::Vector3d(-dzdx, -dzdy, 1)));
  };
  // Markers flat on the floor: the origin at the world's xy origin, the target with some yaw.
  std::vector<SyntheticMarker> markers(2);
  markers[0].id = kOriginId;
  markers[1].id = kTargetId;
  const Eigen::Vector3d target_xy = SeedTargetTruth();
  markers[0].world_from_marker = Rigid3d(floor_tilt(0, 0), Eigen::Vector3d(0, 0, floor_z(0, 0)));
  markers[1].world_from_marker =
      Rigid3d(floor_tilt(target_xy.x(), target_xy.y()) * SmallRotation(Eigen::Vector3d(0, 0, 0.3)),
              Eigen::Vector3d(target_xy.x(), target_xy.y(), floor_z(target_xy.x(), target_xy.y())));
  // The target in the origin marker's frame (SeedTargetTruth() on a planar floor).
  const Eigen::Vector3d truth = markers[0].world_from_marker.Inverse() * markers[1].world_from_marker.translation;

  // True keyframes along the right angle: north along x = -offset from y = -3 to y = 18, then
  // east to x = 6.
  const double pitch = (options.look_at_floor ? options.floor_pitch_deg : options.horizon_pitch_deg) * kDeg;
  const double x0 = -options.lateral_offset_m;
  // Slow height wander (own stream: the other draws do not move with it).
  std::mt19937_64 height_rng(options.seed * 7919 + 3);
  const double wander_wavelength = 6 + 6 * uniform(height_rng);
  const double wander_phase = 2 * M_PI * uniform(height_rng);
  double walked = 0;
  std::vector<Rigid3d> world_from_cam;
  auto add_leg = [&](const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
    const Eigen::Vector2d d = to - from;
    const int steps = static_cast<int>(d.norm() / options.step_m);
    const Eigen::Vector3d heading(d.x() / d.norm(), d.y() / d.norm(), 0);
    for (int i = 0; i < steps; ++i) {
      const Eigen::Vector2d p = from + d * (static_cast<double>(i) / steps);
      const Eigen::Vector3d jitter(gauss(rng), gauss(rng), gauss(rng));
      const Eigen::Quaterniond attitude =
          SmallRotation(jitter * options.attitude_jitter_deg * kDeg) * CameraAttitude(heading, pitch);
      const double wander =
          options.height_wander_m * std::sin(2 * M_PI * walked / wander_wavelength + wander_phase);
      world_from_cam.emplace_back(attitude.normalized(),
                                  Eigen::Vector3d(p.x(), p.y(), floor_z(p.x(), p.y()) + options.height_m + 0.03 * gauss(rng) + wander));
      walked += d.norm() / steps;
    }
  };
  add_leg({x0, -3.0}, {x0, 18.0});
  add_leg({x0, 18.0}, {6.0, 18.0});

  // VO: relative motions with random-walk errors, under an unknown similarity.
  double scale_walk = options.vo_scale_walk, rotation_walk_deg = options.vo_rotation_walk_deg;
  if (options.depth_dependent_vo_noise) {
    const double depth = options.height_m / std::sin(pitch);
    scale_walk *= depth / options.vo_reference_depth_m;
    rotation_walk_deg *= options.vo_reference_depth_m / depth;
  }
  const Sim3d vo_from_world(0.2 + 0.8 * uniform(rng),
                            SmallRotation(Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng))),
                            Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)));
  std::vector<Rigid3d> drifted = {world_from_cam[0]};
  double log_scale = 0;
  std::vector<double> true_log_scale = {0.0}, step_length = {0.0};  // per keyframe step
  for (size_t k = 1; k < world_from_cam.size(); ++k) {
    const Rigid3d step = world_from_cam[k - 1].Inverse() * world_from_cam[k];
    log_scale += scale_walk * gauss(rng);
    const double len = step.translation.norm();
    true_log_scale.push_back(log_scale);
    step_length.push_back(len);
    Rigid3d noisy = step;
    noisy.translation = std::exp(log_scale) * step.translation +
                        options.vo_translation_noise * len * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    noisy.rotation = (step.rotation * SmallRotation(rotation_walk_deg * kDeg *
                                                    Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng))))
                         .normalized();
    drifted.push_back(drifted.back() * noisy);
  }
  std::vector<Rigid3d> vo_from_cam;
  for (const Rigid3d& d : drifted) vo_from_cam.push_back(vo_from_world.TransformPose(d));

  // The VO's floor map points seen from each keyframe (ground_plane_scale only; own stream),
  // in the VO frame at that keyframe's drift and local scale (VO units per metre
  // vo_from_world.scale * exp(true_log_scale[k])).
  std::vector<std::vector<Eigen::Vector3d>> floor_points;
  if (options.ground_plane_scale || options.ground_plane_tilt) {
    std::mt19937_64 floor_rng(options.seed * 104729 + 11);
    std::uniform_real_distribution<double> pixel_u(0, camera.width), pixel_v(0, camera.height);
    std::uniform_real_distribution<double> clutter_height(0.05, 1.0);
    std::normal_distribution<double> floor_gauss(0, 1);  // not `gauss`: it caches a draw
    floor_points.resize(world_from_cam.size());
    for (size_t k = 0; k < world_from_cam.size(); ++k) {
      const Eigen::Vector3d c = world_from_cam[k].translation;
      const double vo_per_metre = vo_from_world.scale * std::exp(true_log_scale[k]);
      const Rigid3d cam_from_world = world_from_cam[k].Inverse();
      for (int i = 0; i < options.floor_features_per_keyframe; ++i) {
        const Eigen::Vector3d ray_cam((pixel_u(floor_rng) - camera.K(0, 2)) / camera.K(0, 0),
                                      (pixel_v(floor_rng) - camera.K(1, 2)) / camera.K(1, 1), 1);
        const Eigen::Vector3d ray = (world_from_cam[k].rotation * ray_cam).normalized();
        const bool is_clutter = uniform(floor_rng) < options.floor_clutter_fraction;
        const double h = is_clutter ? clutter_height(floor_rng) : 0.0;
        if (ray.z() > -0.02) continue;  // above the horizon
        double d = 0;  // where the ray meets the floor (+ h): fixed-point iterations
        Eigen::Vector3d hit = c;
        for (int it = 0; it < 4; ++it) {
          d = (floor_z(hit.x(), hit.y()) + h - c.z()) / ray.z();
          hit = c + std::max(0.0, d) * ray;
        }
        if (!(d > 0.2)) continue;  // clutter at camera height
        if (d > options.floor_max_distance_m) continue;
        const double depth_sigma = options.floor_depth_noise_per_m * d * d;
        const Eigen::Vector3d across = ray.unitOrthogonal();
        const Eigen::Vector3d across2 = ray.cross(across);
        const Eigen::Vector3d p = c + (d + depth_sigma * floor_gauss(floor_rng)) * ray +
                                  0.001 * d * (floor_gauss(floor_rng) * across + floor_gauss(floor_rng) * across2);
        floor_points[k].push_back(vo_from_cam[k] * (vo_per_metre * (cam_from_world * p)));
      }
    }
  }

  // Render + detect where a marker is near and in front; rays in VO.
  const cv::Mat background = MakeTexturedBackground({640, 480}, options.seed * 7 + 1);
  std::vector<Ray> rays[2];
  std::vector<std::pair<int, MarkerDetection>> detections[2];  // keyframe, detection
  for (size_t k = 0; k < world_from_cam.size(); ++k) {
    const Rigid3d cam_from_world = world_from_cam[k].Inverse();
    bool near = false;
    for (const SyntheticMarker& m : markers) {
      const Eigen::Vector3d c = cam_from_world * m.world_from_marker.translation;
      if (c.z() < 0.2 || c.norm() > options.max_range_m) continue;
      const double u = camera.K(0, 0) * c.x() / c.z() + camera.K(0, 2);
      const double v = camera.K(1, 1) * c.y() / c.z() + camera.K(1, 2);
      near |= u > 0 && v > 0 && u < camera.width && v < camera.height;
    }
    if (!near) continue;
    MarkerRenderOptions render;
    render.seed = options.seed * 100003 + k;
    const cv::Mat image = RenderMarkers(background, camera, cam_from_world, markers, *dictionary, render);
    ++result.rendered_frames;
    auto found = detector.Detect(image, camera);
    if (!found.ok()) return {false, std::string(found.status().message())};
    for (const MarkerDetection& d : *found) {
      if ((d.marker_id != kOriginId && d.marker_id != kTargetId) || !d.has_pose) continue;
      const int which = d.marker_id == kOriginId ? 0 : 1;
      Ray ray;
      ray.origin = vo_from_cam[k].translation;
      ray.direction = vo_from_cam[k].rotation * d.pose.cam_from_marker.translation;
      rays[which].push_back(ray);
      detections[which].emplace_back(static_cast<int>(k), d);
    }
  }
  if (!detections[0].empty() && !detections[1].empty()) {
    int last_origin = 0, first_target = static_cast<int>(world_from_cam.size()) - 1;
    for (const auto& [k, d] : detections[0]) last_origin = std::max(last_origin, k);
    for (const auto& [k, d] : detections[1]) first_target = std::min(first_target, k);
    if (first_target > last_origin) {
      result.gap_keyframes = first_target - last_origin;
      const double a = true_log_scale[last_origin], b = true_log_scale[first_target];
      for (int k = last_origin + 1; k <= first_target; ++k) {
        const double t = static_cast<double>(k - last_origin) / (first_target - last_origin);
        result.bridge_error_m += step_length[k] * (std::exp(true_log_scale[k] - ((1 - t) * a + t * b)) - 1);
      }
    }
  }
  result.origin_rays = static_cast<int>(rays[0].size());
  result.target_rays = static_cast<int>(rays[1].size());

  // Multiple line convergence per marker.
  Eigen::Vector3d marker_vo[2];
  for (int which = 0; which < 2; ++which) {
    LineConvergenceOptions lc;
    lc.seed = options.seed + which;
    auto converged = ConvergeRays(rays[which], lc);
    if (!converged.ok()) {
      result.reason = std::string(which == 0 ? "origin: " : "target: ") + std::string(converged.status().message());
      return result;
    }
    marker_vo[which] = converged->point;
    (which == 0 ? result.origin_baseline_deg : result.target_baseline_deg) =
        converged->max_baseline_angle_rad / kDeg;
  }

  // Scale samples: each metric detection's PnP range over its VO range.
  std::vector<ScaleSample> scale_samples[2];
  int closest[2] = {-1, -1};  // keyframe of each marker's nearest detection
  double log_scale_sum = 0;
  for (int which = 0; which < 2; ++which) {
    std::vector<double> ratios;
    double best_range = 1e30;
    for (const auto& [k, d] : detections[which]) {
      auto r = VoScaleFromDetection(d, vo_from_cam[k], marker_vo[which]);
      if (!r.ok()) continue;
      ratios.push_back(*r);
      scale_samples[which].push_back({k, *r});
      const double range = d.pose.cam_from_marker.translation.norm();
      if (range < best_range) best_range = range, closest[which] = k;
    }
    auto marker_scale = RobustVoScale(ratios);
    if (!marker_scale.ok()) return {false, "scale: " + std::string(marker_scale.status().message())};
    log_scale_sum += std::log(marker_scale->metres_per_vo_unit);
  }
  // The seed's form: one VO scale, the geometric mean of the robust scales at both markers.
  const double one_scale = std::exp(log_scale_sum / 2);

  // Map points around a marker: floor points seen from the keyframe nearest it, plus clutter,
  // in the VO frame (with that keyframe's drift).
  std::uniform_real_distribution<double> disc(-1.5, 1.5), clutter(0.05, 0.6);
  auto map_points_around = [&](const Eigen::Vector3d& centre_world) {
    size_t nearest = 0;
    for (size_t k = 0; k < world_from_cam.size(); ++k) {
      if ((world_from_cam[k].translation - centre_world).norm() <
          (world_from_cam[nearest].translation - centre_world).norm()) {
        nearest = k;
      }
    }
    const Rigid3d drift_from_world = drifted[nearest] * world_from_cam[nearest].Inverse();
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < 400; ++i) {
      Eigen::Vector3d p(centre_world.x() + disc(rng), centre_world.y() + disc(rng), 0);
      p.z() = floor_z(p.x(), p.y()) + (i % 5 == 0 ? clutter(rng) : 0.0);
      p += options.map_point_noise_m * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      points.push_back(vo_from_world * (drift_from_world * p));
    }
    return points;
  };
  const std::vector<Eigen::Vector3d> origin_points = map_points_around(Eigen::Vector3d::Zero());
  const std::vector<Eigen::Vector3d> target_points = map_points_around(SeedTargetTruth());

  // Origin orientation: robust mean of vo_R_cam * cam_R_marker, then plane alignment on the map
  // points around it.
  std::vector<Eigen::Quaterniond> orientations;
  for (const auto& [k, d] : detections[0]) {
    orientations.push_back(vo_from_cam[k].rotation * d.pose.cam_from_marker.rotation);
  }
  const Rigid3d vo_from_origin(RobustMeanRotation(orientations), marker_vo[0]);
  const double origin_scale = RobustVoScale([&] {
    std::vector<double> r;
    for (const ScaleSample& s : scale_samples[0]) r.push_back(s.metres_per_vo_unit);
    return r;
  }())->metres_per_vo_unit;
  PlaneAlignmentOptions pa;
  pa.radius = 1.0 / origin_scale;
  pa.plane.inlier_threshold = 0.02 / origin_scale;
  pa.plane.seed = options.seed;
  auto aligned = AlignMarkerToPlane(vo_from_origin, origin_points, pa);
  if (!aligned.ok()) return {false, "plane: " + std::string(aligned.status().message())};
  result.plane_correction_deg = aligned->correction_deg;

  if (!options.correct_vo_path) {
    result.scale_error = one_scale * vo_from_world.scale - 1;
    auto local_from_vo = LocalFromVo(aligned->frame_from_marker, one_scale);
    if (!local_from_vo.ok()) return {false, std::string(local_from_vo.status().message())};
    result.target_local = *local_from_vo * marker_vo[1];
  } else {
    // Tilt drift at the target: the floor around it against the origin's floor.
    const Eigen::Vector3d origin_normal = aligned->plane.normal;
    std::vector<Eigen::Vector3d> near_target;
    const double target_scale = RobustVoScale([&] {
      std::vector<double> r;
      for (const ScaleSample& s : scale_samples[1]) r.push_back(s.metres_per_vo_unit);
      return r;
    }())->metres_per_vo_unit;
    for (const Eigen::Vector3d& p : target_points) {
      if ((p - marker_vo[1]).norm() <= 1.0 / target_scale) near_target.push_back(p);
    }
    PlaneFitOptions fit;
    fit.inlier_threshold = 0.02 / target_scale;
    fit.seed = options.seed + 7;
    auto target_plane = FitPlaneRansac(near_target, fit);
    if (!target_plane.ok()) return {false, "target plane: " + std::string(target_plane.status().message())};
    Eigen::Vector3d target_normal = target_plane->normal;
    if (target_normal.dot(origin_normal) < 0) target_normal = -target_normal;
    const Eigen::Quaterniond tilt(NormalAlignmentRotation(target_normal, origin_normal));
    result.target_tilt_deg = tilt.angularDistance(Eigen::Quaterniond::Identity()) / kDeg;
    // Scale knots: per marker, lambda of the metric-detection fusion (PnP depth + VO path) at
    // the mean keyframe of its detections.
    std::vector<ScaleSample> knots;
    std::vector<LogScaleObservation> observations;
    for (int which = 0; which < 2; ++which) {
      std::vector<MetricDetection> metric;
      double mean_k = 0;
      for (const auto& [k, d] : detections[which]) {
        metric.push_back({vo_from_cam[k], d.pose.cam_from_marker.translation,
                          d.pose.covariance.topLeftCorner<3, 3>()});
        mean_k += k;
      }
      MarkerPointFusionOptions fo;
      fo.vo_sigma = 0.01 / (which == 0 ? origin_scale : target_scale);
      auto fused = FuseMarkerDetections(metric, fo);
      if (!fused.ok()) return {false, "fusion: " + std::string(fused.status().message())};
      knots.push_back({static_cast<int>(std::lround(mean_k / metric.size())), 1 / fused->vo_per_metre});
      // Every detection's scale: PnP range over the VO range to the fused marker point.
      for (size_t i = 0; i < metric.size(); ++i) {
        if (!fused->inliers[i]) continue;
        const Eigen::Vector3d& t = metric[i].marker_in_cam;
        const double range = t.norm();
        const double vo_range = (fused->point - metric[i].vo_from_cam.translation).norm();
        if (!(range > 0) || !(vo_range > 0)) continue;
        const Eigen::Vector3d u = t / range;
        const double rel2 = u.dot(metric[i].covariance * u) / (range * range) +
                            std::pow(fo.vo_sigma / vo_range, 2);
        observations.push_back({detections[which][i].first, std::log(range / vo_range), std::sqrt(rel2)});
      }
    }
    if (options.oracle_knot_scale) {  // diagnostic: the true scale at the knots
      for (ScaleSample& knot : knots) {
        knot.metres_per_vo_unit = 1 / (vo_from_world.scale * std::exp(true_log_scale[knot.keyframe]));
      }
    }
    std::vector<LogScaleObservation> ground_observations;
    double reference_height = 0;
    std::vector<TiltAnchor> tilts = {{closest[0], Eigen::Quaterniond::Identity()}, {closest[1], tilt}};
    if (options.ground_plane_scale || options.ground_plane_tilt) {
      // The floor under every keyframe, then the metric camera height at every detection (the
      // PnP centre along that keyframe's floor normal, in the camera), its median the reference.
      GroundPlaneScaleOptions go;
      go.height_sigma_m = options.ground_height_state
                              ? options.ground_height_white_sigma_m
                              : std::hypot(options.ground_height_white_sigma_m, options.ground_height_sigma_m);
      std::vector<std::pair<int, GroundHeight>> ground;
      std::vector<int> ground_index(vo_from_cam.size(), -1);
      for (size_t k = 0; k < vo_from_cam.size(); ++k) {
        go.seed = options.seed * 1000 + k;
        auto g = MeasureGroundHeight(vo_from_cam[k].translation, floor_points[k], origin_normal, one_scale, go);
        if (!g.ok()) continue;
        ground_index[k] = static_cast<int>(ground.size());
        ground.emplace_back(static_cast<int>(k), *g);
      }
      std::vector<double> heights;
      for (int which = 0; which < 2; ++which) {
        for (const auto& [k, d] : detections[which]) {
          const Eigen::Vector3d normal_vo = ground_index[k] >= 0 ? ground[ground_index[k]].second.normal : origin_normal;
          auto h = MetricCameraHeight(d.pose.cam_from_marker.translation, vo_from_cam[k].rotation.inverse() * normal_vo);
          if (h.ok()) heights.push_back(*h);
        }
      }
      if (heights.empty()) return {false, "ground plane: no metric camera height"};
      std::sort(heights.begin(), heights.end());
      reference_height = heights[heights.size() / 2];
      result.reference_height_error_m = reference_height - options.height_m;
      result.ground_keyframes = static_cast<int>(ground.size());
      if (options.ground_plane_scale) {
        for (const auto& [k, g] : ground) {
          auto o = GroundPlaneLogScale(k, g, reference_height, go);
          if (o.ok()) ground_observations.push_back(*o);
        }
      }
      if (options.ground_plane_tilt) {
        // Per tilt component: the floor normals of every keyframe, the origin's (zero) and the
        // target plane's, smoothed as a random walk.
        const double flatness = options.floor_flatness_deg * kDeg;
        std::vector<LogScaleObservation> tilt_observations[2];
        auto add_tilt = [&](int k, const Eigen::Vector2d& w, double sigma) {
          for (int c = 0; c < 2; ++c) tilt_observations[c].push_back({k, w[c], sigma});
        };
        std::vector<Eigen::Vector3d> near_origin_points;  // as AlignMarkerToPlane selects them
        for (const Eigen::Vector3d& p : origin_points) {
          if (p.allFinite() && (p - marker_vo[0]).norm() <= pa.radius) near_origin_points.push_back(p);
        }
        add_tilt(closest[0], Eigen::Vector2d::Zero(),
                 std::hypot(PlaneSigmas(near_origin_points, aligned->plane, marker_vo[0]).normal_rad, 0.01 * kDeg));
        add_tilt(closest[1], FloorTiltVector(target_normal, origin_normal),
                 std::hypot(PlaneSigmas(near_target, *target_plane, marker_vo[1]).normal_rad, flatness));
        for (const auto& [k, g] : ground) {
          add_tilt(k, FloorTiltVector(g.normal, origin_normal), std::hypot(g.normal_sigma_rad, flatness));
        }
        LogScaleSmootherOptions to;
        to.walk_sigma = options.estimator_rotation_walk_deg * kDeg;
        std::vector<double> smoothed_tilt[2];
        for (int c = 0; c < 2; ++c) {
          auto sm = SmoothLogScale(static_cast<int>(vo_from_cam.size()), tilt_observations[c], to);
          if (!sm.ok()) return {false, "tilt smoother: " + std::string(sm.status().message())};
          smoothed_tilt[c] = *std::move(sm);
        }
        tilts.clear();
        for (size_t k = 0; k < vo_from_cam.size(); ++k) {
          tilts.push_back({static_cast<int>(k), FloorTiltRotation(Eigen::Vector2d(smoothed_tilt[0][k], smoothed_tilt[1][k]),
                                                                  origin_normal)});
        }
      }
    }
    VoPathCorrectionOptions path_options;
    if (options.smooth_scale || options.ground_plane_scale) {
      absl::StatusOr<std::vector<double>> smoothed;
      if (options.ground_plane_scale && options.ground_height_state) {
        GroundScaleSmootherOptions so;
        so.walk_sigma = options.estimator_scale_walk;
        so.height_sigma = options.ground_height_sigma_m / reference_height;
        so.height_correlation_keyframes = options.ground_height_correlation_m / options.step_m;
        auto joint = SmoothLogScaleWithGroundHeight(static_cast<int>(vo_from_cam.size()), observations,
                                                    ground_observations, so);
        if (joint.ok()) smoothed = std::move(joint->log_scale); else smoothed = joint.status();
      } else {
        observations.insert(observations.end(), ground_observations.begin(), ground_observations.end());
        LogScaleSmootherOptions so;
        so.walk_sigma = options.estimator_scale_walk;
        smoothed = SmoothLogScale(static_cast<int>(vo_from_cam.size()), observations, so);
      }
      if (!smoothed.ok()) return {false, "scale smoother: " + std::string(smoothed.status().message())};
      knots.clear();
      for (size_t k = 0; k < smoothed->size(); ++k) knots.push_back({static_cast<int>(k), std::exp((*smoothed)[k])});
      path_options.scale_half_window = 0;
    }
    auto corrected = CorrectVoPath(vo_from_cam, closest[0], knots, tilts, path_options);
    if (!corrected.ok()) return {false, "path: " + std::string(corrected.status().message())};
    result.scale_error = corrected->anchor_scale * vo_from_world.scale - 1;
    if (result.gap_keyframes > 0) {  // diagnostic: the estimated log scale's error over the gap
      int last_origin = 0;
      for (const auto& [k, d] : detections[0]) last_origin = std::max(last_origin, k);
      double sum2 = 0;
      for (int k = last_origin; k <= last_origin + result.gap_keyframes; ++k) {
        const double truth = -std::log(vo_from_world.scale) - true_log_scale[k];
        sum2 += std::pow(std::log(corrected->metres_per_vo_unit[k]) - truth, 2);
      }
      result.gap_log_scale_rms = std::sqrt(sum2 / (result.gap_keyframes + 1));
    }
    // Both markers again, from the corrected (metric) cameras: the covariance-weighted mean.
    Eigen::Vector3d marker_metric[2];
    for (int which = 0; which < 2; ++which) {
      std::vector<MetricDetection> metric;
      for (const auto& [k, d] : detections[which]) {
        metric.push_back({corrected->metric_from_cam[k], d.pose.cam_from_marker.translation,
                          d.pose.covariance.topLeftCorner<3, 3>()});
      }
      MarkerPointFusionOptions fo;
      fo.estimate_scale = false;
      auto fused = FuseMarkerDetections(metric, fo);
      if (!fused.ok()) return {false, "metric fusion: " + std::string(fused.status().message())};
      marker_metric[which] = fused->point;
    }
    // Near the anchor the metric frame is the VO frame scaled: the aligned rotation holds.
    auto local_from_metric = LocalFromVo(Rigid3d(aligned->frame_from_marker.rotation, marker_metric[0]), 1.0);
    if (!local_from_metric.ok()) return {false, std::string(local_from_metric.status().message())};
    result.target_local = *local_from_metric * marker_metric[1];
  }
  result.truth = truth;
  result.error = result.target_local - truth;
  result.distance_error_m = result.target_local.norm() - truth.norm();
  result.ok = true;
  return result;
}

}  // namespace geoloc::testing
