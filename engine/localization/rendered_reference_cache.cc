// RenderedReferenceCache (engine/localization/rendered_reference_cache.h). Cells are rendered
// outside the lock (two threads may render the same cell once each; the first stored wins).
#include "engine/localization/rendered_reference_cache.h"

#include <cmath>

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

absl::StatusOr<std::shared_ptr<const ReferenceSet>> RenderedReferenceCache::Cell(
    int level, int64_t ix, int64_t iy) const {
  const Key key{level, ix, iy};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cells_.find(key);
    if (it != cells_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second.second);
      ++hits_;
      return it->second.first;
    }
  }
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
    absl::StatusOr<ReferenceSet> all =
        RenderedReference(*tiles, grid, options_.features, options_.root_sift);
    if (!all.ok()) return all.status();
    std::vector<int> keep;
    for (int i = 0; i < static_cast<int>(all->enu.size()); ++i) {
      const Eigen::Vector2d& e = all->enu[i];
      if (e.x() >= core.min_east_m && e.x() < core.max_east_m && e.y() >= core.min_north_m &&
          e.y() < core.max_north_m) {
        keep.push_back(i);
      }
    }
    set->enu.reserve(keep.size());
    if (!keep.empty()) set->descriptors.create(static_cast<int>(keep.size()), all->descriptors.cols,
                                               all->descriptors.type());
    for (size_t k = 0; k < keep.size(); ++k) {
      set->enu.push_back(all->enu[keep[k]]);
      all->descriptors.row(keep[k]).copyTo(set->descriptors.row(static_cast<int>(k)));
    }
  }
  std::lock_guard<std::mutex> lock(mutex_);
  ++renders_;
  if (options_.capacity_cells == 0) return std::shared_ptr<const ReferenceSet>(set);
  auto [it, inserted] = cells_.try_emplace(key);
  if (!inserted) return it->second.first;  // another thread rendered it meanwhile
  lru_.push_front(key);
  it->second = {set, lru_.begin()};
  while (static_cast<int>(cells_.size()) > options_.capacity_cells) {
    cells_.erase(lru_.back());
    lru_.pop_back();
  }
  return std::shared_ptr<const ReferenceSet>(set);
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
  if (!rows.empty()) cv::vconcat(rows, out.descriptors);
  return out;
}

}  // namespace geoloc
