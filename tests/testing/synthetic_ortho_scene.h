// Test and benchmark support (header-only, not for production code): a synthetic textured
// orthophoto in UTM imported into a map store exactly like a real one, and keyframes rendered
// from it through a known camera (pixel -> undistorted ray -> flat ground -> ortho pixel), with
// realistic radiometric change, sensor noise and JPEG compression, so the true pose is exact.
#pragma once

#include <cmath>
#include <memory>
#include <vector>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/crs_transform.h"
#include "tests/testing/synthetic_texture.h"
#include "engine/localization/ortho_types.h"
#include "common/geo/raster_georeference.h"
#include "db/importers/ortho_importer.h"
#include "db/sqlite_database.h"

namespace geoloc::testing {

inline const GeodeticPoint kSceneOrigin{47.3769, 8.5417, 455.0};

// Camera at `up` over (east, north), looking down, yawed clockwise from north, then pitched
// forward (towards the image top) by tilt.
inline Rigid3d LookDownPose(double east, double north, double up, double yaw_deg, double tilt_deg) {
  const Eigen::Matrix3d down = (Eigen::Matrix3d() << 1, 0, 0, 0, -1, 0, 0, 0, -1).finished();
  const Eigen::Matrix3d r = Eigen::AngleAxisd(-yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                            down *
                            Eigen::AngleAxisd(tilt_deg * M_PI / 180, Eigen::Vector3d::UnitX());
  return Rigid3d(Eigen::Quaterniond(r), Eigen::Vector3d(east, north, up));
}

// A 1280 x 720 camera, fx = 1000 px, mild barrel distortion.
inline CameraModel SceneCamera() {
  CameraModel camera;
  camera.K = cv::Matx33d(1000, 0, 639.5, 0, 1000, 359.5, 0, 0, 1);
  camera.dist = (cv::Mat_<double>(1, 5) << -0.05, 0.01, 0, 0, 0);
  camera.width = 1280;
  camera.height = 720;
  return camera;
}

class SyntheticOrthoScene {
 public:
  // An ortho of size_px^2 at gsd_m centred on the origin, texture from `seed`.
  SyntheticOrthoScene(int size_px = 1536, double gsd_m = 0.1, uint64_t seed = 2024)
      : frame_(kSceneOrigin) {
    const UtmPoint o = *ToUtm(kSceneOrigin);
    const double half = 0.5 * size_px * gsd_m;
    grid_ = RasterGrid{
        "EPSG:32632",
        {std::floor(o.easting_m) - half, gsd_m, 0, std::floor(o.northing_m) + half, 0, -gsd_m},
        size_px,
        size_px};
    ortho_ = SyntheticAerialTexture(size_px, size_px, seed, 1.4 / gsd_m);
    map_ = std::make_unique<RasterToEnu>(*RasterToEnu::Create(grid_, frame_));
  }

  // Imports the ortho into `db` (tiles + features); the import report.
  absl::StatusOr<ImportReport> Import(Database* db, const OrthoImportOptions& options = {}) const {
    std::unique_ptr<RasterSource> raster = MakeMatRaster(ortho_, cv::Mat(), grid_);
    return ImportOrthoRaster(db, frame_, *raster, "synthetic.tif", options);
  }

  // What `camera` at `enu_from_cam` sees of `texture` (the scene's ortho when empty) on flat
  // ground at up = 0, after radiometric change, noise (seeded) and JPEG at `jpeg_quality`.
  cv::Mat Render(const Rigid3d& enu_from_cam, const CameraModel& camera, uint32_t seed,
                 const cv::Mat& texture = cv::Mat(), int jpeg_quality = 80) const {
    std::vector<cv::Point2f> pixels;
    pixels.reserve(static_cast<size_t>(camera.width) * camera.height);
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) pixels.emplace_back(float(u), float(v));
    }
    std::vector<cv::Point2f> normalized;
    cv::undistortPoints(pixels, normalized, camera.K, camera.dist);
    const Eigen::Matrix3d rotation = enu_from_cam.rotation.toRotationMatrix();
    Eigen::Matrix3d a = Eigen::Matrix3d::Identity();
    a.topRows<2>() = map_->affine_enu_from_pixel();
    const Eigen::Matrix3d pixel_from_enu = a.inverse();
    cv::Mat map_x(camera.height, camera.width, CV_32F), map_y(camera.height, camera.width, CV_32F);
    for (int i = 0; i < static_cast<int>(pixels.size()); ++i) {
      const Eigen::Vector3d ray = rotation * Eigen::Vector3d(normalized[i].x, normalized[i].y, 1);
      const double s = ray.z() < 0 ? -enu_from_cam.translation.z() / ray.z() : 1e9;
      const Eigen::Vector3d ground = enu_from_cam.translation + s * ray;
      const Eigen::Vector3d p = pixel_from_enu * Eigen::Vector3d(ground.x(), ground.y(), 1);
      map_x.at<float>(i) = static_cast<float>(p.x() - 0.5);  // GDAL corner -> OpenCV centre
      map_y.at<float>(i) = static_cast<float>(p.y() - 0.5);
    }
    cv::Mat blurred, image;
    cv::GaussianBlur(texture.empty() ? ortho_ : texture, blurred, cv::Size(0, 0), 0.6);
    cv::remap(blurred, image, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    image.convertTo(image, CV_8UC3, 0.85, 18);
    cv::Mat noise(image.size(), CV_16SC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(5));
    cv::add(image, noise, image, cv::noArray(), CV_8UC3);
    std::vector<uchar> jpeg;
    cv::imencode(".jpg", image, jpeg, {cv::IMWRITE_JPEG_QUALITY, jpeg_quality});
    return cv::imdecode(jpeg, cv::IMREAD_COLOR);
  }

  const LocalFrame& frame() const { return frame_; }
  const cv::Mat& ortho() const { return ortho_; }
  const RasterGrid& grid() const { return grid_; }

 private:
  LocalFrame frame_;
  RasterGrid grid_;
  cv::Mat ortho_;
  std::unique_ptr<RasterToEnu> map_;
};

}  // namespace geoloc::testing
