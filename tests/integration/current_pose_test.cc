// Issue 10 item 6: the client library's CurrentPose (client/pose_tracker.h PredictPose: the
// newest global KeyframePose composed with the VO motion since its keyframe) measured at 30 Hz
// between 1 Hz server answers, through the real geoloc-server on loopback.
//
// The simulated street flight (tests/testing/synthetic_flight.h: ground truth, monocular VO with
// scale drift, scale and rotation random walks and per-step noise) is generated at 30 Hz, so the
// VO between keyframes is the simulator's own VO at those instants (no interpolation). Every 30th
// sample is a keyframe (1 Hz, GNSS on every keyframe, 2 m / 3 m sigma) streamed by GeolocClient;
// the client waits for the keyframe's KeyframePose, then asks CurrentPose for the 29 VO samples
// up to the next keyframe ("lockstep": as if the answer came back before the next 30 Hz tick,
// i.e. within 33 ms; the measured answer latency is printed). The same samples are also carried
// from the previous keyframe's answer ("one answer late": answers 1 s old), which bounds what
// any latency under one keyframe interval can cost. Errors are against the simulator's ground
// truth camera centre at each sample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "client/geoloc_client.h"
#include "client/pose_tracker.h"
#include "common/geo/geodetic.h"
#include "tests/integration/fly_test_util.h"
#include "tests/testing/server_process.h"
#include "tests/testing/synthetic_flight.h"

namespace geoloc::testing {
namespace {

const GeodeticPoint kOrigin{47.3769, 8.5417, 450.0};
constexpr int kRate = 30;  // VO samples per keyframe (30 Hz VO, 1 Hz keyframes)

struct Stats {
  int n = 0;
  double rmse = 0, p50 = 0, p95 = 0, max = 0;
};

Stats Summarize(std::vector<double> e) {
  Stats s;
  s.n = static_cast<int>(e.size());
  if (e.empty()) return s;
  std::sort(e.begin(), e.end());
  double sum = 0;
  for (double x : e) sum += x * x;
  s.rmse = std::sqrt(sum / e.size());
  auto q = [&](double f) { return e[std::min(e.size() - 1, static_cast<size_t>(f * e.size()))]; };
  s.p50 = q(0.5);
  s.p95 = q(0.95);
  s.max = e.back();
  return s;
}

Rigid3 ToClient(const Rigid3d& r) {
  Rigid3 out;
  out.rotation = {r.rotation.w(), r.rotation.x(), r.rotation.y(), r.rotation.z()};
  out.translation = {r.translation.x(), r.translation.y(), r.translation.z()};
  return out;
}

v1::Keyframe MakeKeyframe(const KeyframeInput& in, uint64_t seq, const LocalFrame& frame,
                          const std::string& jpeg) {
  v1::Keyframe k;
  k.set_seq(seq);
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
    const GeodeticPoint g = frame.ToGeodetic(in.gnss->position_in_enu);
    k.mutable_gnss()->mutable_position()->set_latitude_deg(g.latitude_deg);
    k.mutable_gnss()->mutable_position()->set_longitude_deg(g.longitude_deg);
    k.mutable_gnss()->mutable_position()->set_height_m(g.height_m);
    k.mutable_gnss()->set_horizontal_sigma_m(in.gnss->horizontal_sigma_m);
    k.mutable_gnss()->set_vertical_sigma_m(in.gnss->vertical_sigma_m);
  }
  return k;
}

TEST(CurrentPose, ThirtyHertzBetweenOneHertzAnswersStaysNearTheAnswerError) {
  const std::string dir = ::testing::TempDir() + "/current_pose_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  auto init = RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"});
  ASSERT_EQ(init.exit_code, 0) << init.output;

  fusion_testing::StreetFlightOptions o;
  o.length_m = 2000;
  o.speed_mps = 5;
  o.keyframe_interval_s = 1.0 / kRate;
  o.fixes.fraction = 0;
  o.fixes.tilt_sigma_deg = 0;
  o.gnss.every_n = kRate;  // one GNSS fix per keyframe (1 Hz)
  o.seed = 4244;
  const fusion_testing::SyntheticFlight flight = fusion_testing::MakeStreetFlight(o);
  const int samples = static_cast<int>(flight.keyframes.size());
  const int keyframes = (samples - 1) / kRate + 1;
  ASSERT_GT(keyframes, 300);

  ServerProcess server;
  ASSERT_TRUE(server.Start(map)) << server.log();
  auto client = GeolocClient::Connect(server.address(), ClientOptions{});
  ASSERT_TRUE(client.ok()) << client.status();
  ASSERT_TRUE((*client)->StartSession(TestSessionStart("current-pose-uav")).ok());

  const LocalFrame frame(kOrigin);
  const std::string jpeg = TestKeyframe(1).jpeg();
  auto error_of = [&](const Wgs84Position& p, int sample) {
    return (frame.ToEnu({p.latitude_deg, p.longitude_deg, p.height_m}) -
            flight.enu_from_cam[sample].translation)
        .norm();
  };
  std::vector<double> answer_error, current_error, late_error;
  std::vector<double> current_by_third[3];
  // Per 30 Hz sample: its CurrentPose error minus its base answer's error, over the distance
  // flown since the base keyframe (the extrapolation's own error rate).
  std::vector<double> extrapolation_per_m;
  int not_available = 0, answered_global = 0;
  std::map<int, v1::KeyframePose> live;  // keyframe index -> first KeyframePose
  for (int k = 0; k < keyframes; ++k) {
    const int s0 = k * kRate;
    const uint64_t seq = k + 1;
    ASSERT_TRUE((*client)->SendKeyframe(MakeKeyframe(flight.keyframes[s0], seq, frame, jpeg)).ok());
    bool answered = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!answered && std::chrono::steady_clock::now() < deadline) {
      v1::FlightUpdate u;
      if (!(*client)->PopUpdate(&u, std::chrono::milliseconds(200))) continue;
      ASSERT_FALSE(u.has_error()) << u.error().message();
      if (u.has_pose() && u.pose().seq() == seq) {
        live.emplace(k, u.pose());
        answered = true;
      }
    }
    ASSERT_TRUE(answered) << "no KeyframePose for seq " << seq;
    const v1::KeyframePose& answer = live.at(k);
    double base_error = -1;
    if (answer.has_position() && (answer.status() == v1::POSE_STATUS_LOCALIZED ||
                                  answer.status() == v1::POSE_STATUS_PREDICTED)) {
      ++answered_global;
      base_error = error_of({answer.position().latitude_deg(), answer.position().longitude_deg(),
                             answer.position().height_m()},
                            s0);
      answer_error.push_back(base_error);
    }
    const auto previous = live.find(k - 1);
    for (int j = 0; j < kRate && s0 + j < samples; ++j) {
      const int s = s0 + j;
      const Rigid3 vo_now = ToClient(flight.keyframes[s].vo_from_cam);
      if (j > 0) {
        auto current = (*client)->CurrentPose(vo_now);
        if (!current.ok()) {
          ++not_available;
        } else {
          const double e = error_of(current->position, s);
          current_error.push_back(e);
          current_by_third[std::min(2, 3 * j / kRate)].push_back(e);
          const double d = flight.distance_m[s] - flight.distance_m[s0];
          if (current->base_seq == seq && base_error >= 0 && d > 0.5) {
            extrapolation_per_m.push_back(std::abs(e - base_error) / d);
          }
        }
      }
      if (previous != live.end()) {
        auto late = PredictPose(previous->second,
                                ToClient(flight.keyframes[s0 - kRate].vo_from_cam), vo_now);
        if (late.ok()) late_error.push_back(error_of(late->position, s));
      }
    }
  }
  ASSERT_TRUE((*client)->EndSession().ok());
  const SessionStats stats = (*client)->Stats();
  EXPECT_EQ(server.Stop(), 0) << server.log();

  const Stats a = Summarize(answer_error), c = Summarize(current_error),
              l = Summarize(late_error), x = Summarize(extrapolation_per_m);
  std::printf("flight %.0f m, %d keyframes at 1 Hz, %d VO samples at 30 Hz\n",
              flight.distance_m.back(), keyframes, samples);
  std::printf("answer latency (send -> KeyframePose) p50 %.1f ms, p95 %.1f ms, max %.1f ms\n",
              stats.latency.Percentile(50), stats.latency.Percentile(95),
              stats.latency.Max());
  std::printf("%-40s %6s %7s %7s %7s %7s\n", "pose (3D error vs truth)", "n", "rmse_m", "p50_m",
              "p95_m", "max_m");
  auto row = [](const char* name, const Stats& s) {
    std::printf("%-40s %6d %7.2f %7.2f %7.2f %7.2f\n", name, s.n, s.rmse, s.p50, s.p95, s.max);
  };
  row("keyframe answers (live, 1 Hz)", a);
  row("CurrentPose at 30 Hz between answers", c);
  row("  first third of the interval", Summarize(current_by_third[0]));
  row("  second third", Summarize(current_by_third[1]));
  row("  last third", Summarize(current_by_third[2]));
  row("CurrentPose, answers one keyframe late", l);
  std::printf("extrapolation |e_now - e_base| / distance since base: p50 %.4f, p95 %.4f, "
              "max %.4f (m per m)\n",
              x.p50, x.p95, x.max);
  std::printf("samples without a CurrentPose (before the first global answer): %d\n",
              not_available);
  RecordProperty("answer_rmse_m", std::to_string(a.rmse));
  RecordProperty("current_pose_rmse_m", std::to_string(c.rmse));
  RecordProperty("current_pose_late_rmse_m", std::to_string(l.rmse));

  // Coverage: every keyframe from the first global answer on gives a 30 Hz pose.
  EXPECT_GE(answered_global, keyframes * 95 / 100);
  EXPECT_GE(c.n, (samples - samples / kRate) * 95 / 100);
  // The composed pose is the base answer plus the VO's motion over at most one keyframe
  // interval (5 m), scaled and rotated by the answer's scale and orientation, so its error is
  // the answer's plus the extrapolation's. Measured (seed 4244, 2 km): answers 1.45 m RMSE /
  // 2.76 m p95, CurrentPose 1.52 / 2.94 m (1.05x / 1.07x), one answer late 1.69 m (1.17x),
  // extrapolation 1.7 % of the distance since the base (median). Bounds: those ratios with
  // about 5 % headroom, relative to this run's answer error. A CurrentPose that dropped the VO
  // motion (error ~ half the 5 m interval on top) or used a wrong scale fails them.
  EXPECT_LT(c.rmse, 1.10 * a.rmse);
  EXPECT_LT(c.p95, 1.12 * a.p95);
  EXPECT_LT(l.rmse, 1.22 * a.rmse);
  EXPECT_LT(x.p50, 0.03);
  // Extrapolation adds error with the distance flown since the answer.
  EXPECT_LT(Summarize(current_by_third[0]).rmse, Summarize(current_by_third[2]).rmse);
}

}  // namespace
}  // namespace geoloc::testing
