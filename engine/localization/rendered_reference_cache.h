// Map-side features of the orthophoto rendered finer than its tiles (the registrar's upsampled
// working resolution), on a lattice of square ENU cells anchored at multiples of the cell size
// and cached by (resolution level, cell). Consecutive keyframes over the same ground reuse the
// cells instead of rendering and extracting their own crop again (that cost 150 ms of a 300 ms
// registration in geoloc-ortho-benchmark's upsampled case). Cells keep SIFT descriptors as the
// detector's 8-bit values (a quarter of the matchable float rows) and Gather turns the gathered
// rows into RootSIFT, the same floats as before; concurrent callers that need a cell being
// rendered wait for that render instead of rendering it again (fleets over the same ground).
#pragma once

#include <condition_variable>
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
  // And at most this many bytes of cells (ReferenceSet descriptors + positions); 0 = no byte cap.
  size_t capacity_bytes = size_t{256} << 20;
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
  // Cells another caller was rendering when asked for: waited for, not rendered again.
  uint64_t shared_renders() const;
  size_t cached_cells() const;
  size_t cached_bytes() const;

 private:
  using Key = std::tuple<int, int64_t, int64_t>;  // level, cell x, cell y
  using CellResult = absl::StatusOr<std::shared_ptr<const ReferenceSet>>;
  // A render in progress: the first caller renders, later ones wait on `done`.
  struct Pending {
    bool ready = false;
    CellResult result = absl::UnknownError("cell render not finished");
  };
  // The cell's features; descriptors 8-bit for SIFT (MatchableDescriptors in Gather).
  CellResult Cell(int level, int64_t ix, int64_t iy) const;
  CellResult RenderCell(int level, int64_t ix, int64_t iy) const;
  static size_t CellBytes(const ReferenceSet& set);

  const OrthoTileCache* tiles_;
  RenderedReferenceCacheOptions options_;
  mutable std::mutex mutex_;
  mutable std::list<Key> lru_;  // most recent first
  mutable std::map<Key, std::pair<std::shared_ptr<const ReferenceSet>, std::list<Key>::iterator>>
      cells_;
  mutable std::map<Key, std::shared_ptr<Pending>> pending_;
  mutable std::condition_variable rendered_cv_;
  mutable uint64_t renders_ = 0, hits_ = 0, shared_renders_ = 0;
  mutable size_t bytes_ = 0;
};

}  // namespace geoloc
