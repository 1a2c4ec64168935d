// Test fixtures for the evaluator: a tiny synthetic flight (5 frames flying east at 50 m) and
// a results directory with known errors, so tests compare against hand-computed values.
// Offsets (east, north, up) of the fused poses: seq 0 (3,0,0) LOCALIZED, seq 1 (0,4,0)
// LOCALIZED, seq 2 (3,4,2) PREDICTED, seq 3 (0,0,-1) PREDICTED, seq 4 NOT_INITIALIZED.
#pragma once

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "absl/strings/str_format.h"
#include "common/geo/geodetic.h"
#include "tests/eval/json_io.h"

namespace geoloc::eval::testing_util {

inline const GeodeticPoint kOrigin{47.3769, 8.5417, 500.0};

// A fresh empty directory under the gtest temp dir.
inline std::string MakeTempDir(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) /
      absl::StrFormat("geoloc_eval_%s_%s_%s", info->test_suite_name(), info->name(), name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

inline void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

// Forward-oblique camera looking east, 30 deg below the horizon (heading 90 deg).
inline Eigen::Quaterniond EastLookingCamera() {
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(0, -1, 0);  // image right = south
  r.col(2) = Eigen::Vector3d(c, 0, -s);  // optical axis
  r.col(1) = r.col(2).cross(r.col(0));   // image down
  return Eigen::Quaterniond(r);
}

// The camera rotated so that its compass heading grows by `delta_deg`.
inline Eigen::Quaterniond WithHeadingOffset(const Eigen::Quaterniond& q, double delta_deg) {
  return Eigen::AngleAxisd(-delta_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) * q;
}

inline Eigen::Vector3d TruthEnu(int seq) { return {10.0 * seq, 0.0, 50.0}; }

inline std::string GeoCells(const GeodeticPoint& g) {
  return absl::StrFormat("%.13f,%.13f,%.7f", g.latitude_deg, g.longitude_deg, g.height_m);
}
inline std::string QuatCells(const Eigen::Quaterniond& q) {
  return absl::StrFormat("%.12f,%.12f,%.12f,%.12f", q.w(), q.x(), q.y(), q.z());
}

// groundtruth.csv, vo.csv (0.5 VO units per metre, i.e. 2 m/unit), flight.json -> world_dir.
inline void WriteSyntheticFlight(const std::string& flight_dir, const std::string& world_dir) {
  const LocalFrame frame(kOrigin);
  std::string gt =
      "t,seq,latitude_deg,longitude_deg,height_m,east_m,north_m,up_m,qw,qx,qy,qz,agl_m\n";
  std::string vo = "# t tx ty tz qx qy qz qw\n";
  for (int seq = 0; seq < 5; ++seq) {
    const Eigen::Vector3d p = TruthEnu(seq);
    gt += absl::StrFormat("%.3f,%d,%s,%.4f,%.4f,%.4f,%s,50.0\n", 0.5 * seq, seq,
                          GeoCells(frame.ToGeodetic(p)), p.x(), p.y(), p.z(),
                          QuatCells(EastLookingCamera()));
    vo += absl::StrFormat("%.3f %.6f %.6f %.6f 0 0 0 1\n", 0.5 * seq, p.y() / 2, -p.z() / 2,
                          p.x() / 2);
  }
  WriteFile(flight_dir + "/groundtruth.csv", gt);
  WriteFile(flight_dir + "/vo.csv", vo);
  if (!world_dir.empty()) {
    WriteFile(flight_dir + "/flight.json",
              DumpJson(Json{{"world", world_dir}, {"profile", "test"}}));
    WriteFile(world_dir + "/world.json",
              DumpJson(Json{{"seed", 1},
                            {"origin",
                             {{"latitude_deg", kOrigin.latitude_deg},
                              {"longitude_deg", kOrigin.longitude_deg},
                              {"height_m", kOrigin.height_m}}}}));
  }
}

// poses.csv with the offsets in the file comment, heading offsets +2, -4, 0, +6 deg and
// metric_scale 2.2 / 1.9 on seq 0 / 1 (true 2.0); poses_live.csv with latencies 100..400 ms.
inline void WriteSyntheticResults(const std::string& results_dir) {
  const LocalFrame frame(kOrigin);
  const std::string header =
      "seq,timestamp_s,status,latitude_deg,longitude_deg,height_m,qw,qx,qy,qz,cov_ee,cov_en,cov_eu,"
      "cov_nn,cov_nu,cov_uu,heading_sigma_deg,metric_scale,fix_source,fix_count,acked,persisted,"
      "latency_ms,reason\n";
  const Eigen::Vector3d offsets[4] = {{3, 0, 0}, {0, 4, 0}, {3, 4, 2}, {0, 0, -1}};
  const double heading[4] = {2, -4, 0, 6};
  const char* status[4] = {"LOCALIZED", "LOCALIZED", "PREDICTED", "PREDICTED"};
  const char* scale[4] = {"2.2", "1.9", "", ""};
  std::string fused = header, live = header;
  for (int seq = 0; seq < 4; ++seq) {
    const std::string row =
        absl::StrFormat("%d,%.3f,%s,%s,%s,1,0,0,1,0,4,%.1f,%s,ortho,1,1,1,%d,\n", seq, 0.5 * seq,
                        status[seq], GeoCells(frame.ToGeodetic(TruthEnu(seq) + offsets[seq])),
                        QuatCells(WithHeadingOffset(EastLookingCamera(), heading[seq])), 1.5,
                        scale[seq], 100 * (seq + 1));
    fused += row;
    live += row;
  }
  fused += "4,2.000,NOT_INITIALIZED,,,,,,,,,,,,,,,,,0,1,1,,\"no VO yet, waiting\"\n";
  live += "4,2.000,NOT_INITIALIZED,,,,,,,,,,,,,,,,,0,1,1,,\"no VO yet, waiting\"\n";
  WriteFile(results_dir + "/poses.csv", fused);
  WriteFile(results_dir + "/poses_live.csv", live);
}

}  // namespace geoloc::eval::testing_util
