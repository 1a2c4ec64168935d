// OrthoTileCache (engine/localization/ortho_tile_cache.h). Loading happens outside the lock, so
// two threads may decode the same tile once each; the first one inserted wins.
#include "engine/localization/ortho_tile_cache.h"

#include <algorithm>
#include <cstring>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/geo/raster_georeference.h"

namespace geoloc {

size_t OrthoTileData::bytes() const {
  return gray.total() + descriptors.total() * descriptors.elemSize() +
         keypoints_enu.size() * sizeof(Eigen::Vector2d) + sizeof(*this);
}

absl::StatusOr<std::shared_ptr<const OrthoTileData>> OrthoTileCache::LoadTile(int64_t id) const {
  absl::StatusOr<OrthoTileRecord> record = store_->GetOrthoTile(id);
  if (!record.ok()) return record.status();
  auto tile = std::make_shared<OrthoTileData>();
  tile->id = id;
  tile->name = record->name;
  tile->footprint = record->footprint;
  tile->centre =
      Eigen::Vector2d(0.5 * (record->footprint.min_east_m + record->footprint.max_east_m),
                      0.5 * (record->footprint.min_north_m + record->footprint.max_north_m));
  try {
    const std::vector<uchar> bytes(record->image_png.begin(), record->image_png.end());
    tile->gray = bytes.empty() ? cv::Mat() : cv::imdecode(bytes, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    tile->gray = cv::Mat();
  }
  if (tile->gray.empty()) {
    return absl::DataLossError(
        absl::StrCat("ortho tile ", record->name, " image cannot be decoded"));
  }
  RasterGrid grid;
  grid.crs = record->crs;
  std::memcpy(grid.geotransform, record->geotransform, sizeof(grid.geotransform));
  grid.width_px = tile->gray.cols;
  grid.height_px = tile->gray.rows;
  absl::StatusOr<RasterToEnu> map = RasterToEnu::Create(grid, frame_, 64);
  if (!map.ok()) {
    return absl::DataLossError(
        absl::StrCat("ortho tile ", record->name, ": ", map.status().message()));
  }
  tile->gsd_m = map->gsd_m();
  // OpenCV pixel (x, y) is GDAL's continuous (x + 0.5, y + 0.5).
  tile->enu_from_pixel = map->affine_enu_from_pixel();
  tile->enu_from_pixel.col(2) += 0.5 * (tile->enu_from_pixel.col(0) + tile->enu_from_pixel.col(1));

  const FeatureDetector detector = options_.tile_features.detector;
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  absl::StatusOr<FeatureRecord> stored =
      store_->GetFeatures(ReferenceKind::kOrthoTile, id, FeatureDetectorName(detector));
  if (stored.ok()) {
    absl::StatusOr<std::vector<cv::KeyPoint>> kp =
        DecodeKeypoints(stored->keypoints, stored->count);
    absl::StatusOr<cv::Mat> desc =
        DecodeDescriptors(stored->descriptors, stored->count, stored->descriptor_bytes);
    if (!kp.ok() || !desc.ok()) {
      return absl::DataLossError(
          absl::StrCat("ortho tile ", record->name, " features are corrupt"));
    }
    keypoints = std::move(*kp);
    descriptors = std::move(*desc);
    tile->features_from_store = true;
  } else if (absl::IsNotFound(stored.status())) {
    absl::StatusOr<Features> extracted = ExtractFeatures(tile->gray, options_.tile_features);
    if (!extracted.ok()) return extracted.status();
    keypoints = std::move(extracted->keypoints);
    descriptors = std::move(extracted->descriptors);
  } else {
    return stored.status();
  }
  tile->keypoints_enu.reserve(keypoints.size());
  for (const cv::KeyPoint& kp : keypoints) {
    tile->keypoints_enu.push_back(map->EnuAt(kp.pt.x + 0.5, kp.pt.y + 0.5));
  }
  tile->descriptors = MatchableDescriptors(descriptors, detector, options_.root_sift);
  return std::shared_ptr<const OrthoTileData>(std::move(tile));
}

absl::StatusOr<std::vector<std::shared_ptr<const OrthoTileData>>> OrthoTileCache::Tiles(
    const EnuBox& box, const Eigen::Vector2d& near, int max_tiles) const {
  absl::StatusOr<std::vector<ReferenceFootprint>> found =
      store_->QueryFootprints(box, ReferenceKind::kOrthoTile, 100000);
  if (!found.ok()) return found.status();
  auto distance = [&](const ReferenceFootprint& f) {
    const double e = 0.5 * (f.footprint.min_east_m + f.footprint.max_east_m) - near.x();
    const double n = 0.5 * (f.footprint.min_north_m + f.footprint.max_north_m) - near.y();
    return e * e + n * n;
  };
  std::stable_sort(found->begin(), found->end(),
                   [&](const ReferenceFootprint& a, const ReferenceFootprint& b) {
                     return distance(a) < distance(b);
                   });
  if (static_cast<int>(found->size()) > max_tiles) found->resize(max_tiles);
  std::vector<std::shared_ptr<const OrthoTileData>> tiles;
  for (const ReferenceFootprint& f : *found) {
    std::shared_ptr<const OrthoTileData> tile;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = tiles_.find(f.id);
      if (it != tiles_.end()) {
        lru_.splice(lru_.begin(), lru_, it->second.second);
        tile = it->second.first;
        ++hits_;
      }
    }
    if (!tile) {
      absl::StatusOr<std::shared_ptr<const OrthoTileData>> loaded = LoadTile(f.id);
      if (!loaded.ok()) return loaded.status();
      tile = *loaded;
      std::lock_guard<std::mutex> lock(mutex_);
      ++misses_;
      if (options_.capacity_tiles > 0 && tiles_.find(f.id) == tiles_.end()) {
        lru_.push_front(f.id);
        tiles_[f.id] = {tile, lru_.begin()};
        bytes_ += tile->bytes();
        // The newest tile stays even when it alone passes the byte cap (the query holds it).
        while (tiles_.size() > 1 &&
               (static_cast<int>(tiles_.size()) > options_.capacity_tiles ||
                (options_.capacity_bytes > 0 && bytes_ > options_.capacity_bytes))) {
          auto oldest = tiles_.find(lru_.back());
          bytes_ -= oldest->second.first->bytes();
          tiles_.erase(oldest);
          lru_.pop_back();
        }
      }
    }
    tiles.push_back(std::move(tile));
  }
  return tiles;
}

absl::StatusOr<std::vector<std::shared_ptr<const DemRaster>>> OrthoTileCache::Dems(
    const EnuBox& box) const {
  absl::StatusOr<std::vector<DemTileRecord>> records = store_->QueryDemTiles(box, 64);
  if (!records.ok()) return records.status();
  std::vector<std::shared_ptr<const DemRaster>> dems;
  for (const DemTileRecord& record : *records) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = dems_.find(record.id);
      if (it != dems_.end()) {
        dems.push_back(it->second);
        continue;
      }
    }
    absl::StatusOr<std::shared_ptr<const DemRaster>> dem = DemRaster::Create(record, frame_);
    if (!dem.ok()) return dem.status();
    std::lock_guard<std::mutex> lock(mutex_);
    if (dems_.size() > 256) dems_.clear();  // DEM tiles are few; a crude bound suffices
    dems_.emplace(record.id, *dem);
    dems.push_back(*dem);
  }
  return dems;
}

uint64_t OrthoTileCache::hits() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return hits_;
}

uint64_t OrthoTileCache::misses() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return misses_;
}

size_t OrthoTileCache::cached_tiles() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return tiles_.size();
}

size_t OrthoTileCache::cached_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

}  // namespace geoloc

namespace geoloc {

cv::Matx33d EnuGrid::EnuFromPixel() const {
  return cv::Matx33d(gsd_m, 0, min_east_m + 0.5 * gsd_m, 0, -gsd_m, max_north_m - 0.5 * gsd_m, 0, 0,
                     1);
}

cv::Matx33d EnuGrid::PixelFromEnu() const { return EnuFromPixel().inv(); }

void RenderOrtho(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                 const EnuGrid& grid, cv::Mat* gray, cv::Mat* mask) {
  *gray = cv::Mat(grid.height, grid.width, CV_8UC1, cv::Scalar(0));
  *mask = cv::Mat(grid.height, grid.width, CV_8UC1, cv::Scalar(0));
  const cv::Matx33d pixel_from_enu = grid.PixelFromEnu();
  for (auto it = tiles.rbegin(); it != tiles.rend(); ++it) {  // first tile painted last
    const OrthoTileData& tile = **it;
    if (tile.footprint.max_east_m < grid.min_east_m ||
        tile.footprint.min_east_m > grid.min_east_m + grid.width * grid.gsd_m ||
        tile.footprint.max_north_m < grid.max_north_m - grid.height * grid.gsd_m ||
        tile.footprint.min_north_m > grid.max_north_m) {
      continue;
    }
    const Eigen::Matrix<double, 2, 3>& a = tile.enu_from_pixel;
    const cv::Matx33d enu_from_tile(a(0, 0), a(0, 1), a(0, 2), a(1, 0), a(1, 1), a(1, 2), 0, 0, 1);
    const cv::Matx33d grid_from_tile = pixel_from_enu * enu_from_tile;
    const cv::Matx23d warp(grid_from_tile(0, 0), grid_from_tile(0, 1), grid_from_tile(0, 2),
                           grid_from_tile(1, 0), grid_from_tile(1, 1), grid_from_tile(1, 2));
    cv::Mat tile_mask(tile.gray.size(), CV_8UC1, cv::Scalar(255));
    cv::Mat warped, warped_mask;
    cv::warpAffine(tile.gray, warped, warp, gray->size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::warpAffine(tile_mask, warped_mask, warp, gray->size(), cv::INTER_NEAREST,
                   cv::BORDER_CONSTANT);
    warped.copyTo(*gray, warped_mask);
    mask->setTo(255, warped_mask);
  }
}

}  // namespace geoloc
