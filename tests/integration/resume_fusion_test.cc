// Issue 10 item 4 through real processes: a resumed session gets back exactly the fusion state it
// had, fixes included. A short walk past four surveyed floor markers (imported with
// `geoloc-map import-markers` into a real SQLite map; the marker engine's camera fixes are the
// engine fixes), rendered into 640x480 JPEGs, with a drifting monocular VO, noisy biased GNSS on
// every other keyframe, a barometer (altitude observations) and a gimbal attitude (attitude
// priors), is flown by the C++ client library (GeolocClient) against the real geoloc-server on
// 127.0.0.1, one keyframe at a time (each sent once the previous answer arrived), three ways:
//   uninterrupted   one server, the whole flight;
//   resumed         the server is killed with SIGKILL after keyframe kKillAfter's answer (the
//                   session open, its stream live), a new server process starts on the same map
//                   file, the client resumes with its token and flies the rest;
//   no replay       the same kill, but the killed session's keyframe_fusion_inputs rows are
//                   deleted from the file before the restart: the resume rebuilds fusion from
//                   the keyframe records alone (VO + GNSS), as the server did before.
// The resumed session's answers after the restart (live poses) and its final trajectory (live
// poses overwritten by TrajectoryUpdates, as the client keeps them) must agree with the
// uninterrupted run within a tight tolerance; without the replay they differ by far more (which
// shows the comparison can fail).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <random>
#include <thread>

#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sqlite3.h>

#include "client/geoloc_client.h"
#include "common/geo/attitude.h"
#include "common/geo/geodetic.h"
#include "engine/localization/markers/marker_scene_test_util.h"
#include "tests/testing/server_process.h"

namespace geoloc::testing {
namespace {

constexpr double kDeg = M_PI / 180;
constexpr int kKillAfter = 110;  // keyframes answered before the SIGKILL
const GeodeticPoint kOrigin{47.3769, 8.5417, 450};

Eigen::Quaterniond SmallRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

// The walk's east offset at `north`: a gentle S bend (2 m either way).
double PathEast(double north) { return 2.0 * std::sin(north / 9.0); }

// geoloc-server on 127.0.0.1:0 that the test can SIGKILL (ServerProcess only stops cleanly).
class KillableServer {
 public:
  ~KillableServer() {
    if (pid_ > 0) Kill();
  }
  bool Start(const std::string& map, const std::string& dir) {
    const std::string port_file = dir + "/port";
    std::filesystem::remove(port_file);
    log_ = dir + "/server.log";
    pid_ = SpawnProcess({BinaryPath("geoloc-server"), "--map", map, "--listen", "127.0.0.1:0",
                         "--port-file", port_file},
                        log_, /*append=*/true, SIGKILL);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline) {
      std::ifstream in(port_file);
      if (in >> port_ && port_ > 0) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  void Kill() {
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
  }
  // SIGTERM; the exit code (-1 when it had to be killed).
  int Stop() {
    kill(pid_, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    int status = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    Kill();
    return -1;
  }
  std::string log() const {
    std::ifstream in(log_);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::string log_;
};

struct Flight {
  v1::SessionStart start;
  std::vector<v1::Keyframe> keyframes;
};

// A walk like integration/marker_session_flight's but 102 m long (north from y = -2 to 100 along
// a gentle S bend, 3 m up, 40 deg down, 0.6 m a keyframe) past 33 surveyed 0.4 m floor markers
// (one every 3 m, alternately left and right of the path: fusion needs fixes spread over 10 m
// RMS to initialise, reached around keyframe 57), plus a barometer and a gimbal.
Flight MakeFlight(const std::string& dir, const std::string& map) {
  const LocalFrame frame(kOrigin);
  struct Placed { int id; double east, north; };
  std::vector<Placed> placed;
  for (int i = 0; i < 33; ++i) {
    const double north = 3.0 + 3.0 * i;
    placed.push_back({i + 1, PathEast(north) + (i % 2 == 0 ? 0.9 : -0.9), north});
  }
  std::vector<SyntheticMarker> markers;
  std::ofstream csv(dir + "/markers.csv");
  csv << "dictionary,marker_id,size_m,lat,lon,h\n";
  for (const Placed& p : placed) {
    SyntheticMarker m;
    m.id = p.id;
    m.size_m = 0.4;
    m.world_from_marker = Rigid3d(Eigen::Quaterniond::Identity(), {p.east, p.north, 0});
    markers.push_back(m);
    const GeodeticPoint g = frame.ToGeodetic({p.east, p.north, 0});
    csv << "DICT_4X4_50," << p.id << ",0.4," << std::setprecision(12) << g.latitude_deg << ','
        << g.longitude_deg << ',' << g.height_m << '\n';
  }
  csv.close();
  auto imported = RunCommand({BinaryPath("geoloc-map"), "import-markers", map, dir + "/markers.csv"});
  EXPECT_EQ(imported.exit_code, 0) << imported.output;

  const CameraModel camera = SyntheticCamera640(500);
  const auto dictionary = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50);
  std::mt19937_64 rng(1004);
  std::normal_distribution<double> gauss(0, 1);
  const double pitch = 40 * kDeg;
  Eigen::Matrix3d level;
  const Eigen::Vector3d z(0, std::cos(pitch), -std::sin(pitch)), x(1, 0, 0);
  level << x, z.cross(x), z;
  std::vector<Rigid3d> truth;
  for (double north = -2; north <= 100.01; north += 0.6) {
    const Eigen::Vector3d wobble(gauss(rng), gauss(rng), gauss(rng));
    truth.emplace_back((SmallRotation(wobble * kDeg) * Eigen::Quaterniond(level)).normalized(),
                       Eigen::Vector3d(PathEast(north), north, 3.0 + 0.03 * gauss(rng)));
  }
  Flight flight;
  flight.start.set_drone_id("resume-uav");
  v1::CameraIntrinsics* c = flight.start.mutable_camera();
  c->set_width_px(640);
  c->set_height_px(480);
  c->set_fx_px(camera.K(0, 0));
  c->set_fy_px(camera.K(1, 1));
  c->set_cx_px(camera.K(0, 2));
  c->set_cy_px(camera.K(1, 2));
  const double vo_scale = 0.5;
  const Eigen::Quaterniond vo_rotation = SmallRotation(Eigen::Vector3d(0.4, -0.2, 1.1));
  const Eigen::Vector3d vo_offset(3, -1, 2), gnss_bias(1.0, -0.8, 1.5);
  Rigid3d drifted = truth[0];
  double log_scale = 0;
  for (size_t k = 0; k < truth.size(); ++k) {
    if (k > 0) {
      const Rigid3d step = truth[k - 1].Inverse() * truth[k];
      log_scale += 0.004 * gauss(rng);
      Rigid3d noisy = step;
      noisy.translation = std::exp(log_scale) * step.translation +
                          0.01 * step.translation.norm() *
                              Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      noisy.rotation = (step.rotation * SmallRotation(0.1 * kDeg * Eigen::Vector3d(
                                                          gauss(rng), gauss(rng), gauss(rng))))
                           .normalized();
      drifted = drifted * noisy;
    }
    v1::Keyframe& kf = flight.keyframes.emplace_back();
    kf.set_seq(k + 1);
    kf.set_timestamp_s(0.5 * k);
    const Eigen::Quaterniond q = (vo_rotation * drifted.rotation).normalized();
    const Eigen::Vector3d t = vo_scale * (vo_rotation * drifted.translation) + vo_offset;
    kf.mutable_vo_from_cam()->mutable_rotation()->set_w(q.w());
    kf.mutable_vo_from_cam()->mutable_rotation()->set_x(q.x());
    kf.mutable_vo_from_cam()->mutable_rotation()->set_y(q.y());
    kf.mutable_vo_from_cam()->mutable_rotation()->set_z(q.z());
    kf.mutable_vo_from_cam()->mutable_translation()->set_x(t.x());
    kf.mutable_vo_from_cam()->mutable_translation()->set_y(t.y());
    kf.mutable_vo_from_cam()->mutable_translation()->set_z(t.z());
    if (k % 2 == 0) {  // GNSS on every other keyframe (the others reference the gimbal's north
                       // at the session's latest answer)
      const GeodeticPoint g = frame.ToGeodetic(
          truth[k].translation + gnss_bias +
          Eigen::Vector3d(0.5 * gauss(rng), 0.5 * gauss(rng), 1.0 * gauss(rng)));
      kf.mutable_gnss()->mutable_position()->set_latitude_deg(g.latitude_deg);
      kf.mutable_gnss()->mutable_position()->set_longitude_deg(g.longitude_deg);
      kf.mutable_gnss()->mutable_position()->set_height_m(g.height_m);
      kf.mutable_gnss()->set_horizontal_sigma_m(1.5);
      kf.mutable_gnss()->set_vertical_sigma_m(3.0);
    }
    // Barometer: ellipsoidal height with a 0.3 m offset and 0.1 m noise.
    kf.mutable_altitude()->set_has_barometric(true);
    kf.mutable_altitude()->set_barometric_height_m(
        frame.ToGeodetic(truth[k].translation).height_m + 0.3 + 0.1 * gauss(rng));
    // Gimbal: the true camera attitude with 0.5 deg tilt noise, yaw unknown.
    const Eigen::Vector3d angles = GimbalAnglesDeg(
        (SmallRotation(0.5 * kDeg * Eigen::Vector3d(gauss(rng), gauss(rng), 0)) *
         truth[k].rotation).toRotationMatrix());
    kf.mutable_camera_attitude()->set_roll_deg(angles.x());
    kf.mutable_camera_attitude()->set_pitch_deg(angles.y());
    kf.mutable_camera_attitude()->set_yaw_deg(angles.z());
    kf.mutable_camera_attitude()->set_tilt_sigma_deg(1.0);
    kf.mutable_camera_attitude()->set_yaw_sigma_deg(180);
    MarkerRenderOptions render;
    render.seed = 1000 + k;
    const cv::Mat image = RenderMarkers(MakeTexturedBackground({640, 480}, 50 + k), camera,
                                        truth[k].Inverse(), markers, dictionary, render);
    std::vector<uchar> jpeg;
    EXPECT_TRUE(cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 92}));
    kf.set_jpeg(std::string(jpeg.begin(), jpeg.end()));
  }
  return flight;
}

// What one flight got back: the first KeyframePose per seq, and the final pose per seq as the
// client keeps it (live poses overwritten by TrajectoryUpdate corrections).
struct Answers {
  std::map<uint64_t, v1::KeyframePose> live;
  std::map<uint64_t, v1::KeyframePose> final;
};

// Sends keyframes [begin, end) one at a time, each once the previous one's pose arrived.
void FlyRange(GeolocClient* client, const Flight& flight, size_t begin, size_t end,
              Answers* answers) {
  for (size_t i = begin; i < end; ++i) {
    const uint64_t seq = flight.keyframes[i].seq();
    ASSERT_TRUE(client->SendKeyframe(flight.keyframes[i]).ok()) << seq;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    bool answered = false;
    while (!answered && std::chrono::steady_clock::now() < deadline) {
      v1::FlightUpdate update;
      if (!client->PopUpdate(&update, std::chrono::milliseconds(200))) continue;
      ASSERT_FALSE(update.has_error()) << update.error().message();
      if (update.has_pose() && update.pose().seq() == seq) {
        answers->live.emplace(seq, update.pose());
        answered = true;
      }
    }
    ASSERT_TRUE(answered) << "no KeyframePose for seq " << seq << " within 30 s";
  }
}

std::unique_ptr<GeolocClient> Connect(const std::string& address) {
  auto client = GeolocClient::Connect(address, ClientOptions{});
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? std::move(*client) : nullptr;
}

void Merge(const std::map<uint64_t, v1::KeyframePose>& from,
           std::map<uint64_t, v1::KeyframePose>* into) {
  for (const auto& [seq, pose] : from) (*into)[seq] = pose;
}

enum class Interruption { kNone, kKillAndResume, kKillDropInputsAndResume };

Answers FlyOnce(const Flight& flight, const std::string& map, const std::string& dir,
                Interruption interruption) {
  Answers answers;
  std::filesystem::create_directories(dir);
  KillableServer server;
  EXPECT_TRUE(server.Start(map, dir)) << server.log();
  std::unique_ptr<GeolocClient> client = Connect(server.address());
  if (client == nullptr) return answers;
  auto accepted = client->StartSession(flight.start);
  EXPECT_TRUE(accepted.ok()) << accepted.status();
  if (!accepted.ok()) return answers;
  const size_t n = flight.keyframes.size();
  const size_t first_part = interruption == Interruption::kNone ? n : kKillAfter;
  FlyRange(client.get(), flight, 0, first_part, &answers);
  if (interruption != Interruption::kNone) {
    server.Kill();  // SIGKILL: no drain, no SessionEnd, the stream dies with the process
    Merge(client->Poses(), &answers.final);
    client.reset();
    if (interruption == Interruption::kKillDropInputsAndResume) {
      sqlite3* db = nullptr;
      EXPECT_EQ(sqlite3_open(map.c_str(), &db), SQLITE_OK);
      char* error = nullptr;
      const std::string sql =
          "DELETE FROM keyframe_fusion_inputs WHERE session_id = (SELECT id FROM sessions WHERE"
          " public_id = '" + accepted->session_id() + "')";
      EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error), SQLITE_OK)
          << (error ? error : "");
      EXPECT_EQ(sqlite3_changes(db), kKillAfter) << "one row per answered keyframe";
      sqlite3_free(error);
      sqlite3_close(db);
    }
    EXPECT_TRUE(server.Start(map, dir)) << server.log();
    client = Connect(server.address());
    if (client == nullptr) return answers;
    v1::SessionStart again = flight.start;
    again.set_resume_token(accepted->resume_token());
    auto resumed = client->StartSession(again);
    EXPECT_TRUE(resumed.ok()) << resumed.status();
    if (!resumed.ok()) return answers;
    EXPECT_TRUE(resumed->resumed());
    EXPECT_EQ(resumed->session_id(), accepted->session_id());
    EXPECT_EQ(resumed->last_persisted_seq(), static_cast<uint64_t>(kKillAfter));
    FlyRange(client.get(), flight, kKillAfter, n, &answers);
  }
  EXPECT_TRUE(client->EndSession().ok());
  Merge(client->Poses(), &answers.final);
  client.reset();
  EXPECT_EQ(server.Stop(), 0) << server.log();
  return answers;
}

struct Difference {
  double max_m = 0;       // largest position difference
  double max_deg = 0;     // largest rotation difference
  int status_differs = 0; // poses whose status or fix count differ
  int compared = 0;
};

Difference Compare(const std::map<uint64_t, v1::KeyframePose>& a,
                   const std::map<uint64_t, v1::KeyframePose>& b, uint64_t first_seq) {
  const LocalFrame frame(kOrigin);
  Difference d;
  for (const auto& [seq, pa] : a) {
    if (seq < first_seq) continue;
    const auto it = b.find(seq);
    if (it == b.end()) {
      ++d.status_differs;
      continue;
    }
    const v1::KeyframePose& pb = it->second;
    ++d.compared;
    if (pa.status() != pb.status() || pa.fix_count() != pb.fix_count()) ++d.status_differs;
    if (!pa.has_position() || !pb.has_position()) {
      if (pa.has_position() != pb.has_position()) ++d.status_differs;
      continue;
    }
    auto enu = [&frame](const v1::KeyframePose& p) {
      return frame.ToEnu({p.position().latitude_deg(), p.position().longitude_deg(),
                          p.position().height_m()});
    };
    d.max_m = std::max(d.max_m, (enu(pa) - enu(pb)).norm());
    const Eigen::Quaterniond qa(pa.enu_from_cam().w(), pa.enu_from_cam().x(), pa.enu_from_cam().y(),
                                pa.enu_from_cam().z());
    const Eigen::Quaterniond qb(pb.enu_from_cam().w(), pb.enu_from_cam().x(), pb.enu_from_cam().y(),
                                pb.enu_from_cam().z());
    d.max_deg = std::max(d.max_deg, qa.angularDistance(qb) / kDeg);
  }
  return d;
}

TEST(ResumeFusion, KilledServerResumesWithTheFixesItHad) {
  const std::string dir = ::testing::TempDir() + "/resume_fusion_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string map = dir + "/map.sqlite";
  ASSERT_EQ(RunCommand({BinaryPath("geoloc-map"), "init", map, "--origin", "47.3769,8.5417,450"})
                .exit_code,
            0);
  const Flight flight = MakeFlight(dir, map);
  ASSERT_FALSE(::testing::Test::HasFailure());
  const size_t n = flight.keyframes.size();

  const Answers uninterrupted = FlyOnce(flight, map, dir + "/uninterrupted", Interruption::kNone);
  ASSERT_FALSE(::testing::Test::HasFailure());
  const Answers resumed = FlyOnce(flight, map, dir + "/resumed", Interruption::kKillAndResume);
  ASSERT_FALSE(::testing::Test::HasFailure());
  const Answers no_replay =
      FlyOnce(flight, map, dir + "/no_replay", Interruption::kKillDropInputsAndResume);
  ASSERT_FALSE(::testing::Test::HasFailure());
  ASSERT_EQ(uninterrupted.live.size(), n);
  ASSERT_EQ(resumed.live.size(), n);
  ASSERT_EQ(no_replay.live.size(), n);

  // The flight must earn marker fixes before the kill, or there would be nothing to lose.
  const v1::KeyframePose& at_kill = uninterrupted.live.at(kKillAfter);
  ASSERT_GE(at_kill.fix_count(), 5u) << "marker fixes before the kill";
  int marker_answers = 0;
  for (const auto& [seq, pose] : uninterrupted.live) {
    marker_answers += seq <= kKillAfter && pose.last_fix_source() == v1::FIX_SOURCE_MARKER;
  }
  ASSERT_GT(marker_answers, 0);

  // Before the kill the runs are the same flight on the same server build: identical answers.
  const Difference before = Compare(uninterrupted.live, resumed.live, 1);
  const uint64_t after_kill = kKillAfter + 1;
  const Difference live = Compare(uninterrupted.live, resumed.live, after_kill);
  const Difference final = Compare(uninterrupted.final, resumed.final, 1);
  const Difference live_no_replay = Compare(uninterrupted.live, no_replay.live, after_kill);
  const Difference final_no_replay = Compare(uninterrupted.final, no_replay.final, 1);
  std::printf(
      "measured (%zu keyframes, SIGKILL after %d): before the kill max %.3g m; resumed vs "
      "uninterrupted: live answers after the restart max %.3g m / %.3g deg (%d of %d differ in "
      "status or fix count), final trajectory max %.3g m / %.3g deg (%d differ); without the "
      "replay of fusion inputs: live max %.3g m / %.3g deg (%d differ), final max %.3g m / "
      "%.3g deg (%d differ)\n",
      n, kKillAfter, before.max_m, live.max_m, live.max_deg, live.status_differs, live.compared,
      final.max_m, final.max_deg, final.status_differs, live_no_replay.max_m,
      live_no_replay.max_deg, live_no_replay.status_differs, final_no_replay.max_m,
      final_no_replay.max_deg, final_no_replay.status_differs);
  RecordProperty("live_after_restart_max_m", std::to_string(live.max_m));
  RecordProperty("final_max_m", std::to_string(final.max_m));
  RecordProperty("live_no_replay_max_m", std::to_string(live_no_replay.max_m));
  RecordProperty("final_no_replay_max_m", std::to_string(final_no_replay.max_m));

  // Tolerance: a micrometre / microdegree (measured: 0 to 1.2e-10 m and 2.5e-11 deg; full
  // optimizations run on the server's pool beside the answers, so runs agree to rounding only).
  EXPECT_EQ(before.status_differs, 0);
  EXPECT_LE(before.max_m, 1e-6);
  EXPECT_EQ(live.compared, static_cast<int>(n) - kKillAfter);
  EXPECT_EQ(live.status_differs, 0);
  EXPECT_LE(live.max_m, 1e-6);
  EXPECT_LE(live.max_deg, 1e-6);
  EXPECT_EQ(final.compared, static_cast<int>(n));
  EXPECT_EQ(final.status_differs, 0);
  EXPECT_LE(final.max_m, 1e-6);
  EXPECT_LE(final.max_deg, 1e-6);
  // Without the replay the resumed session has lost its fixes (fix counts restart) and its
  // answers move: the comparison above would fail.
  EXPECT_GT(live_no_replay.status_differs, 0);
  EXPECT_GT(live_no_replay.max_m, 1e-3);
  if (!::testing::Test::HasFailure()) std::filesystem::remove_all(dir);  // kept to debug a failure
}

}  // namespace
}  // namespace geoloc::testing
