// Pose conversions between engine and wire.
#include "server/pose_convert.h"

#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Eigenvalues>

#include "engine/fusion/geodetic_pose.h"
#include "engine/localization/terrain.h"

namespace geoloc {
namespace {

v1::PoseStatus ToWire(PoseState state) {
  switch (state) {
    case PoseState::kLocalized: return v1::POSE_STATUS_LOCALIZED;
    case PoseState::kPredicted: return v1::POSE_STATUS_PREDICTED;
    case PoseState::kNotInitialized: return v1::POSE_STATUS_NOT_INITIALIZED;
  }
  return v1::POSE_STATUS_UNSPECIFIED;
}

v1::FixSource ToWire(FixSource source) {
  switch (source) {
    case FixSource::kNone: return v1::FIX_SOURCE_NONE;
    case FixSource::kOrtho: return v1::FIX_SOURCE_ORTHO;
    case FixSource::kStreetView: return v1::FIX_SOURCE_STREET_VIEW;
    case FixSource::kLandmark: return v1::FIX_SOURCE_LANDMARK;
    case FixSource::kMarker: return v1::FIX_SOURCE_MARKER;
    case FixSource::kGnss: return v1::FIX_SOURCE_GNSS;
  }
  return v1::FIX_SOURCE_NONE;
}

// Where a keyframe is horizontally (map ENU) and how well that is known (1-sigma, metres).
struct Place {
  Eigen::Vector2d east_north = Eigen::Vector2d::Zero();
  double sigma_m = 0;
};

std::optional<Place> PlaceOf(const MapContext& map, const v1::Keyframe& k,
                             const AltitudeInputOptions& options,
                             const std::optional<FusedPose>& latest) {
  if (k.has_gnss()) {
    const auto& p = k.gnss().position();
    const Eigen::Vector3d enu =
        map.frame.ToEnu({p.latitude_deg(), p.longitude_deg(), p.height_m()});
    return Place{enu.head<2>(), k.gnss().horizontal_sigma_m()};
  }
  if (!latest || latest->state == PoseState::kNotInitialized) return std::nullopt;
  const Eigen::Matrix2d cov = latest->position_covariance.topLeftCorner<2, 2>();
  const double largest = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues()(1);
  return Place{latest->enu_from_cam.translation.head<2>(),
               std::sqrt(std::max(0.0, largest) +
                         options.agl_motion_sigma_m * options.agl_motion_sigma_m)};
}

// The map's DEM around `en` (radius `radius_m`), no flat fallback; null when there is none.
std::unique_ptr<DemTerrain> DemAround(const MapContext& map, const Eigen::Vector2d& en,
                                      double radius_m) {
  const EnuBox box{en.x() - radius_m, en.y() - radius_m, en.x() + radius_m, en.y() + radius_m};
  std::vector<std::shared_ptr<const DemRaster>> tiles;
  if (map.ortho != nullptr) {
    auto cached = map.ortho->cache().Dems(box);
    if (!cached.ok()) return nullptr;
    tiles = *std::move(cached);
  } else if (map.db != nullptr) {
    auto records = map.db->QueryDemTiles(box, 16);
    if (!records.ok()) return nullptr;
    for (const DemTileRecord& record : *records) {
      auto dem = DemRaster::Create(record, map.frame);
      if (dem.ok()) tiles.push_back(*dem);
    }
  }
  if (tiles.empty()) return nullptr;
  return std::make_unique<DemTerrain>(std::move(tiles), std::nullopt);
}

// Ground up under `place` and its standard error from the place's horizontal sigma through the
// DEM slope (central differences over `step`, one side where the other has no data).
std::optional<std::pair<double, double>> GroundUp(const Terrain& terrain, const Place& place) {
  const double e = place.east_north.x(), n = place.east_north.y();
  const std::optional<double> up = terrain.UpAt(e, n);
  if (!up) return std::nullopt;
  constexpr double kStep = 5;
  auto derivative = [&](double de, double dn) {
    const std::optional<double> plus = terrain.UpAt(e + de, n + dn);
    const std::optional<double> minus = terrain.UpAt(e - de, n - dn);
    if (plus && minus) return (*plus - *minus) / (2 * kStep);
    if (plus) return (*plus - *up) / kStep;
    if (minus) return (*up - *minus) / kStep;
    return 0.0;
  };
  const double slope = std::hypot(derivative(kStep, 0), derivative(0, kStep));
  return std::make_pair(*up, slope * place.sigma_m);
}

}  // namespace

std::optional<HeightObservation> ToHeightObservation(const MapContext& map,
                                                     const v1::Keyframe& k,
                                                     const AltitudeInputOptions& options,
                                                     const std::optional<FusedPose>& latest) {
  if (!k.has_altitude()) return std::nullopt;
  const v1::AltitudeObservation& a = k.altitude();
  const bool baro = options.use_barometric && a.has_barometric() &&
                    std::isfinite(a.barometric_height_m());
  const bool agl = options.use_agl && a.has_agl() && std::isfinite(a.agl_m()) && a.agl_m() >= 0;
  if (!baro && !agl) return std::nullopt;
  const std::optional<Place> place = PlaceOf(map, k, options, latest);
  if (!place) return std::nullopt;
  double information = 0, weighted_up = 0;
  if (baro) {
    // The ellipsoidal height becomes the session frame's up at this place (Earth curvature:
    // about d^2 / 2R below the tangent plane, 0.3 m at 2 km from the origin).
    GeodeticPoint at = map.frame.ToGeodetic({place->east_north.x(), place->east_north.y(), 0});
    at.height_m = a.barometric_height_m();
    const double up = map.frame.ToEnu(at).z();
    const double w = 1 / (options.barometric_sigma_m * options.barometric_sigma_m);
    information += w;
    weighted_up += w * up;
  }
  if (agl) {
    const std::unique_ptr<DemTerrain> dem =
        DemAround(map, place->east_north, 3 * place->sigma_m + 20);
    const auto ground = dem ? GroundUp(*dem, *place) : std::nullopt;
    if (ground) {
      const double variance = options.agl_sigma_m * options.agl_sigma_m +
                              options.dem_sigma_m * options.dem_sigma_m +
                              ground->second * ground->second;
      information += 1 / variance;
      weighted_up += (ground->first + a.agl_m()) / variance;
    }
  }
  if (information <= 0) return std::nullopt;
  HeightObservation height;
  height.up_m = weighted_up / information;
  height.sigma_m = 1 / std::sqrt(information);
  return height;
}

v1::KeyframePose ToWirePose(const MapContext& map, const FusedPose& pose) {
  v1::KeyframePose out;
  out.set_seq(pose.seq);
  out.set_status(ToWire(pose.state));
  // Fusion names only registrar fixes; a pose placed in the world without any fix was placed
  // by the GNSS priors (the only other absolute input), so say so rather than "none".
  out.set_last_fix_source(pose.state != PoseState::kNotInitialized &&
                                  pose.last_fix_source == FixSource::kNone
                              ? v1::FIX_SOURCE_GNSS
                              : ToWire(pose.last_fix_source));
  out.set_fix_count(pose.fix_count);
  out.set_reason(pose.reason);
  out.set_metric_scale(pose.metric_scale);
  if (pose.state == PoseState::kNotInitialized) return out;
  const GeodeticPose g = ToGeodeticPose(pose, map.frame);
  out.mutable_position()->set_latitude_deg(g.position.latitude_deg);
  out.mutable_position()->set_longitude_deg(g.position.longitude_deg);
  out.mutable_position()->set_height_m(g.position.height_m);
  out.mutable_enu_from_cam()->set_w(g.enu_from_cam.w());
  out.mutable_enu_from_cam()->set_x(g.enu_from_cam.x());
  out.mutable_enu_from_cam()->set_y(g.enu_from_cam.y());
  out.mutable_enu_from_cam()->set_z(g.enu_from_cam.z());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      out.mutable_position_covariance_enu()->add_values(g.position_covariance(r, c));
    }
  out.set_heading_sigma_deg(pose.heading_sigma_deg);
  return out;
}

std::optional<GnssObservation> ToGnssObservation(const MapContext& map, const v1::Keyframe& k) {
  if (!k.has_gnss()) return std::nullopt;
  const auto& p = k.gnss().position();
  GnssObservation gnss;
  gnss.position_in_enu = map.frame.ToEnu({p.latitude_deg(), p.longitude_deg(), p.height_m()});
  gnss.horizontal_sigma_m = k.gnss().horizontal_sigma_m();
  gnss.vertical_sigma_m = k.gnss().vertical_sigma_m();
  return gnss;
}

KeyframeInput ToKeyframeInput(const MapContext& map, const v1::Keyframe& k,
                              const AltitudeInputOptions& altitude,
                              const std::optional<FusedPose>& latest) {
  KeyframeInput input;
  input.seq = k.seq();
  input.timestamp_s = k.timestamp_s();
  const auto& q = k.vo_from_cam().rotation();
  const auto& t = k.vo_from_cam().translation();
  input.vo_from_cam = Rigid3d(Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized(),
                              Eigen::Vector3d(t.x(), t.y(), t.z()));
  input.vo_segment = k.vo_segment();
  input.gnss = ToGnssObservation(map, k);
  input.height = ToHeightObservation(map, k, altitude, latest);
  // The camera attitude (a keyframe's CameraAttitude, or its body AttitudePrior through the
  // session's camera mount) is set by the Session, which knows the mount.
  return input;
}

}  // namespace geoloc
