// Map-side features of the orthophoto rendered finer than its tiles (the registrar's upsampled
// working resolution), on a lattice of square ENU cells anchored at multiples of the cell size
// and cached by (resolution level, cell). Consecutive keyframes over the same ground reuse the
// cells instead of rendering and extracting their own crop again (that cost 150 ms of a 300 ms
// registration in geoloc-ortho-benchmark's upsampled case).
#pragma once

#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <tuple>

#include "absl/status/statusor.h"
#include "common/image/feature_extractor.h"
#include "engine/localization/ortho_model.h"
#include "engine/localization/ortho_tile_cache.h"

namespace geoloc {

struct RenderedReferenceCacheOptions {
  FeatureOptions features;     // max_features is per cell
  bool root_sift = true;
  int cell_px = 512;           // core cell side, pixels at the cell's GSD
  int margin_px = 24;          // rendered around the core (features need context), then cut
  int capacity_cells = 96;     // LRU; 0 = no caching (every call renders)
  int max_tiles_per_cell = 16;
  absl::Status Validate() const;
};

class RenderedReferenceCache {
 public:
  // `tiles` must outlive the cache.
  RenderedReferenceCache(const OrthoTileCache* tiles, RenderedReferenceCacheOptions options)
      : tiles_(tiles), options_(std::move(options)) {}

  // The GSD cells are rendered at for a wanted `gsd_m`: quantised to 2^(k/4) m so nearby
  // requests share cells (at most 9 % finer or coarser than asked).
  static double LevelGsd(double gsd_m);

  // Features inside `region` of the ortho rendered at LevelGsd(gsd_m): the union of the cells
  // it touches, each cell's features strongest first. Store / extraction errors pass through.
  absl::StatusOr<ReferenceSet> Gather(const EnuBox& region, double gsd_m) const;

  uint64_t renders() const;  // cells rendered so far (misses)
  uint64_t hits() const;

 private:
  using Key = std::tuple<int, int64_t, int64_t>;  // level, cell x, cell y
  absl::StatusOr<std::shared_ptr<const ReferenceSet>> Cell(int level, int64_t ix, int64_t iy) const;

  const OrthoTileCache* tiles_;
  RenderedReferenceCacheOptions options_;
  mutable std::mutex mutex_;
  mutable std::list<Key> lru_;  // most recent first
  mutable std::map<Key, std::pair<std::shared_ptr<const ReferenceSet>, std::list<Key>::iterator>>
      cells_;
  mutable uint64_t renders_ = 0, hits_ = 0;
};

}  // namespace geoloc
