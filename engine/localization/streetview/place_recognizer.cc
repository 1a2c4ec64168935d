// Place recognition (engine/localization/streetview/place_recognizer.h).
#include "engine/localization/streetview/place_recognizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_format.h"

namespace geoloc::streetview {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// cvflann draws split dimensions from std::rand(): build under a lock with a fixed seed.
std::mutex& FlannBuildMutex() {
  static std::mutex* m = new std::mutex;
  return *m;
}

cv::UsacParams Usac(const PlaceRecognizerOptions& o, bool homography) {
  cv::UsacParams p;
  p.threshold = o.verify_threshold_px;
  p.confidence = o.confidence;
  p.maxIterations = o.max_iterations;
  p.randomGeneratorState = static_cast<int>(o.seed);
  p.isParallel = false;
  p.sampler = cv::SAMPLING_UNIFORM;
  p.score = cv::SCORE_METHOD_MSAC;
  p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
  p.loSampleSize = 16;
  p.loIterations = 15;
  if (o.usac_method == cv::USAC_MAGSAC) {
    p.score = cv::SCORE_METHOD_MAGSAC;
    p.loMethod = cv::LOCAL_OPTIM_SIGMA;
    p.loSampleSize = homography ? 75 : 50;
    p.loIterations = homography ? 15 : 10;
  } else if (o.usac_method == cv::USAC_ACCURATE) {
    p.loMethod = cv::LOCAL_OPTIM_GC;
    p.loSampleSize = 20;
    p.loIterations = 25;
  }
  return p;
}

double SampsonDistance(const cv::Matx33d& F, const cv::Point2f& a, const cv::Point2f& b) {
  const cv::Vec3d x(a.x, a.y, 1), y(b.x, b.y, 1);
  const cv::Vec3d Fx = F * x, Fty = F.t() * y;
  const double e = y.dot(Fx);
  const double d = Fx[0] * Fx[0] + Fx[1] * Fx[1] + Fty[0] * Fty[0] + Fty[1] * Fty[1];
  return d > 0 ? std::abs(e) / std::sqrt(d) : 1e300;
}

}  // namespace

absl::Status PlaceRecognizerOptions::Validate() const {
  if (absl::Status s = query_views.Validate(); !s.ok()) return s;
  if (absl::Status s = fine_match.Validate(); !s.ok()) return s;
  if (flann_trees < 1 || flann_checks < 1) {
    return absl::InvalidArgumentError("flann_trees and flann_checks must be >= 1");
  }
  if (knn < 1 || knn > 50) return absl::InvalidArgumentError("knn must be in [1, 50]");
  if (!(vote_ratio > 0 && vote_ratio <= 1)) {
    return absl::InvalidArgumentError("vote_ratio must be in (0, 1]");
  }
  if (candidates < 1) return absl::InvalidArgumentError("candidates (c) must be >= 1");
  if (usac_method != cv::USAC_DEFAULT && usac_method != cv::USAC_MAGSAC &&
      usac_method != cv::USAC_ACCURATE && usac_method != cv::USAC_FAST) {
    return absl::InvalidArgumentError("usac_method must be a cv::USAC_* flag");
  }
  if (!(verify_threshold_px > 0) || !(confidence > 0 && confidence < 1) || max_iterations < 1) {
    return absl::InvalidArgumentError(
        "verification needs threshold > 0, confidence in (0, 1), max_iterations >= 1");
  }
  if (min_inliers < 8) return absl::InvalidArgumentError("min_inliers must be >= 8");
  if (!(attitude_margin_deg >= 0 && attitude_margin_deg < 90)) {
    return absl::InvalidArgumentError("attitude_margin_deg must be in [0, 90)");
  }
  if (max_cell_level < 0 || max_cell_level > 20) {
    return absl::InvalidArgumentError("max_cell_level must be in [0, 20]");
  }
  if (max_global_views < 1) return absl::InvalidArgumentError("max_global_views must be >= 1");
  if (!(cell_size_m > 0) || !(cell_margin_m >= 0)) {
    return absl::InvalidArgumentError("cell_size_m must be > 0 and cell_margin_m >= 0");
  }
  return absl::OkStatus();
}

Verification VerifyCorrespondences(const std::vector<cv::Point2f>& a,
                                   const std::vector<cv::Point2f>& b,
                                   const PlaceRecognizerOptions& options) {
  Verification out;
  if (a.size() != b.size() || a.size() < 8) return out;
  std::vector<int> f_inliers, h_inliers;
  try {
    cv::Mat f_mask;
    cv::Mat F = cv::findFundamentalMat(a, b, f_mask, Usac(options, false));
    if (F.rows == 3 && F.cols == 3) {
      const cv::Matx33d Fm(F);
      for (size_t i = 0; i < a.size(); ++i) {
        // The epipolar check: USAC's inliers that also lie near their epipolar lines.
        if (f_mask.at<uchar>(static_cast<int>(i)) &&
            SampsonDistance(Fm, a[i], b[i]) <= options.verify_threshold_px) {
          f_inliers.push_back(static_cast<int>(i));
        }
      }
    }
  } catch (const cv::Exception&) {
    f_inliers.clear();
  }
  try {
    cv::Mat h_mask;
    cv::Mat H = cv::findHomography(a, b, h_mask, Usac(options, true));
    if (H.rows == 3 && H.cols == 3) {
      for (size_t i = 0; i < a.size(); ++i) {
        if (h_mask.at<uchar>(static_cast<int>(i))) h_inliers.push_back(static_cast<int>(i));
      }
    }
  } catch (const cv::Exception&) {
    h_inliers.clear();
  }
  if (h_inliers.size() >= 4 && h_inliers.size() >= f_inliers.size()) {
    out.model = "H";
    out.inliers = std::move(h_inliers);
  } else if (f_inliers.size() >= 8) {
    out.model = "F";
    out.inliers = std::move(f_inliers);
  }
  return out;
}

// The index of one area (or of everything): the RootSIFT rows of its street views back to
// back, one KD-forest over them for the voting search, and per street view a KD-forest over its
// own rows for the fine matching (built on first use).
struct PlaceRecognizer::Cell {
  struct View {
    int64_t id = 0;
    cv::Point2d position_enu;
    std::vector<cv::KeyPoint> keypoints;
    int row_begin = 0, rows = 0;
  };
  std::vector<View> views;
  cv::Mat descriptors;     // CV_32F
  std::vector<int> owner;  // view index per row
  std::unique_ptr<cv::flann::Index> flann;
  size_t bytes = 0;
  mutable std::mutex mutex;
  mutable std::vector<std::shared_ptr<cv::flann::Index>> view_index;
};

namespace {

// Create()'s database as a source: a linear scan (fine for the sizes kept in memory).
class VectorSource final : public StreetViewSource {
 public:
  explicit VectorSource(std::vector<StreetViewEntry> entries) : entries_(std::move(entries)) {
    std::sort(entries_.begin(), entries_.end(),
              [](const StreetViewEntry& a, const StreetViewEntry& b) { return a.id < b.id; });
  }
  absl::StatusOr<std::vector<int64_t>> IdsIn(const PlaceBox& b) override {
    std::vector<int64_t> ids;
    for (const StreetViewEntry& e : entries_) {
      const cv::Point2d& p = e.position_enu;
      if (p.x >= b.min_east_m && p.x <= b.max_east_m && p.y >= b.min_north_m &&
          p.y <= b.max_north_m) {
        ids.push_back(e.id);
      }
    }
    return ids;
  }
  absl::StatusOr<StreetViewEntry> Load(int64_t id) override {
    auto it = std::lower_bound(entries_.begin(), entries_.end(), id,
                               [](const StreetViewEntry& e, int64_t v) { return e.id < v; });
    if (it == entries_.end() || it->id != id) {
      return absl::NotFoundError(absl::StrFormat("street view %d not in the database", id));
    }
    return *it;
  }

 private:
  std::vector<StreetViewEntry> entries_;
};

absl::Status CheckEntry(const StreetViewEntry& e) {
  const ViewFeatures& f = e.features;
  if (!f.descriptors.empty() && (f.descriptors.cols != 128 || f.descriptors.type() != CV_8U)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("street view %d: descriptors are not SIFT's 128 bytes", e.id));
  }
  if (static_cast<size_t>(f.descriptors.rows) != f.keypoints.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "street view %d: %d descriptors for %d keypoints", e.id, f.descriptors.rows,
        f.keypoints.size()));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<PlaceRecognizer>> PlaceRecognizer::Create(
    std::vector<StreetViewEntry> entries, const PlaceRecognizerOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::set<int64_t> ids;
  for (const StreetViewEntry& e : entries) {
    if (!ids.insert(e.id).second) {
      return absl::InvalidArgumentError(absl::StrFormat("duplicate street view id %d", e.id));
    }
    if (absl::Status s = CheckEntry(e); !s.ok()) return s;
  }
  auto source = std::make_unique<VectorSource>(std::move(entries));
  std::unique_ptr<PlaceRecognizer> r(new PlaceRecognizer(source.get(), options));
  r->owned_source_ = std::move(source);
  auto global = r->BuildCell(std::nullopt);
  if (!global.ok()) return global.status();
  r->pinned_global_ = *global;
  return r;
}

absl::StatusOr<std::unique_ptr<PlaceRecognizer>> PlaceRecognizer::CreateFromSource(
    StreetViewSource* source, const PlaceRecognizerOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (source == nullptr) return absl::InvalidArgumentError("place recognizer needs a source");
  return std::unique_ptr<PlaceRecognizer>(new PlaceRecognizer(source, options));
}

PlaceCacheStats PlaceRecognizer::cache_stats() const {
  std::lock_guard<std::mutex> lock(cells_mutex_);
  return {cells_.size(), cache_bytes_, builds_,   evictions_,
          loaded_views_, load_ms_,    build_ms_, prefetched_};
}

absl::StatusOr<std::shared_ptr<const PlaceRecognizer::Cell>> PlaceRecognizer::BuildCell(
    const std::optional<PlaceBox>& box) const {
  const auto t_load = std::chrono::steady_clock::now();
  double convert_ms = 0;
  const PlaceBox everything{-1e300, -1e300, 1e300, 1e300};
  absl::StatusOr<std::vector<int64_t>> ids = source_->IdsIn(box ? *box : everything);
  if (!ids.ok()) return ids.status();
  if (!box && owned_source_ == nullptr && ids->size() > options_.max_global_views) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%d street views: more than max_global_views (%d) for a search without a position "
        "prior",
        ids->size(), options_.max_global_views));
  }
  auto cell = std::make_shared<Cell>();
  std::vector<cv::Mat> blocks;
  int rows = 0;
  for (int64_t id : *ids) {
    absl::StatusOr<StreetViewEntry> e = source_->Load(id);
    if (!e.ok()) return e.status();
    if (absl::Status s = CheckEntry(*e); !s.ok()) return s;
    const cv::Point2d& p = e->position_enu;
    if (box && !(p.x >= box->min_east_m && p.x <= box->max_east_m && p.y >= box->min_north_m &&
                 p.y <= box->max_north_m)) {
      continue;
    }
    Cell::View v;
    v.id = e->id;
    v.position_enu = p;
    v.keypoints = std::move(e->features.keypoints);
    v.row_begin = rows;
    v.rows = e->features.descriptors.rows;
    if (v.rows > 0) {
      const auto t_convert = std::chrono::steady_clock::now();
      blocks.push_back(MatchableDescriptors(e->features.descriptors, FeatureDetector::kSift,
                                            options_.root_sift));
      convert_ms += MsSince(t_convert);
      cell->owner.insert(cell->owner.end(), v.rows, static_cast<int>(cell->views.size()));
    }
    rows += v.rows;
    cell->views.push_back(std::move(v));
  }
  const double load_ms = MsSince(t_load) - convert_ms;
  const auto t_build = std::chrono::steady_clock::now();
  auto account = [&] {
    std::lock_guard<std::mutex> lock(cells_mutex_);
    loaded_views_ += ids->size();
    load_ms_ += load_ms;
    build_ms_ += convert_ms + MsSince(t_build);
  };
  cell->view_index.resize(cell->views.size());
  cell->bytes = sizeof(Cell);
  for (const Cell::View& v : cell->views) {
    cell->bytes += sizeof(v) + v.keypoints.size() * sizeof(cv::KeyPoint);
  }
  if (blocks.empty()) {
    account();
    return cell;
  }
  cv::vconcat(blocks, cell->descriptors);
  blocks.clear();
  // Descriptors, the owner column, and the KD-forests (the voting forest and, without
  // fine_match_from_votes, the per-view ones built later)
  // (cv::flann keeps its own copy of the rows; a KD-tree about 16 bytes per row).
  cell->bytes += 2 * cell->descriptors.total() * cell->descriptors.elemSize() +
                 cell->owner.size() * sizeof(int) +
                 static_cast<size_t>(rows) * 16 *
                     (options_.flann_trees + (options_.fine_match_from_votes
                                                  ? 0
                                                  : options_.fine_match.flann_trees));
  {
    std::lock_guard<std::mutex> lock(FlannBuildMutex());
    std::srand(options_.seed);
    cell->flann = std::make_unique<cv::flann::Index>(
        cell->descriptors, cv::flann::KDTreeIndexParams(options_.flann_trees),
        cvflann::FLANN_DIST_L2);
  }
  account();
  return cell;
}

absl::StatusOr<std::vector<cv::DMatch>> PlaceRecognizer::FineMatch(const cv::Mat& query,
                                                                   const Cell& cell,
                                                                   int view) const {
  const Cell::View& v = cell.views[view];
  const cv::Mat train = cell.descriptors.rowRange(v.row_begin, v.row_begin + v.rows);
  if (train.rows < options_.fine_match.flann_min_train) {
    return MatchDescriptors(query, train, options_.fine_match);  // brute force, exact
  }
  std::shared_ptr<cv::flann::Index> index;
  {
    std::lock_guard<std::mutex> lock(cell.mutex);
    index = cell.view_index[view];
  }
  if (!index) {
    {
      std::lock_guard<std::mutex> lock(FlannBuildMutex());
      std::srand(options_.fine_match.seed);
      index = std::make_shared<cv::flann::Index>(
          train, cv::flann::KDTreeIndexParams(options_.fine_match.flann_trees),
          cvflann::FLANN_DIST_L2);
    }
    std::lock_guard<std::mutex> lock(cell.mutex);
    if (!cell.view_index[view]) cell.view_index[view] = index;
    index = cell.view_index[view];
  }
  cv::Mat indices, dists;
  index->knnSearch(query, indices, dists, 2,
                   cv::flann::SearchParams(options_.fine_match.flann_checks));
  const double r2 = options_.fine_match.ratio * options_.fine_match.ratio;
  std::vector<cv::DMatch> matches;
  std::unordered_map<int, size_t> by_train;
  for (int i = 0; i < query.rows; ++i) {
    const int j = indices.at<int>(i, 0);
    if (j < 0) continue;
    const float d0 = dists.at<float>(i, 0), d1 = dists.at<float>(i, 1);
    if (options_.fine_match.ratio < 1 && !(d0 < r2 * d1)) continue;
    const cv::DMatch m(i, j, std::sqrt(std::max(0.0f, d0)));
    if (options_.fine_match.mutual) {
      auto [it, inserted] = by_train.emplace(j, matches.size());
      if (!inserted) {
        if (m.distance < matches[it->second].distance) matches[it->second] = m;
        continue;
      }
    }
    matches.push_back(m);
  }
  return matches;
}

std::vector<cv::DMatch> PlaceRecognizer::MatchesFromVotes(const cv::Mat& indices,
                                                          const cv::Mat& dists, int k,
                                                          const Cell& cell, int view) const {
  const double r2 = options_.fine_match.ratio * options_.fine_match.ratio;
  const int begin = cell.views[view].row_begin;
  std::vector<cv::DMatch> matches;
  std::unordered_map<int, size_t> by_train;
  for (int r = 0; r < indices.rows; ++r) {
    int row0 = -1;
    float d0 = 0, d1 = std::numeric_limits<float>::infinity();
    for (int j = 0; j < k; ++j) {
      const int row = indices.at<int>(r, j);
      if (row < 0 || cell.owner[row] != view) continue;
      if (row0 < 0) {
        row0 = row;
        d0 = dists.at<float>(r, j);
      } else {
        d1 = dists.at<float>(r, j);
        break;
      }
    }
    if (row0 < 0) continue;
    // Alone among the k: the candidate's second is at least the k-th neighbour's distance.
    if (std::isinf(d1)) d1 = dists.at<float>(r, k - 1);
    if (options_.fine_match.ratio < 1 && !(d0 < r2 * d1)) continue;
    const cv::DMatch m(r, row0 - begin, std::sqrt(std::max(0.0f, d0)));
    if (options_.fine_match.mutual) {
      auto [it, inserted] = by_train.emplace(m.trainIdx, matches.size());
      if (!inserted) {
        if (m.distance < matches[it->second].distance) matches[it->second] = m;
        continue;
      }
    }
    matches.push_back(m);
  }
  return matches;
}

int PlaceRecognizer::LevelFor(const std::optional<PlacePrior>& prior) const {
  if (!prior) return -1;
  for (int l = 0; l <= options_.max_cell_level; ++l) {
    if (prior->radius_m <= options_.cell_margin_m * std::ldexp(1.0, l)) return l;
  }
  return -1;
}

PlaceBox PlaceRecognizer::CellBox(const CellKey& key) const {
  const auto [level, cx, cy] = key;
  const double s = options_.cell_size_m * std::ldexp(1.0, level);
  const double m = options_.cell_margin_m * std::ldexp(1.0, level);
  return PlaceBox{cx * s - m, cy * s - m, (cx + 1) * s + m, (cy + 1) * s + m};
}

std::shared_ptr<const PlaceRecognizer::Cell> PlaceRecognizer::Insert(
    const CellKey& key, std::shared_ptr<const Cell> cell) const {
  std::lock_guard<std::mutex> lock(cells_mutex_);
  auto [it, inserted] = cells_.emplace(key, std::make_pair(cell, ++tick_));
  if (!inserted) return it->second.first;  // another thread built it meanwhile
  ++builds_;
  cache_bytes_ += cell->bytes;
  while (cache_bytes_ > options_.max_cache_bytes && cells_.size() > 1) {
    auto oldest = cells_.end();
    for (auto c = cells_.begin(); c != cells_.end(); ++c) {
      if (c->first != key && (oldest == cells_.end() || c->second.second < oldest->second.second)) {
        oldest = c;
      }
    }
    if (oldest == cells_.end()) break;
    cache_bytes_ -= oldest->second.first->bytes;
    cells_.erase(oldest);  // queries still holding it keep it alive
    ++evictions_;
  }
  return cell;
}

absl::StatusOr<std::shared_ptr<const PlaceRecognizer::Cell>> PlaceRecognizer::CellFor(
    const std::optional<PlacePrior>& prior, bool* built) const {
  *built = false;
  const int level = LevelFor(prior);
  if (level < 0 && pinned_global_) return pinned_global_;
  CellKey key{-1, 0, 0};
  std::optional<PlaceBox> box;
  if (level >= 0) {
    const double s = options_.cell_size_m * std::ldexp(1.0, level);
    key = CellKey{level, static_cast<int64_t>(std::floor(prior->centre_enu.x / s)),
                  static_cast<int64_t>(std::floor(prior->centre_enu.y / s))};
    box = CellBox(key);
  }
  std::shared_ptr<const Cell> found;
  {
    std::lock_guard<std::mutex> lock(cells_mutex_);
    auto it = cells_.find(key);
    if (it != cells_.end()) {
      it->second.second = ++tick_;
      found = it->second.first;
    }
  }
  if (!found) {
    // A prefetch of this very cell may be running: wait for it rather than build it twice.
    std::unique_lock<std::mutex> lock(prefetch_mutex_);
    prefetch_done_.wait(lock, [&] { return prefetch_running_ != key; });
    lock.unlock();
    std::lock_guard<std::mutex> cells_lock(cells_mutex_);
    auto it = cells_.find(key);
    if (it != cells_.end()) {
      it->second.second = ++tick_;
      found = it->second.first;
    }
  }
  if (!found) {
    absl::StatusOr<std::shared_ptr<const Cell>> cell = BuildCell(box);
    if (!cell.ok()) return cell.status();
    *built = true;
    found = Insert(key, *cell);
  }
  if (level >= 0 && options_.prefetch_m > 0) SchedulePrefetch(key, prior->centre_enu);
  return found;
}

void PlaceRecognizer::SchedulePrefetch(const CellKey& key, const cv::Point2d& centre) const {
  const auto [level, cx, cy] = key;
  const double s = options_.cell_size_m * std::ldexp(1.0, level);
  const double p = options_.prefetch_m * std::ldexp(1.0, level);
  const double fx = centre.x - cx * s, fy = centre.y - cy * s;  // in [0, s)
  const int dx0 = fx < p ? -1 : 0, dx1 = fx > s - p ? 1 : 0;
  const int dy0 = fy < p ? -1 : 0, dy1 = fy > s - p ? 1 : 0;
  std::vector<CellKey> wanted;
  for (int dx = dx0; dx <= dx1; ++dx) {
    for (int dy = dy0; dy <= dy1; ++dy) {
      if (dx != 0 || dy != 0) wanted.emplace_back(level, cx + dx, cy + dy);
    }
  }
  if (wanted.empty()) return;
  {
    std::lock_guard<std::mutex> lock(cells_mutex_);
    wanted.erase(std::remove_if(wanted.begin(), wanted.end(),
                                [&](const CellKey& k) { return cells_.count(k) > 0; }),
                 wanted.end());
  }
  if (wanted.empty()) return;
  std::lock_guard<std::mutex> lock(prefetch_mutex_);
  for (const CellKey& k : wanted) {
    if (k != prefetch_running_ &&
        std::find(prefetch_queue_.begin(), prefetch_queue_.end(), k) == prefetch_queue_.end()) {
      prefetch_queue_.push_back(k);
    }
  }
  if (!prefetch_thread_.joinable()) {
    prefetch_thread_ = std::thread([this] { PrefetchLoop(); });
  }
  prefetch_wake_.notify_one();
}

void PlaceRecognizer::PrefetchLoop() const {
  std::unique_lock<std::mutex> lock(prefetch_mutex_);
  while (true) {
    prefetch_wake_.wait(lock, [&] { return stop_ || !prefetch_queue_.empty(); });
    if (stop_) return;
    const CellKey key = prefetch_queue_.front();
    prefetch_queue_.pop_front();
    prefetch_running_ = key;
    lock.unlock();
    bool cached;
    {
      std::lock_guard<std::mutex> cells_lock(cells_mutex_);
      cached = cells_.count(key) > 0;
    }
    if (!cached) {
      // Errors are dropped: the query that needs the cell builds it and reports them.
      absl::StatusOr<std::shared_ptr<const Cell>> cell = BuildCell(CellBox(key));
      if (cell.ok()) {
        Insert(key, *cell);
        std::lock_guard<std::mutex> cells_lock(cells_mutex_);
        ++prefetched_;
      }
    }
    lock.lock();
    prefetch_running_ = CellKey{-2, 0, 0};
    prefetch_done_.notify_all();
  }
}

PlaceRecognizer::~PlaceRecognizer() {
  {
    std::lock_guard<std::mutex> lock(prefetch_mutex_);
    stop_ = true;
  }
  prefetch_wake_.notify_all();
  if (prefetch_thread_.joinable()) prefetch_thread_.join();
}

absl::StatusOr<PlaceRecognition> PlaceRecognizer::Recognize(
    const cv::Mat& grey, const cv::Matx33d& K, const std::optional<PlacePrior>& prior,
    int64_t exclude_id, const std::optional<cv::Matx33d>& enu_from_cam,
    const Features* zero_view) const {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<VirtualView> views = options_.query_views.Views();
  if (enu_from_cam && options_.views_from_attitude) {
    views = ViewsForAttitude(views, *enu_from_cam, options_.query_views.projection,
                             options_.attitude_margin_deg);
  }
  auto features = ExtractViewFeatures(grey, K, options_.query_views, views, zero_view);
  if (!features.ok()) return features.status();
  const double extract_ms = MsSince(t0);
  auto result = RecognizeFeatures(*features, prior, exclude_id);
  if (result.ok()) result->extract_ms = extract_ms;
  return result;
}

absl::StatusOr<PlaceRecognition> PlaceRecognizer::RecognizeFeatures(
    const ViewFeatures& query, const std::optional<PlacePrior>& prior, int64_t exclude_id) const {
  if (prior && !(prior->radius_m > 0)) {
    return absl::InvalidArgumentError("place prior radius must be > 0");
  }
  if (static_cast<size_t>(query.descriptors.rows) != query.keypoints.size() ||
      query.view.size() != query.keypoints.size() ||
      (!query.descriptors.empty() && query.descriptors.cols != 128)) {
    return absl::InvalidArgumentError("query view features are inconsistent (SIFT expected)");
  }
  PlaceRecognition out;
  out.query_features = query.descriptors.rows;
  out.query_views = static_cast<int>(query.views.size());
  auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::shared_ptr<const Cell>> cell_or = CellFor(prior, &out.index_built);
  if (!cell_or.ok()) return cell_or.status();
  const Cell& cell = **cell_or;
  out.index_ms = MsSince(t0);
  std::vector<char> eligible(cell.views.size(), 0);
  for (size_t i = 0; i < cell.views.size(); ++i) {
    if (cell.views[i].id == exclude_id && exclude_id != 0) continue;
    if (prior) {
      const cv::Point2d d = cell.views[i].position_enu - prior->centre_enu;
      if (std::hypot(d.x, d.y) > prior->radius_m) continue;
    }
    eligible[i] = 1;
    ++out.searched_images;
  }
  if (out.searched_images == 0 || query.descriptors.empty()) return out;

  // Steps 3-4: ANN over the database and the (image, query view) histogram.
  t0 = std::chrono::steady_clock::now();
  const cv::Mat q = MatchableDescriptors(query.descriptors, FeatureDetector::kSift,
                                         options_.root_sift);
  const int views = std::max<int>(1, static_cast<int>(query.views.size()));
  std::unordered_map<int, std::vector<double>> histogram;  // image -> votes per query view
  cv::Mat indices, dists;
  int knn = 0;
  if (cell.flann) {
    knn = std::min<int>(options_.knn, cell.descriptors.rows);
    const int k = knn;
    cell.flann->knnSearch(q, indices, dists, k, cv::flann::SearchParams(options_.flann_checks));
    std::vector<int> seen;
    for (int r = 0; r < q.rows; ++r) {
      const float dk = dists.at<float>(r, k - 1);
      const double limit = options_.vote_ratio * options_.vote_ratio * dk;  // squared L2
      seen.clear();
      for (int j = 0; j < k; ++j) {
        const int row = indices.at<int>(r, j);
        if (row < 0) continue;
        if (k > 1 && dists.at<float>(r, j) > limit) break;
        const int image = cell.owner[row];
        if (!eligible[image] || std::find(seen.begin(), seen.end(), image) != seen.end()) continue;
        seen.push_back(image);
      }
      const double weight = options_.split_votes && !seen.empty() ? 1.0 / seen.size() : 1.0;
      const int v = std::clamp(query.view[r], 0, views - 1);
      for (int image : seen) {
        auto& bins = histogram[image];
        if (bins.empty()) bins.assign(views, 0.0);
        bins[v] += weight;
      }
    }
  }
  std::vector<std::pair<PlaceCandidate, int>> ranked;  // + the cell's view index
  std::unordered_map<int64_t, double> score;  // id -> peak bin (unrounded)
  for (const auto& [image, bins] : histogram) {
    PlaceCandidate c;
    c.id = cell.views[image].id;
    c.position_enu = cell.views[image].position_enu;
    const auto peak = std::max_element(bins.begin(), bins.end());
    c.votes = static_cast<int>(std::lround(*peak));
    c.peak_view = static_cast<int>(peak - bins.begin());
    score[c.id] = *peak;
    ranked.emplace_back(std::move(c), image);
  }
  std::sort(ranked.begin(), ranked.end(), [&](const auto& a, const auto& b) {
    const double sa = score.at(a.first.id), sb = score.at(b.first.id);
    return sa != sb ? sa > sb : a.first.id < b.first.id;
  });
  if (ranked.size() > static_cast<size_t>(options_.candidates)) {
    ranked.resize(options_.candidates);
  }
  out.search_ms = MsSince(t0);

  // Step 5a: fine matching per candidate.
  t0 = std::chrono::steady_clock::now();
  std::vector<std::vector<cv::Point2f>> pts_q(ranked.size()), pts_r(ranked.size());
  for (size_t k = 0; k < ranked.size(); ++k) {
    PlaceCandidate& c = ranked[k].first;
    const int image = ranked[k].second;
    absl::StatusOr<std::vector<cv::DMatch>> matches =
        options_.fine_match_from_votes ? MatchesFromVotes(indices, dists, knn, cell, image)
                                       : FineMatch(q, cell, image);
    if (!matches.ok()) return matches.status();
    std::unordered_set<int64_t> used;  // a point found in several views matches once
    const auto& ref = cell.views[image].keypoints;
    for (const cv::DMatch& m : *matches) {
      const cv::Point2f pa = query.keypoints[m.queryIdx].pt, pb = ref[m.trainIdx].pt;
      const int64_t key = (static_cast<int64_t>(std::lround(pa.x)) * 8192 +
                           std::lround(pa.y)) * 67108864LL +
                          static_cast<int64_t>(std::lround(pb.x)) * 8192 + std::lround(pb.y);
      if (!used.insert(key).second) continue;
      pts_q[k].push_back(pa);
      pts_r[k].push_back(pb);
    }
    c.matches = static_cast<int>(pts_q[k].size());
  }
  out.match_ms = MsSince(t0);

  // Steps 5b-6: verification, most fine matches first, best by inliers.
  t0 = std::chrono::steady_clock::now();
  std::vector<size_t> order(ranked.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  if (options_.early_exit) {
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return ranked[a].first.matches > ranked[b].first.matches;
    });
  }
  int best_inliers = 0;
  for (size_t k : order) {
    PlaceCandidate& c = ranked[k].first;
    if (options_.early_exit &&
        (c.matches < options_.min_inliers || c.matches < best_inliers)) {
      continue;  // cannot be a match, or cannot beat (nor tie) the best verified so far
    }
    Verification v = VerifyCorrespondences(pts_q[k], pts_r[k], options_);
    ++out.verified;
    c.model = v.model;
    c.inliers = static_cast<int>(v.inliers.size());
    best_inliers = std::max(best_inliers, c.inliers);
    for (int i : v.inliers) {
      c.query_px.push_back(pts_q[k][i]);
      c.reference_px.push_back(pts_r[k][i]);
    }
  }
  out.candidates.reserve(ranked.size());
  for (auto& [c, image] : ranked) out.candidates.push_back(std::move(c));
  std::stable_sort(out.candidates.begin(), out.candidates.end(),
                   [](const PlaceCandidate& a, const PlaceCandidate& b) {
                     return a.inliers != b.inliers ? a.inliers > b.inliers : a.votes > b.votes;
                   });
  out.verify_ms = MsSince(t0);
  out.found = !out.candidates.empty() && out.candidates.front().inliers >= options_.min_inliers;
  return out;
}

}  // namespace geoloc::streetview
