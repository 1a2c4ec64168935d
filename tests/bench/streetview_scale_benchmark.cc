// Street-view retrieval against growing maps (issue 11 goal: latency growth from 1,000 to
// 100,000 reference images <= 2x with a prior; the curve without one).
// For each size N a SQLite map file (TMPDIR) holds N street views on a square grid of streets
// (east-west streets 100 m apart, a view every 40 m, looking north) with their R*Tree
// footprints. The recognizer loads views by footprint as the server's StreetViewEngine does
// (PlaceRecognizer::CreateFromSource): ids from the store's QueryFootprints, positions from
// GetStreetView; the features of the 30 views of one street in the middle of the map are real
// SIFT of 30 synthetic facades (3000 per view), every other view gets synthetic descriptors:
// 3000 rows drawn from the SIFT of 60 other facades with +-3 noise per byte (seeded by id; the
// feature blobs of 100,000 views would not fit on disk, so they are generated on Load instead
// of read). A flight of 30 keyframes (12 m above the street, pitched 45 deg down, attitude
// known) runs along that street twice with a 90 m prior; every keyframe is timed end to end
// (extraction included). Reported per N: map build, recognizer creation, median latency of the
// keyframes whose cell was cached, the keyframes that loaded their cell, R*Tree query time,
// correct retrievals, cache contents and the process's peak resident memory.
// Without a prior (--global): the global index over all N views (sizes up to a few thousand:
// 1.5 MB of descriptors per view in memory).
// Usage: geoloc-streetview-scale [--sizes=1000,10000,100000] [--global=100,300,1000]
//        [--cell=M --margin=M --prefetch=M] (PlaceRecognizerOptions cell_size_m,
//        cell_margin_m, prefetch_m)
// Run under taskset -c 0 for the one-core figures.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/geo/geodetic.h"
#include "db/sqlite_database.h"
#include "engine/localization/streetview/place_recognizer.h"
#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc {
namespace {

namespace sv = streetview;

sv::PlaceRecognizerOptions& Options() {
  static auto* o = new sv::PlaceRecognizerOptions;
  return *o;
}
namespace svt = streetview::testing;

constexpr int kStreetViews = 30;  // real facades along the flown street
constexpr int kPoolFacades = 60;  // facades the synthetic descriptors are drawn from
constexpr int kFeatures = 3000;
const GeodeticPoint kOrigin{55.70, 13.19, 60.0};

double Now() {
  return std::chrono::duration<double, std::milli>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
double CpuMs() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
long PeakRssMb() {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::atol(line.c_str() + 6) / 1024;
  }
  return -1;
}
long RssMb() {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6) / 1024;
  }
  return -1;
}

const sv::ViewFeatures& FacadeFeatures(int i) {
  static auto* cache = new std::map<int, sv::ViewFeatures>;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache->find(i);
  if (it != cache->end()) return it->second;
  sv::VirtualViewOptions db_views;
  db_views.tilts_deg = {0};  // as geoloc-map import-streetview stores them
  db_views.max_features_per_view = kFeatures;
  return (*cache)[i] = *sv::ExtractViewFeatures(svt::Facade(i), svt::TestK(), db_views);
}

// The map: N views on a grid; the flown street is row rows/2, columns c0 .. c0 + 29.
struct Layout {
  int cols = 0, rows = 0, street_row = 0, street_c0 = 0;
  cv::Point2d Position(int r, int c) const { return {40.0 * c, 100.0 * r}; }
};

Layout MakeLayout(int n) {
  Layout l;
  l.cols = std::max(kStreetViews, static_cast<int>(std::lround(std::sqrt(n * 2.5))));
  l.rows = (n + l.cols - 1) / l.cols;
  l.street_row = l.rows / 2;
  l.street_c0 = (l.cols - kStreetViews) / 2;
  return l;
}

class SyntheticSource final : public sv::StreetViewSource {
 public:
  SyntheticSource(SqliteDatabase* db, const LocalFrame& frame) : db_(db), frame_(frame) {
    for (int f = 0; f < kPoolFacades; ++f) {
      const sv::ViewFeatures& pool = FacadeFeatures(kStreetViews + f);
      pool_.push_back(&pool);
    }
  }
  // Store id -> facade index of the flown street (real features), set by the map builder.
  std::map<int64_t, int> real;

  absl::StatusOr<std::vector<int64_t>> IdsIn(const sv::PlaceBox& box) override {
    const double t0 = Now();
    auto rows = db_->QueryFootprints(
        EnuBox{box.min_east_m, box.min_north_m, box.max_east_m, box.max_north_m},
        ReferenceKind::kStreetView, 10000000);
    if (!rows.ok()) return rows.status();
    std::vector<int64_t> ids;
    for (const ReferenceFootprint& r : *rows) ids.push_back(r.id);
    std::lock_guard<std::mutex> lock(mutex_);
    query_ms.push_back(Now() - t0);
    return ids;
  }
  absl::StatusOr<sv::StreetViewEntry> Load(int64_t id) override {
    auto rec = db_->GetStreetView(id);
    if (!rec.ok()) return rec.status();
    const Eigen::Vector3d p = frame_.ToEnu({rec->latitude_deg, rec->longitude_deg, rec->height_m});
    sv::StreetViewEntry e;
    e.id = id;
    e.position_enu = {p.x(), p.y()};
    auto it = real.find(id);
    if (it != real.end()) {
      e.features = FacadeFeatures(it->second);
      return e;
    }
    cv::RNG rng(static_cast<uint64_t>(id) * 2654435761ULL + 1);
    cv::Mat drawn(kFeatures, 128, CV_16S);
    e.features.keypoints.resize(kFeatures);
    for (int k = 0; k < kFeatures; ++k) {
      const sv::ViewFeatures& f = *pool_[rng.uniform(0, kPoolFacades)];
      const int row = rng.uniform(0, f.descriptors.rows);
      f.descriptors.row(row).convertTo(drawn.row(k), CV_16S);
      e.features.keypoints[k] = f.keypoints[row];
    }
    cv::Mat noise(kFeatures, 128, CV_16S);
    rng.fill(noise, cv::RNG::UNIFORM, -3, 4);
    drawn += noise;
    drawn.convertTo(e.features.descriptors, CV_8U);  // saturating
    e.features.view.assign(kFeatures, 0);
    e.features.views = {sv::VirtualView{}};
    return e;
  }

  std::vector<double> query_ms;

 private:
  SqliteDatabase* db_;
  LocalFrame frame_;
  std::vector<const sv::ViewFeatures*> pool_;
  std::mutex mutex_;
};

struct MapFile {
  std::unique_ptr<SqliteDatabase> db;
  std::unique_ptr<SyntheticSource> source;
  Layout layout;
  std::string path;
  double build_s = 0;
  ~MapFile() {
    db.reset();
    std::error_code ec;
    std::filesystem::remove(path, ec);
  }
};

std::unique_ptr<MapFile> BuildMap(int n) {
  auto m = std::make_unique<MapFile>();
  const char* tmp = std::getenv("TMPDIR");
  m->path = absl::StrFormat("%s/geoloc-sv-scale-%d-%d.sqlite", tmp ? tmp : "/tmp", n, getpid());
  std::filesystem::remove(m->path);
  const double t0 = Now();
  DatabaseOptions db_options;
  db_options.create_if_missing = true;
  m->db = std::move(*SqliteDatabase::Open(m->path, db_options));
  MapMeta meta;
  meta.origin_latitude_deg = kOrigin.latitude_deg;
  meta.origin_longitude_deg = kOrigin.longitude_deg;
  meta.origin_height_m = kOrigin.height_m;
  meta.crs = "EPSG:32633";
  if (absl::Status s = m->db->InitMap(meta); !s.ok()) {
    std::fprintf(stderr, "InitMap: %s\n", s.ToString().c_str());
    std::exit(1);
  }
  const LocalFrame frame(kOrigin);
  m->layout = MakeLayout(n);
  m->source = std::make_unique<SyntheticSource>(m->db.get(), frame);
  auto batch = m->db->BeginReferenceBatch();
  if (!batch.ok()) std::exit(1);
  const cv::Matx33d K = svt::TestK();
  // Looking north, level: camera x east, y down, z north.
  const Eigen::Quaterniond q(
      (Eigen::Matrix3d() << 1, 0, 0, 0, 0, 1, 0, -1, 0).finished());
  int made = 0;
  for (int r = 0; r < m->layout.rows && made < n; ++r) {
    for (int c = 0; c < m->layout.cols && made < n; ++c, ++made) {
      const cv::Point2d p = m->layout.Position(r, c);
      const GeodeticPoint g = frame.ToGeodetic(Eigen::Vector3d(p.x, p.y, 2));
      StreetViewRecord rec;
      rec.name = absl::StrFormat("sv_%d_%d", r, c);
      rec.latitude_deg = g.latitude_deg;
      rec.longitude_deg = g.longitude_deg;
      rec.height_m = g.height_m;
      rec.enu_from_cam_q[0] = q.w();
      rec.enu_from_cam_q[1] = q.x();
      rec.enu_from_cam_q[2] = q.y();
      rec.enu_from_cam_q[3] = q.z();
      rec.fx_px = K(0, 0);
      rec.fy_px = K(1, 1);
      rec.cx_px = K(0, 2);
      rec.cy_px = K(1, 2);
      rec.width_px = 640;
      rec.height_px = 480;
      rec.footprint = EnuBox{p.x - 35, p.y, p.x + 35, p.y + 60};  // 60 m ahead, 60 deg wide
      auto id = (*batch)->InsertStreetView(rec);
      if (!id.ok()) {
        std::fprintf(stderr, "insert: %s\n", id.status().ToString().c_str());
        std::exit(1);
      }
      const int k = c - m->layout.street_c0;
      if (r == m->layout.street_row && k >= 0 && k < kStreetViews) m->source->real[*id] = k;
    }
  }
  if (!(*batch)->Commit().ok()) std::exit(1);
  m->build_s = (Now() - t0) / 1e3;
  return m;
}

cv::Matx33d PitchedDownNorth(double pitch_deg) {
  const double a = pitch_deg * M_PI / 180.0;
  const cv::Vec3d x(1, 0, 0), z(0, std::cos(a), -std::sin(a));
  const cv::Vec3d y = z.cross(x);
  return {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
}

void RunWithPrior(int n, const std::vector<cv::Mat>& queries) {
  auto map = BuildMap(n);
  const double t0 = Now();
  auto recognizer = *sv::PlaceRecognizer::CreateFromSource(map->source.get(), Options());
  const double create_ms = Now() - t0;
  const long rss_start = RssMb();
  std::vector<double> warm_ms, warm_cpu, miss_ms;
  int correct = 0, total = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < kStreetViews; ++i) {
      const cv::Point2d truth =
          map->layout.Position(map->layout.street_row, map->layout.street_c0 + i);
      const sv::PlacePrior prior{{truth.x + 5, truth.y + 3}, 90};
      const double w0 = Now(), c0 = CpuMs();
      auto r = recognizer->Recognize(queries[i], svt::TestK(), prior, 0, PitchedDownNorth(45));
      const double wall = Now() - w0, cpu = CpuMs() - c0;
      if (!r.ok()) {
        std::fprintf(stderr, "recognize: %s\n", r.status().ToString().c_str());
        std::exit(1);
      }
      ++total;
      if (r->found) {
        auto it = map->source->real.find(r->best()->id);
        correct += it != map->source->real.end() && it->second == i;
      }
      if (r->index_built) {
        miss_ms.push_back(wall);
      } else {
        warm_ms.push_back(wall);
        warm_cpu.push_back(cpu);
      }
    }
  }
  const sv::PlaceCacheStats st = recognizer->cache_stats();
  std::printf(
      "| %d | %.1f s | %.2f ms | %.0f ms (%.0f ms CPU) | %zu x %.0f ms | %.2f ms | %d/%d | "
      "%zu cells, %.0f MB, %zu views loaded (%.0f ms load, %.0f ms index each), %zu evicted | "
      "%ld MB -> %ld MB (peak %ld MB) |\n",
      n, map->build_s, create_ms, Median(warm_ms), Median(warm_cpu), miss_ms.size(),
      Median(miss_ms), Median(map->source->query_ms), correct, total, st.cells,
      st.bytes / 1048576.0, st.loaded_views, st.load_ms / std::max<size_t>(1, st.builds),
      st.build_ms / std::max<size_t>(1, st.builds), st.evictions, rss_start, RssMb(),
      PeakRssMb());
  std::fflush(stdout);
}

void RunGlobal(int n, const std::vector<cv::Mat>& queries) {
  auto map = BuildMap(n);
  sv::PlaceRecognizerOptions options = Options();
  options.max_global_views = 1000000;
  options.max_cache_bytes = size_t{64} << 30;
  auto recognizer = *sv::PlaceRecognizer::CreateFromSource(map->source.get(), options);
  std::vector<double> ms, cpu;
  double build_ms = 0;
  int correct = 0, total = 0;
  for (int i = 0; i < 7; ++i) {
    const int target = (i * 7) % kStreetViews;
    const double w0 = Now(), c0 = CpuMs();
    auto r = recognizer->Recognize(queries[target], svt::TestK(), std::nullopt, 0,
                                   PitchedDownNorth(45));
    const double wall = Now() - w0;
    if (!r.ok()) {
      std::fprintf(stderr, "recognize: %s\n", r.status().ToString().c_str());
      std::exit(1);
    }
    if (r->index_built) {
      build_ms = r->index_ms;
      continue;
    }
    ms.push_back(wall);
    cpu.push_back(CpuMs() - c0);
    ++total;
    if (r->found) {
      auto it = map->source->real.find(r->best()->id);
      correct += it != map->source->real.end() && it->second == target;
    }
  }
  std::printf("| %d | %.0f ms (%.0f ms CPU) | %.1f s | %d/%d | %.0f MB | %ld MB |\n", n,
              Median(ms), Median(cpu), build_ms / 1e3, correct, total,
              recognizer->cache_stats().bytes / 1048576.0, PeakRssMb());
  std::fflush(stdout);
}

std::vector<int> ParseSizes(const std::string& arg) {
  std::vector<int> out;
  for (absl::string_view s : absl::StrSplit(arg, ',', absl::SkipEmpty())) {
    int v = 0;
    if (!absl::SimpleAtoi(s, &v) || v < kStreetViews) {
      std::fprintf(stderr, "bad size '%s' (integers >= %d)\n", std::string(s).c_str(),
                   kStreetViews);
      std::exit(2);
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace
}  // namespace geoloc

int main(int argc, char** argv) {
  using namespace geoloc;
  std::vector<int> sizes = {1000, 10000, 100000}, global;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--sizes=", 0) == 0) {
      sizes = ParseSizes(a.substr(8));
    } else if (a.rfind("--global=", 0) == 0) {
      global = ParseSizes(a.substr(9));
    } else if (a.rfind("--prefetch=", 0) == 0) {
      Options().prefetch_m = std::atof(a.c_str() + 11);
    } else if (a.rfind("--cell=", 0) == 0) {
      Options().cell_size_m = std::atof(a.c_str() + 7);
    } else if (a.rfind("--margin=", 0) == 0) {
      Options().cell_margin_m = std::atof(a.c_str() + 9);
    } else {
      std::fprintf(stderr,
                   "usage: %s [--sizes=N,...] [--global=N,...] [--cell=M] [--margin=M] "
                   "[--prefetch=M]\n",
                   argv[0]);
      return 2;
    }
  }
  if (absl::Status s = Options().Validate(); !s.ok()) {
    std::fprintf(stderr, "%s\n", s.ToString().c_str());
    return 2;
  }
  for (int f = 0; f < kStreetViews + kPoolFacades; ++f) FacadeFeatures(f);  // before timing
  std::vector<cv::Mat> queries;
  for (int i = 0; i < kStreetViews; ++i) {
    queries.push_back(
        svt::QueryImage(svt::Facade(i), svt::AirGroundHomography(20, 12, 45), 500 + i));
  }
  if (!sizes.empty()) {
    std::printf(
        "| street views | map build | recognizer creation | keyframe, cell cached (median) | "
        "keyframes loading their cell | R*Tree query (median) | correct | cache | RSS "
        "start -> end |\n|---|---|---|---|---|---|---|---|---|\n");
    for (int n : sizes) RunWithPrior(n, queries);
  }
  if (!global.empty()) {
    std::printf(
        "\n| street views, no prior | keyframe (median) | global index build | correct | "
        "index memory | peak RSS |\n|---|---|---|---|---|---|\n");
    for (int n : global) RunGlobal(n, queries);
  }
  return 0;
}
