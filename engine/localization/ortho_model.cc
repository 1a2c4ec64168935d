// GatherReference, FitModel and ViewEdgeCorrelation (engine/localization/ortho_model.h).
#include "engine/localization/ortho_model.h"

#include <algorithm>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/localization/registration_checks.h"

namespace geoloc {
namespace {


}  // namespace

cv::UsacParams UsacPreset(int usac_method, double threshold_px, double confidence,
                          int max_iterations, uint32_t seed, bool homography) {
  cv::UsacParams p;
  p.threshold = threshold_px;
  p.confidence = confidence;
  p.maxIterations = max_iterations;
  p.randomGeneratorState = static_cast<int>(seed);
  p.isParallel = false;
  p.sampler = cv::SAMPLING_UNIFORM;
  p.score = cv::SCORE_METHOD_MSAC;
  p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
  p.loSampleSize = 16;
  p.loIterations = 15;
  switch (usac_method) {  // as OpenCV's own flag presets (usac/ransac_solvers.cpp)
    case cv::USAC_MAGSAC:
      p.score = cv::SCORE_METHOD_MAGSAC;
      p.loMethod = cv::LOCAL_OPTIM_SIGMA;
      p.loSampleSize = homography ? 75 : 50;
      p.loIterations = homography ? 15 : 10;
      break;
    case cv::USAC_ACCURATE:
      p.loMethod = cv::LOCAL_OPTIM_GC;
      p.loSampleSize = 20;
      p.loIterations = 25;
      break;
    case cv::USAC_FAST:
      p.loIterations = 5;
      break;
    case cv::USAC_PROSAC:  // matches arrive sorted by descriptor distance
      p.sampler = cv::SAMPLING_PROSAC;
      p.loMethod = cv::LOCAL_OPTIM_INNER_LO;
      break;
    default:
      break;
  }
  return p;
}

// Features of `tiles` inside `box`, each kept only by the tile with the nearest footprint centre
// among those containing it (overlapping tiles would otherwise duplicate features and defeat
// the ratio test); the strongest of each tile first when more than `max_features`.
ReferenceSet GatherReference(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                             const EnuBox& box, int max_features) {
  auto inside = [](const EnuBox& b, const Eigen::Vector2d& p) {
    return p.x() >= b.min_east_m && p.x() <= b.max_east_m && p.y() >= b.min_north_m &&
           p.y() <= b.max_north_m;
  };
  std::vector<std::vector<int>> kept(tiles.size());
  size_t total = 0;
  for (size_t t = 0; t < tiles.size(); ++t) {
    const OrthoTileData& tile = *tiles[t];
    for (size_t k = 0; k < tile.keypoints_enu.size(); ++k) {
      const Eigen::Vector2d& p = tile.keypoints_enu[k];
      if (!inside(box, p)) continue;
      const double own = (p - tile.centre).squaredNorm();
      bool mine = true;
      for (size_t o = 0; o < tiles.size() && mine; ++o) {
        if (o == t || !inside(tiles[o]->footprint, p)) continue;
        const double other = (p - tiles[o]->centre).squaredNorm();
        mine = own < other || (own == other && t < o);
      }
      if (mine) kept[t].push_back(static_cast<int>(k));
    }
    total += kept[t].size();
  }
  const double keep =
      total > static_cast<size_t>(max_features) ? static_cast<double>(max_features) / total : 1.0;
  ReferenceSet set;
  std::vector<cv::Mat> rows;
  for (size_t t = 0; t < tiles.size(); ++t) {
    const size_t n = std::min(kept[t].size(), static_cast<size_t>(keep * kept[t].size() + 0.5));
    for (size_t i = 0; i < n; ++i) {
      set.enu.push_back(tiles[t]->keypoints_enu[kept[t][i]]);
      rows.push_back(tiles[t]->descriptors.row(kept[t][i]));
    }
  }
  if (!rows.empty()) cv::vconcat(rows, set.descriptors);
  return set;
}

absl::StatusOr<ReferenceSet> RenderedReference(
    const std::vector<std::shared_ptr<const OrthoTileData>>& tiles, const EnuGrid& grid,
    const FeatureOptions& features, bool root_sift) {
  cv::Mat gray, mask;
  RenderOrtho(tiles, grid, &gray, &mask);
  cv::erode(mask, mask, cv::Mat(), cv::Point(-1, -1), 4);
  absl::StatusOr<Features> extracted = ExtractFeatures(gray, features, mask);
  if (!extracted.ok()) return extracted.status();
  ReferenceSet set;
  const cv::Matx33d enu_from_pixel = grid.EnuFromPixel();
  set.enu.reserve(extracted->keypoints.size());
  for (const cv::KeyPoint& k : extracted->keypoints) {
    const cv::Vec3d e = enu_from_pixel * cv::Vec3d(k.pt.x, k.pt.y, 1);
    set.enu.emplace_back(e[0], e[1]);
  }
  if (!extracted->keypoints.empty()) {
    set.descriptors = MatchableDescriptors(extracted->descriptors, features.detector, root_sift);
  }
  return set;
}

cv::Mat FitModel(const std::vector<cv::Point2f>& grid_px, const std::vector<cv::Point2f>& kf_px,
                 const OrthoRegistrarOptions& o, std::vector<uchar>* mask) {
  const bool homography = o.model == OrthoModel::kHomography;
  cv::Mat model;
  if (o.usac_method == cv::RANSAC) {
    model = homography
                ? cv::findHomography(grid_px, kf_px, cv::RANSAC, o.ransac_threshold_px, *mask,
                                     o.ransac_max_iterations, o.ransac_confidence)
                : cv::estimateAffine2D(grid_px, kf_px, *mask, cv::RANSAC, o.ransac_threshold_px,
                                       o.ransac_max_iterations, o.ransac_confidence);
  } else {
    const cv::UsacParams params = UsacPreset(o.usac_method, o.ransac_threshold_px, o.ransac_confidence,
                                             o.ransac_max_iterations, o.rng_seed, homography);
    model = homography ? cv::findHomography(grid_px, kf_px, *mask, params)
                       : cv::estimateAffine2D(grid_px, kf_px, *mask, params);
  }
  if (model.empty()) return model;
  if (model.rows == 2) {
    cv::Mat full = cv::Mat::eye(3, 3, CV_64F);
    model.copyTo(full.rowRange(0, 2));
    model = full;
  }
  return model;
}

double ViewEdgeCorrelation(const std::vector<std::shared_ptr<const OrthoTileData>>& tiles,
                           const EnuBox& box, double ortho_gsd, const cv::Matx33d& enu_from_model,
                           const cv::Matx33d& ground_from_image, const CameraModel& camera,
                           const KeyframeView& view) {
  double min_e = 1e300, min_n = 1e300, max_e = -1e300, max_n = -1e300;
  for (const cv::Vec3d& c :
       {cv::Vec3d(0, 0, 1), cv::Vec3d(camera.width, 0, 1),
        cv::Vec3d(camera.width, camera.height, 1), cv::Vec3d(0, camera.height, 1)}) {
    const cv::Vec3d g = ground_from_image * c;
    min_e = std::min(min_e, g[0] / g[2]), max_e = std::max(max_e, g[0] / g[2]);
    min_n = std::min(min_n, g[1] / g[2]), max_n = std::max(max_n, g[1] / g[2]);
  }
  min_e = std::max(min_e, box.min_east_m), max_e = std::min(max_e, box.max_east_m);
  min_n = std::max(min_n, box.min_north_m), max_n = std::min(max_n, box.max_north_m);
  if (!(max_e > min_e && max_n > min_n)) return 0;
  EnuGrid crop;
  crop.min_east_m = min_e;
  crop.max_north_m = max_n;
  crop.gsd_m = std::max(ortho_gsd, std::max(max_e - min_e, max_n - min_n) / 768.0);
  crop.width = std::max(1, static_cast<int>((max_e - min_e) / crop.gsd_m));
  crop.height = std::max(1, static_cast<int>((max_n - min_n) / crop.gsd_m));
  cv::Mat ortho, ortho_mask, warped, warped_mask;
  RenderOrtho(tiles, crop, &ortho, &ortho_mask);
  const cv::Matx33d crop_from_view = crop.PixelFromEnu() * enu_from_model;
  cv::warpPerspective(view.gray, warped, crop_from_view, ortho.size(), cv::INTER_LINEAR);
  const cv::Mat valid =
      view.valid.empty() ? cv::Mat(view.gray.size(), CV_8UC1, cv::Scalar(255)) : view.valid;
  cv::warpPerspective(valid, warped_mask, crop_from_view, ortho.size(), cv::INTER_NEAREST);
  cv::Mat both = warped_mask & ortho_mask;
  cv::erode(both, both, cv::Mat(), cv::Point(-1, -1), 2);
  return EdgeCorrelation(warped, ortho, both);
}

}  // namespace geoloc
