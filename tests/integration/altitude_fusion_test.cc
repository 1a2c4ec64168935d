// Issue 10 item 3 through the real server on loopback: a keyframe's AltitudeObservation
// (barometric WGS84 ellipsoidal height, or AGL over the map's DEM) becomes a height prior of the
// session fusion (server/pose_convert.cc ToHeightObservation). A simulated 800 m street flight
// (VO with drift, GNSS every third keyframe, 2 m / 3 m sigma, whose height is biased by +6 m) is
// streamed three times: GNSS only, + a barometer (0.4 m offset, 0.3 m noise), + a rangefinder
// AGL over a sloped DEM stored in the map. The vertical error of the live answers (first
// KeyframePose per keyframe) and of the final ones (TrajectoryUpdates applied) is measured
// against the ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>

#include "common/geo/crs_transform.h"
#include "common/geo/geodetic.h"
#include "db/database.h"
#include "engine/localization/terrain.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_flight.h"

namespace geoloc::testing {
namespace {

const GeodeticPoint kOrigin{47.3769, 8.5417, 450.0};
constexpr double kGnssHeightBiasM = 6.0;

// A UTM 32N DEM tile of 10 m posts over +-1.5 km around the origin: a plane rising 2 % to the
// east and 1 % to the north (ellipsoidal heights around 450 m).
DemTileRecord SlopedDem() {
  const UtmPoint o = *ToUtm(kOrigin);
  const double spacing = 10, half = 1500;
  const int n = static_cast<int>(2 * half / spacing);
  const double e0 = std::floor(o.easting_m) - half, n0 = std::floor(o.northing_m) + half;
  DemTileRecord tile;
  tile.name = "altitude_test_dem";
  tile.crs = "EPSG:32632";
  const double gt[6] = {e0, spacing, 0, n0, 0, -spacing};
  std::copy(gt, gt + 6, tile.geotransform);
  tile.width_px = n;
  tile.height_px = n;
  std::vector<float> heights(n * n);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const double de = e0 + (c + 0.5) * spacing - o.easting_m;
      const double dn = n0 - (r + 0.5) * spacing - o.northing_m;
      heights[r * n + c] = static_cast<float>(kOrigin.height_m - 10 + 0.02 * de + 0.01 * dn);
    }
  }
  tile.heights.assign(reinterpret_cast<const char*>(heights.data()), heights.size() * 4);
  tile.footprint = {-half - 100, -half - 100, half + 100, half + 100};
  return tile;
}

enum class Altitude { kNone, kBarometer, kAgl };

struct VerticalErrors {
  int live_count = 0, final_count = 0;
  double live_rmse_m = 0, final_rmse_m = 0;
  double live_horizontal_rmse_m = 0;
};

VerticalErrors Fly(const std::string& address, const fusion_testing::SyntheticFlight& flight,
                   Altitude altitude, const DemRaster& dem) {
  const LocalFrame frame(kOrigin);
  auto channel = TestChannel(address);
  auto stub = v1::Localization::NewStub(channel);
  std::vector<v1::FlightMessage> messages;
  messages.push_back(Wrap(TestSessionStart("altitude-uav")));
  const std::string jpeg = TestKeyframe(1).jpeg();
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (size_t i = 0; i < flight.keyframes.size(); ++i) {
    const KeyframeInput& in = flight.keyframes[i];
    v1::Keyframe k;
    k.set_seq(i + 1);
    k.set_timestamp_s(in.timestamp_s);
    k.set_jpeg(jpeg);
    const Eigen::Quaterniond q = in.vo_from_cam.rotation;
    const Eigen::Vector3d t = in.vo_from_cam.translation;
    auto* r = k.mutable_vo_from_cam()->mutable_rotation();
    r->set_w(q.w());
    r->set_x(q.x());
    r->set_y(q.y());
    r->set_z(q.z());
    auto* tr = k.mutable_vo_from_cam()->mutable_translation();
    tr->set_x(t.x());
    tr->set_y(t.y());
    tr->set_z(t.z());
    k.set_vo_segment(in.vo_segment);
    if (in.gnss) {
      const GeodeticPoint g = frame.ToGeodetic(in.gnss->position_in_enu +
                                               Eigen::Vector3d(0, 0, kGnssHeightBiasM));
      k.mutable_gnss()->mutable_position()->set_latitude_deg(g.latitude_deg);
      k.mutable_gnss()->mutable_position()->set_longitude_deg(g.longitude_deg);
      k.mutable_gnss()->mutable_position()->set_height_m(g.height_m);
      k.mutable_gnss()->set_horizontal_sigma_m(in.gnss->horizontal_sigma_m);
      k.mutable_gnss()->set_vertical_sigma_m(in.gnss->vertical_sigma_m);
    }
    const Eigen::Vector3d truth = flight.enu_from_cam[i].translation;
    if (altitude == Altitude::kBarometer) {
      k.mutable_altitude()->set_has_barometric(true);
      k.mutable_altitude()->set_barometric_height_m(frame.ToGeodetic(truth).height_m + 0.4 +
                                                    noise(rng));
      k.mutable_altitude()->set_agl_m(0);
    } else if (altitude == Altitude::kAgl) {
      const std::optional<double> ground = dem.UpAt(truth.x(), truth.y());
      EXPECT_TRUE(ground.has_value());
      k.mutable_altitude()->set_has_agl(true);
      k.mutable_altitude()->set_agl_m(truth.z() - ground.value_or(0) + noise(rng));
      k.mutable_altitude()->set_barometric_height_m(std::nan(""));
    }
    messages.push_back(Wrap(k));
  }
  messages.push_back(WrapEnd());
  const FlyResult result = RunFly(stub.get(), messages, 180);
  EXPECT_TRUE(result.status.ok()) << result.status.error_message();

  std::map<uint64_t, Eigen::Vector3d> live, final;
  auto position = [&](const v1::KeyframePose& p) {
    return frame.ToEnu({p.position().latitude_deg(), p.position().longitude_deg(),
                        p.position().height_m()});
  };
  for (const v1::FlightUpdate& u : result.updates) {
    if (u.has_pose() && u.pose().has_position()) {
      live.emplace(u.pose().seq(), position(u.pose()));
      final[u.pose().seq()] = position(u.pose());
    } else if (u.has_trajectory()) {
      for (const v1::KeyframePose& p : u.trajectory().poses()) {
        if (p.has_position()) final[p.seq()] = position(p);
      }
    }
  }
  VerticalErrors e;
  double horizontal = 0;
  for (const auto& [seq, p] : live) {
    const Eigen::Vector3d d = p - flight.enu_from_cam[seq - 1].translation;
    e.live_rmse_m += d.z() * d.z();
    horizontal += d.head<2>().squaredNorm();
    ++e.live_count;
  }
  for (const auto& [seq, p] : final) {
    const double dz = p.z() - flight.enu_from_cam[seq - 1].translation.z();
    e.final_rmse_m += dz * dz;
    ++e.final_count;
  }
  e.live_rmse_m = std::sqrt(e.live_rmse_m / std::max(1, e.live_count));
  e.live_horizontal_rmse_m = std::sqrt(horizontal / std::max(1, e.live_count));
  e.final_rmse_m = std::sqrt(e.final_rmse_m / std::max(1, e.final_count));
  return e;
}

TEST(AltitudeFusion, BarometerAndAglCorrectABiasedGnssHeight) {
  const std::string dir = ::testing::TempDir() + "/altitude_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"});
  ASSERT_EQ(init.exit_code, 0) << init.output;
  const DemTileRecord tile = SlopedDem();
  {
    auto db = OpenDatabase(map, {});
    ASSERT_TRUE(db.ok()) << db.status();
    auto batch = (*db)->BeginReferenceBatch();
    ASSERT_TRUE(batch.ok()) << batch.status();
    ASSERT_TRUE((*batch)->InsertDemTile(tile).ok());
    ASSERT_TRUE((*batch)->Commit().ok());
  }
  auto dem = DemRaster::Create(tile, LocalFrame(kOrigin));
  ASSERT_TRUE(dem.ok()) << dem.status();

  fusion_testing::StreetFlightOptions o;
  o.length_m = 800;
  o.fixes.fraction = 0;
  o.fixes.tilt_sigma_deg = 0;
  o.gnss.every_n = 3;
  const fusion_testing::SyntheticFlight flight = fusion_testing::MakeStreetFlight(o);

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  const VerticalErrors gnss = Fly(server.address(), flight, Altitude::kNone, **dem);
  const VerticalErrors baro = Fly(server.address(), flight, Altitude::kBarometer, **dem);
  const VerticalErrors agl = Fly(server.address(), flight, Altitude::kAgl, **dem);
  EXPECT_EQ(server.Stop(), 0) << server.log();
  const int n = static_cast<int>(flight.keyframes.size());
  std::printf("%d keyframes, GNSS height biased by %+.1f m\n", n, kGnssHeightBiasM);
  std::printf("%-22s %6s %12s %13s %13s\n", "altitude", "posed", "live_vert_m", "final_vert_m",
              "live_horiz_m");
  for (const auto& [name, e] : {std::pair{"GNSS only", gnss}, std::pair{"+ barometer", baro},
                                std::pair{"+ AGL over the DEM", agl}}) {
    std::printf("%-22s %6d %12.2f %13.2f %13.2f\n", name, e.live_count, e.live_rmse_m,
                e.final_rmse_m, e.live_horizontal_rmse_m);
  }
  RecordProperty("gnss_live_vertical_rmse_m", std::to_string(gnss.live_rmse_m));
  RecordProperty("baro_live_vertical_rmse_m", std::to_string(baro.live_rmse_m));
  RecordProperty("agl_live_vertical_rmse_m", std::to_string(agl.live_rmse_m));
  for (const VerticalErrors* e : {&gnss, &baro, &agl}) {
    EXPECT_GE(e->live_count, n * 9 / 10);
    EXPECT_EQ(e->final_count, n);
  }
  // GNSS alone carries its bias into the answer.
  EXPECT_GT(gnss.live_rmse_m, 0.7 * kGnssHeightBiasM);
  // Measured 6.61 / 6.39 m (GNSS only), 0.85 / 0.72 m (barometer: its 0.4 m offset plus the
  // GNSS bias weighted 1.5^2 / 3^2 per third keyframe), 0.32 / 0.20 m (AGL) live / final; the
  // bounds are 1.3x.
  EXPECT_LT(baro.live_rmse_m, 1.1);
  EXPECT_LT(baro.final_rmse_m, 0.95);
  EXPECT_LT(agl.live_rmse_m, 0.42);
  EXPECT_LT(agl.final_rmse_m, 0.26);
  // The horizontal does not suffer.
  EXPECT_LT(baro.live_horizontal_rmse_m, 1.1 * gnss.live_horizontal_rmse_m);
  EXPECT_LT(agl.live_horizontal_rmse_m, 1.1 * gnss.live_horizontal_rmse_m);
}

}  // namespace
}  // namespace geoloc::testing
