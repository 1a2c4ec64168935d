// RenderedReferenceCache (engine/localization/rendered_reference_cache.h). Cells are rendered
// outside the lock; a caller that needs a cell another is rendering waits for that render.
#include "engine/localization/rendered_reference_cache.h"

#include <cmath>
#include <exception>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status RenderedReferenceCacheOptions::Validate() const {
  if (absl::Status s = features.Validate(); !s.ok()) return s;
  if (cell_px < 64 || margin_px < 0 || capacity_cells < 0 || max_tiles_per_cell < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("rendered cells need cell_px >= 64, margin_px >= 0, capacity >= 0 and at "
                     "least one tile, got ", cell_px, ", ", margin_px, ", ", capacity_cells, ", ",
                     max_tiles_per_cell));
  }
  return absl::OkStatus();
}

namespace {
int Level(double gsd_m) { return static_cast<int>(std::lround(4 * std::log2(gsd_m))); }
double GsdOfLevel(int level) { return std::exp2(level / 4.0); }
}  // namespace

double RenderedReferenceCache::LevelGsd(double gsd_m) { return GsdOfLevel(Level(gsd_m)); }

uint64_t RenderedReferenceCache::renders() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return renders_;
}

uint64_t RenderedReferenceCache::hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return hits_;
}

uint64_t RenderedReferenceCache::shared_renders() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return shared_renders_;
}

size_t RenderedReferenceCache::cached_cells() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return cells_.size();
}

size_t RenderedReferenceCache::cached_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

size_t RenderedReferenceCache::CellBytes(const ReferenceSet& set) {
  return set.descriptors.total() * set.descriptors.elemSize() +
         set.enu.size() * sizeof(Eigen::Vector2d) + sizeof(set);
}

RenderedReferenceCache::CellResult RenderedReferenceCache::RenderCell(int level, int64_t ix,
                                                                      int64_t iy) const {
  const double gsd = GsdOfLevel(level);
  const double side = options_.cell_px * gsd, margin = options_.margin_px * gsd;
  const EnuBox core{ix * side, iy * side, (ix + 1) * side, (iy + 1) * side};
  const EnuBox rendered{core.min_east_m - margin, core.min_north_m - margin,
                        core.max_east_m + margin, core.max_north_m + margin};
  absl::StatusOr<std::vector<std::shared_ptr<const OrthoTileData>>> tiles = tiles_->Tiles(
      rendered, Eigen::Vector2d((ix + 0.5) * side, (iy + 0.5) * side), options_.max_tiles_per_cell);
  if (!tiles.ok()) return tiles.status();
  auto set = std::make_shared<ReferenceSet>();
  if (!tiles->empty()) {
    EnuGrid grid;
    grid.min_east_m = rendered.min_east_m;
    grid.max_north_m = rendered.max_north_m;
    grid.gsd_m = gsd;
    grid.width = grid.height = options_.cell_px + 2 * options_.margin_px;
    // Without RootSIFT: SIFT rows come back as the detector's 8-bit values in floats, kept as
    // 8-bit (exact); Gather makes them matchable.
    absl::StatusOr<ReferenceSet> all =
        RenderedReference(*tiles, grid, options_.features, /*root_sift=*/false);
    if (!all.ok()) return all.status();
    cv::Mat compact = all->descriptors;
    if (!compact.empty() && compact.depth() != CV_8U) compact.convertTo(compact, CV_8U);
    std::vector<int> keep;
    for (int i = 0; i < static_cast<int>(all->enu.size()); ++i) {
      const Eigen::Vector2d& e = all->enu[i];
      if (e.x() >= core.min_east_m && e.x() < core.max_east_m && e.y() >= core.min_north_m &&
          e.y() < core.max_north_m) {
        keep.push_back(i);
      }
    }
    set->enu.reserve(keep.size());
    if (!keep.empty()) {
      set->descriptors.create(static_cast<int>(keep.size()), compact.cols, compact.type());
    }
    for (size_t k = 0; k < keep.size(); ++k) {
      set->enu.push_back(all->enu[keep[k]]);
      compact.row(keep[k]).copyTo(set->descriptors.row(static_cast<int>(k)));
    }
  }
  return std::shared_ptr<const ReferenceSet>(std::move(set));
}

RenderedReferenceCache::CellResult RenderedReferenceCache::Cell(int level, int64_t ix,
                                                                int64_t iy) const {
  const Key key{level, ix, iy};
  std::shared_ptr<Pending> pending;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    auto it = cells_.find(key);
    if (it != cells_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.second);
      ++hits_;
      return it->second.first;
    }
    if (options_.capacity_cells > 0) {
      auto p = pending_.find(key);
      if (p != pending_.end()) {
        // Another caller is rendering this cell: the same features, so wait for them.
        const std::shared_ptr<Pending> other = p->second;
        ++shared_renders_;
        rendered_cv_.wait(lock, [&] { return other->ready; });
        return other->result;
      }
      pending = std::make_shared<Pending>();
      pending_.emplace(key, pending);
    }
  }
  CellResult result = absl::InternalError("rendered reference cell failed");
  try {
    result = RenderCell(level, ix, iy);
  } catch (const std::exception& e) {  // waiters must be woken whatever happens
    result = absl::InternalError(absl::StrCat("rendered reference cell: ", e.what()));
  }
  std::lock_guard<std::mutex> lock(mutex_);
  ++renders_;
  if (pending) {
    pending->result = result;
    pending->ready = true;
    pending_.erase(key);
    rendered_cv_.notify_all();
  }
  if (!result.ok() || options_.capacity_cells == 0) return result;
  auto [it, inserted] = cells_.try_emplace(key);
  if (!inserted) return it->second.first;
  lru_.push_front(key);
  it->second = {*result, lru_.begin()};
  bytes_ += CellBytes(**result);
  // The newest cell stays even when it alone passes the byte cap (the caller holds it).
  while (cells_.size() > 1 &&
         (static_cast<int>(cells_.size()) > options_.capacity_cells ||
          (options_.capacity_bytes > 0 && bytes_ > options_.capacity_bytes))) {
    auto oldest = cells_.find(lru_.back());
    bytes_ -= CellBytes(*oldest->second.first);
    cells_.erase(oldest);
    lru_.pop_back();
  }
  return result;
}

absl::StatusOr<ReferenceSet> RenderedReferenceCache::Gather(const EnuBox& region,
                                                            double gsd_m) const {
  if (!(gsd_m > 0) || !(region.max_east_m > region.min_east_m) ||
      !(region.max_north_m > region.min_north_m)) {
    return absl::InvalidArgumentError("rendered reference: empty region or GSD <= 0");
  }
  if (absl::Status s = options_.Validate(); !s.ok()) return s;
  const int level = Level(gsd_m);
  const double side = options_.cell_px * GsdOfLevel(level);
  const int64_t x0 = static_cast<int64_t>(std::floor(region.min_east_m / side));
  const int64_t x1 = static_cast<int64_t>(std::floor(region.max_east_m / side));
  const int64_t y0 = static_cast<int64_t>(std::floor(region.min_north_m / side));
  const int64_t y1 = static_cast<int64_t>(std::floor(region.max_north_m / side));
  std::vector<std::shared_ptr<const ReferenceSet>> cells;
  size_t total = 0;
  for (int64_t iy = y0; iy <= y1; ++iy) {
    for (int64_t ix = x0; ix <= x1; ++ix) {
      absl::StatusOr<std::shared_ptr<const ReferenceSet>> cell = Cell(level, ix, iy);
      if (!cell.ok()) return cell.status();
      total += (*cell)->enu.size();
      cells.push_back(*std::move(cell));
    }
  }
  ReferenceSet out;
  out.enu.reserve(total);
  std::vector<cv::Mat> rows;
  for (const auto& cell : cells) {
    for (int i = 0; i < static_cast<int>(cell->enu.size()); ++i) {
      const Eigen::Vector2d& e = cell->enu[i];
      if (e.x() < region.min_east_m || e.x() > region.max_east_m || e.y() < region.min_north_m ||
          e.y() > region.max_north_m) {
        continue;
      }
      out.enu.push_back(e);
      rows.push_back(cell->descriptors.row(i));
    }
  }
  if (!rows.empty()) {
    cv::vconcat(rows, out.descriptors);
    // Cells hold SIFT as 8-bit: the matchable rows (RootSIFT) are made here, the same floats a
    // render with RootSIFT gives.
    if (!IsBinaryDetector(options_.features.detector)) {
      out.descriptors =
          MatchableDescriptors(out.descriptors, options_.features.detector, options_.root_sift);
    }
  }
  return out;
}

}  // namespace geoloc
