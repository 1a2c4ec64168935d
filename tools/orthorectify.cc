#include "tools/orthorectify.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include <gdal_priv.h>
#include <ogr_spatialref.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/geo/crs_transform.h"
#include "common/util/status_macros.h"

namespace geoloc {
namespace {

bool SameCrs(const std::string& a, const std::string& b) {
  if (a == b) return true;
  OGRSpatialReference sa, sb;
  if (sa.SetFromUserInput(a.c_str()) != OGRERR_NONE ||
      sb.SetFromUserInput(b.c_str()) != OGRERR_NONE) {
    return false;
  }
  return sa.IsSame(&sb) != 0;
}

// World-CRS xy -> DEM pixel, exact when the CRSs agree, else through PROJ.
class DemSampler {
 public:
  static absl::StatusOr<DemSampler> Create(const DemGrid& dem, const std::string& world_crs) {
    DemSampler s(dem);
    if (!SameCrs(HorizontalCrs(world_crs), dem.grid.crs)) {
      GEOLOC_ASSIGN_OR_RETURN(CrsTransform t,
                              CrsTransform::Create(HorizontalCrs(world_crs), dem.grid.crs));
      s.transform_ = std::make_shared<CrsTransform>(std::move(t));
    }
    const double* g = dem.grid.geotransform;
    const double det = g[1] * g[5] - g[2] * g[4];
    if (det == 0) return absl::InvalidArgumentError("DEM geotransform is degenerate");
    s.inv_ = {g[5] / det, -g[2] / det, -g[4] / det, g[1] / det};
    return s;
  }
  double HeightAt(double x, double y) const {
    if (transform_) {
      auto p = transform_->Forward({x, y, 0});
      if (!p.ok()) return NAN;
      x = p->x(), y = p->y();
    }
    const double* g = dem_->grid.geotransform;
    const double dx = x - g[0], dy = y - g[3];
    return dem_->HeightAtPixel(inv_[0] * dx + inv_[1] * dy, inv_[2] * dx + inv_[3] * dy);
  }
  double median() const { return median_; }

 private:
  explicit DemSampler(const DemGrid& dem) : dem_(&dem) {
    std::vector<float> v;
    for (int r = 0; r < dem.heights.rows; r += 4) {
      for (int c = 0; c < dem.heights.cols; c += 4) {
        const float h = dem.heights.at<float>(r, c);
        if (std::isfinite(h)) v.push_back(h);
      }
    }
    if (!v.empty()) {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      median_ = v[v.size() / 2];
    }
  }
  const DemGrid* dem_;
  std::shared_ptr<CrsTransform> transform_;
  std::array<double, 4> inv_{};
  double median_ = NAN;
};

Eigen::Vector3d RayOfPixel(const CameraModel& camera, const PosedFrame& pose, double u, double v) {
  const cv::Point2d p = camera.Undistort({u, v});
  const Eigen::Vector3d ray_in_cam((p.x - camera.K(0, 2)) / camera.K(0, 0),
                                   (p.y - camera.K(1, 2)) / camera.K(1, 1), 1);
  return pose.world_from_cam.rotation * ray_in_cam;
}

std::optional<Eigen::Vector3d> Intersect(const DemSampler& dem, const Eigen::Vector3d& centre,
                                         const Eigen::Vector3d& ray) {
  if (ray.z() >= -1e-6 || !std::isfinite(dem.median())) return std::nullopt;
  double z = dem.median();
  Eigen::Vector3d p = centre;
  for (int i = 0; i < 30; ++i) {
    p = centre + ray * ((z - centre.z()) / ray.z());
    const double h = dem.HeightAt(p.x(), p.y());
    if (!std::isfinite(h)) return std::nullopt;
    if (std::abs(h - z) < 1e-3) return Eigen::Vector3d(p.x(), p.y(), h);
    // Damped so the iteration converges on slopes steeper than the ray's grazing angle.
    z += 0.7 * (h - z);
  }
  return Eigen::Vector3d(p.x(), p.y(), z);
}

// Fills `a`, `b` (CV_64F, rows x cols) with `f(col + 0.5, row + 0.5)` exactly on a lattice and
// bilinearly in between (f: a CRS transform, smooth at this scale).
template <typename F>
absl::Status LatticeMap(int cols, int rows, int step, F f, cv::Mat* a, cv::Mat* b) {
  const int nx = (cols + step - 1) / step + 1, ny = (rows + step - 1) / step + 1;
  cv::Mat la(ny, nx, CV_64F), lb(ny, nx, CV_64F);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector2d v, f(i * step + 0.5, j * step + 0.5));
      la.at<double>(j, i) = v.x();
      lb.at<double>(j, i) = v.y();
    }
  }
  a->create(rows, cols, CV_64F);
  b->create(rows, cols, CV_64F);
  for (int r = 0; r < rows; ++r) {
    const int j = std::min(r / step, ny - 2);
    const double fy = (r - j * step) / static_cast<double>(step);
    for (int c = 0; c < cols; ++c) {
      const int i = std::min(c / step, nx - 2);
      const double fx = (c - i * step) / static_cast<double>(step);
      auto lerp = [&](const cv::Mat& m) {
        return (1 - fy) * ((1 - fx) * m.at<double>(j, i) + fx * m.at<double>(j, i + 1)) +
               fy * ((1 - fx) * m.at<double>(j + 1, i) + fx * m.at<double>(j + 1, i + 1));
      };
      a->at<double>(r, c) = lerp(la);
      b->at<double>(r, c) = lerp(lb);
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::string HorizontalCrs(const std::string& crs) {
  OGRSpatialReference srs;
  if (srs.SetFromUserInput(crs.c_str()) != OGRERR_NONE || !srs.IsCompound()) return crs;
  if (srs.StripVertical() != OGRERR_NONE) return crs;
  char* wkt = nullptr;
  const char* options[] = {"FORMAT=WKT2_2018", nullptr};
  if (srs.exportToWkt(&wkt, options) != OGRERR_NONE) return crs;
  std::string out(wkt);
  CPLFree(wkt);
  return out;
}

double DemGrid::HeightAtPixel(double col, double row) const {
  // Heights are samples at pixel centres.
  const double x = col - 0.5, y = row - 0.5;
  if (x < -0.5 || y < -0.5 || x > heights.cols - 0.5 || y > heights.rows - 0.5) return NAN;
  const int x0 = std::clamp(static_cast<int>(std::floor(x)), 0, std::max(0, heights.cols - 2));
  const int y0 = std::clamp(static_cast<int>(std::floor(y)), 0, std::max(0, heights.rows - 2));
  const int x1 = std::min(x0 + 1, heights.cols - 1), y1 = std::min(y0 + 1, heights.rows - 1);
  const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
  const double h = (1 - fy) * ((1 - fx) * heights.at<float>(y0, x0) +
                               fx * heights.at<float>(y0, x1)) +
                   fy * ((1 - fx) * heights.at<float>(y1, x0) + fx * heights.at<float>(y1, x1));
  return h;  // NaN propagates from any missing neighbour
}

absl::StatusOr<DemGrid> ReadDem(const std::string& path) {
  GDALAllRegister();
  CPLPushErrorHandler(CPLQuietErrorHandler);
  std::unique_ptr<GDALDataset> ds(static_cast<GDALDataset*>(GDALOpen(path.c_str(), GA_ReadOnly)));
  CPLPopErrorHandler();
  if (!ds) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot open DEM ", path, ": ", CPLGetLastErrorMsg()));
  }
  if (ds->GetRasterCount() != 1) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": a DEM needs exactly one band, has ",
                                                   ds->GetRasterCount()));
  }
  DemGrid dem;
  if (ds->GetGeoTransform(dem.grid.geotransform) != CE_None) {
    return absl::FailedPreconditionError(absl::StrCat(path, ": DEM has no geotransform"));
  }
  const OGRSpatialReference* srs = ds->GetSpatialRef();
  if (!srs) return absl::FailedPreconditionError(absl::StrCat(path, ": DEM has no CRS"));
  char* wkt = nullptr;
  const char* options[] = {"FORMAT=WKT2_2018", nullptr};
  srs->exportToWkt(&wkt, options);
  dem.grid.crs = HorizontalCrs(wkt ? wkt : "");
  CPLFree(wkt);
  dem.grid.width_px = ds->GetRasterXSize();
  dem.grid.height_px = ds->GetRasterYSize();
  dem.heights.create(dem.grid.height_px, dem.grid.width_px, CV_32F);
  GDALRasterBand* band = ds->GetRasterBand(1);
  if (band->RasterIO(GF_Read, 0, 0, dem.grid.width_px, dem.grid.height_px, dem.heights.data,
                     dem.grid.width_px, dem.grid.height_px, GDT_Float32, 0, 0) != CE_None) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cannot read heights: ", CPLGetLastErrorMsg()));
  }
  int has_nodata = 0;
  const double nodata = band->GetNoDataValue(&has_nodata);
  if (has_nodata) dem.heights.setTo(NAN, dem.heights == static_cast<float>(nodata));
  return dem;
}

std::optional<Eigen::Vector3d> GroundPointOfPixel(const CameraModel& camera,
                                                  const PosedFrame& pose, const DemGrid& dem,
                                                  double u, double v) {
  auto sampler = DemSampler::Create(dem, pose.world_crs);
  if (!sampler.ok()) return std::nullopt;
  return Intersect(*sampler, pose.world_from_cam.translation, RayOfPixel(camera, pose, u, v));
}

absl::StatusOr<GeoImage> Orthorectify(const cv::Mat& image, const CameraModel& camera,
                                      const PosedFrame& pose, const DemGrid& dem,
                                      const OrthorectifyOptions& options) {
  GEOLOC_RETURN_IF_ERROR(camera.Validate());
  if (image.empty() || image.cols != camera.width || image.rows != camera.height) {
    return absl::InvalidArgumentError(absl::StrCat(
        "image is ", image.cols, "x", image.rows, ", camera is ", camera.width, "x",
        camera.height));
  }
  GEOLOC_ASSIGN_OR_RETURN(const DemSampler sampler, DemSampler::Create(dem, pose.world_crs));
  const Eigen::Vector3d centre = pose.world_from_cam.translation;
  // Footprint on the DEM from the image outline (rays above the horizon are left out).
  std::vector<Eigen::Vector3d> outline;
  const int n = 16;
  for (int i = 0; i <= n; ++i) {
    const double s = static_cast<double>(i) / n;
    for (const auto& uv : {cv::Point2d(s * (camera.width - 1), 0),
                           cv::Point2d(s * (camera.width - 1), camera.height - 1),
                           cv::Point2d(0, s * (camera.height - 1)),
                           cv::Point2d(camera.width - 1, s * (camera.height - 1))}) {
      if (auto p = Intersect(sampler, centre, RayOfPixel(camera, pose, uv.x, uv.y))) {
        outline.push_back(*p);
      }
    }
  }
  if (outline.size() < 4) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame ", pose.name, " sees no DEM ground (camera above the DEM's extent? "
                     "check the pose CRS and heights)"));
  }
  const std::string out_crs = options.output_crs.empty() ? pose.world_crs : options.output_crs;
  std::unique_ptr<CrsTransform> out_from_world, world_from_out;
  if (!SameCrs(HorizontalCrs(out_crs), HorizontalCrs(pose.world_crs))) {
    GEOLOC_ASSIGN_OR_RETURN(CrsTransform a, CrsTransform::Create(HorizontalCrs(pose.world_crs),
                                                                 HorizontalCrs(out_crs)));
    GEOLOC_ASSIGN_OR_RETURN(CrsTransform b, CrsTransform::Create(HorizontalCrs(out_crs),
                                                                 HorizontalCrs(pose.world_crs)));
    out_from_world = std::make_unique<CrsTransform>(std::move(a));
    world_from_out = std::make_unique<CrsTransform>(std::move(b));
  }
  double min_x = 1e300, min_y = 1e300, max_x = -1e300, max_y = -1e300;
  for (const Eigen::Vector3d& p : outline) {
    Eigen::Vector3d q = p;
    if (out_from_world) {
      GEOLOC_ASSIGN_OR_RETURN(q, out_from_world->Forward({p.x(), p.y(), 0}));
    }
    min_x = std::min(min_x, q.x()), max_x = std::max(max_x, q.x());
    min_y = std::min(min_y, q.y()), max_y = std::max(max_y, q.y());
  }
  double gsd = options.gsd_m;
  if (gsd <= 0) {
    auto mid = Intersect(sampler, centre,
                         RayOfPixel(camera, pose, camera.K(0, 2), camera.K(1, 2)));
    if (!mid) return absl::InvalidArgumentError("image centre does not see the DEM; give --gsd");
    const double raw = (*mid - centre).norm() / camera.K(0, 0);
    const double magnitude = std::pow(10, std::floor(std::log10(raw)) - 2);
    gsd = std::round(raw / magnitude) * magnitude;
  }
  // Grid snapped to multiples of the GSD, so orthos of one survey share a lattice.
  const double x0 = std::floor(min_x / gsd) * gsd, y1 = std::ceil(max_y / gsd) * gsd;
  const int cols = static_cast<int>(std::ceil((max_x - x0) / gsd));
  const int rows = static_cast<int>(std::ceil((y1 - min_y) / gsd));
  if (cols <= 0 || rows <= 0 || cols > options.max_output_px || rows > options.max_output_px) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ortho of ", pose.name, " would be ", cols, "x", rows, " px at ", gsd,
        " m (limit ", options.max_output_px, " per side): give a coarser --gsd"));
  }
  GeoImage out;
  out.grid = RasterGrid{out_crs, {x0, gsd, 0, y1, 0, -gsd}, cols, rows};
  // World xy of every output pixel centre.
  cv::Mat wx, wy;
  if (world_from_out) {
    GEOLOC_RETURN_IF_ERROR(LatticeMap(
        cols, rows, std::max(1, options.lattice_px),
        [&](double c, double r) -> absl::StatusOr<Eigen::Vector2d> {
          GEOLOC_ASSIGN_OR_RETURN(const Eigen::Vector3d w,
                                  world_from_out->Forward({x0 + c * gsd, y1 - r * gsd, 0}));
          return Eigen::Vector2d(w.x(), w.y());
        },
        &wx, &wy));
  } else {
    wx.create(rows, cols, CV_64F);
    wy.create(rows, cols, CV_64F);
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        wx.at<double>(r, c) = x0 + (c + 0.5) * gsd;
        wy.at<double>(r, c) = y1 - (r + 0.5) * gsd;
      }
    }
  }
  const Eigen::Matrix3d cam_from_world = pose.world_from_cam.rotation.toRotationMatrix().transpose();
  cv::Mat map_x(rows, cols, CV_32F, cv::Scalar(-1)), map_y(rows, cols, CV_32F, cv::Scalar(-1));
  out.valid = cv::Mat::zeros(rows, cols, CV_8UC1);
  std::vector<cv::Point3d> points;
  std::vector<int> index;
  std::vector<cv::Point2d> projected;
  for (int r = 0; r < rows; ++r) {
    points.clear();
    index.clear();
    for (int c = 0; c < cols; ++c) {
      const double x = wx.at<double>(r, c), y = wy.at<double>(r, c);
      const double h = sampler.HeightAt(x, y);
      if (!std::isfinite(h)) continue;
      const Eigen::Vector3d p = cam_from_world * (Eigen::Vector3d(x, y, h) - centre);
      // In front of the camera and inside a generous field of view (distortion polynomials
      // fold back far outside the calibrated area).
      if (p.z() <= 0) continue;
      const double u = camera.K(0, 0) * p.x() / p.z() + camera.K(0, 2);
      const double v = camera.K(1, 1) * p.y() / p.z() + camera.K(1, 2);
      if (u < -0.25 * camera.width || u > 1.25 * camera.width || v < -0.25 * camera.height ||
          v > 1.25 * camera.height) {
        continue;
      }
      points.emplace_back(p.x(), p.y(), p.z());
      index.push_back(c);
    }
    if (points.empty()) continue;
    cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(camera.K),
                      camera.dist, projected);
    for (size_t k = 0; k < points.size(); ++k) {
      const cv::Point2d& q = projected[k];
      if (q.x < 0 || q.y < 0 || q.x > camera.width - 1 || q.y > camera.height - 1) continue;
      map_x.at<float>(r, index[k]) = static_cast<float>(q.x);
      map_y.at<float>(r, index[k]) = static_cast<float>(q.y);
      out.valid.at<uchar>(r, index[k]) = 255;
    }
  }
  cv::Mat bgr = image;
  if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  cv::remap(bgr, out.bgr, map_x, map_y, options.interpolation, cv::BORDER_REPLICATE);
  out.bgr.setTo(cv::Scalar::all(0), out.valid == 0);
  if (cv::countNonZero(out.valid) == 0) {
    return absl::InvalidArgumentError(absl::StrCat("ortho of ", pose.name, " has no valid pixel"));
  }
  return out;
}

absl::StatusOr<GeoImage> ReprojectToCamera(const GeoImage& ortho, const CameraModel& camera,
                                           const PosedFrame& pose, const DemGrid& dem) {
  GEOLOC_ASSIGN_OR_RETURN(const DemSampler sampler, DemSampler::Create(dem, pose.world_crs));
  std::unique_ptr<CrsTransform> ortho_from_world;
  if (!SameCrs(HorizontalCrs(ortho.grid.crs), HorizontalCrs(pose.world_crs))) {
    GEOLOC_ASSIGN_OR_RETURN(CrsTransform t, CrsTransform::Create(HorizontalCrs(pose.world_crs),
                                                                 HorizontalCrs(ortho.grid.crs)));
    ortho_from_world = std::make_unique<CrsTransform>(std::move(t));
  }
  const double* g = ortho.grid.geotransform;
  cv::Mat map_x(camera.height, camera.width, CV_32F, cv::Scalar(-1e4));
  cv::Mat map_y(camera.height, camera.width, CV_32F, cv::Scalar(-1e4));
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      auto p = Intersect(sampler, pose.world_from_cam.translation, RayOfPixel(camera, pose, u, v));
      if (!p) continue;
      Eigen::Vector3d q = *p;
      if (ortho_from_world) {
        auto t = ortho_from_world->Forward({p->x(), p->y(), 0});
        if (!t.ok()) continue;
        q = *t;
      }
      // Ortho pixel centre convention: (x - x0) / gsd - 0.5.
      map_x.at<float>(v, u) = static_cast<float>((q.x() - g[0]) / g[1] - 0.5);
      map_y.at<float>(v, u) = static_cast<float>((q.y() - g[3]) / g[5] - 0.5);
    }
  }
  GeoImage out;
  out.grid = RasterGrid{"", {0, 1, 0, 0, 0, 1}, camera.width, camera.height};
  cv::remap(ortho.bgr, out.bgr, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(ortho.valid, out.valid, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  return out;
}

absl::Status WriteGeoTiff(const GeoImage& image, const std::string& path) {
  GDALAllRegister();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (!driver) return absl::InternalError("GDAL has no GTiff driver");
  char** options = nullptr;
  CPLErrorReset();
  options = CSLSetNameValue(options, "COMPRESS", "DEFLATE");
  options = CSLSetNameValue(options, "TILED", "YES");
  options = CSLSetNameValue(options, "ALPHA", "YES");
  options = CSLSetNameValue(options, "PHOTOMETRIC", "RGB");
  std::unique_ptr<GDALDataset> ds(driver->Create(path.c_str(), image.grid.width_px,
                                                 image.grid.height_px, 4, GDT_Byte, options));
  CSLDestroy(options);
  if (!ds) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot create ", path, ": ", CPLGetLastErrorMsg()));
  }
  double gt[6];
  std::copy(image.grid.geotransform, image.grid.geotransform + 6, gt);
  ds->SetGeoTransform(gt);
  OGRSpatialReference srs;
  if (srs.SetFromUserInput(image.grid.crs.c_str()) != OGRERR_NONE) {
    return absl::InvalidArgumentError(absl::StrCat("bad output CRS ", image.grid.crs));
  }
  ds->SetSpatialRef(&srs);
  std::vector<cv::Mat> planes;
  cv::split(image.bgr, planes);
  const cv::Mat rgba[4] = {planes[2], planes[1], planes[0], image.valid};
  for (int b = 0; b < 4; ++b) {
    cv::Mat plane = rgba[b].isContinuous() ? rgba[b] : rgba[b].clone();
    GDALRasterBand* band = ds->GetRasterBand(b + 1);
    if (b == 3) band->SetColorInterpretation(GCI_AlphaBand);
    if (band->RasterIO(GF_Write, 0, 0, image.grid.width_px, image.grid.height_px, plane.data,
                       image.grid.width_px, image.grid.height_px, GDT_Byte, 0, 0) != CE_None) {
      return absl::InternalError(absl::StrCat("cannot write ", path, ": ", CPLGetLastErrorMsg()));
    }
  }
  ds->FlushCache();
  ds.reset();  // closes the file; GDAL reports write errors through CPLGetLastErrorType
  if (CPLGetLastErrorType() == CE_Failure) {
    return absl::InternalError(absl::StrCat("cannot write ", path, ": ", CPLGetLastErrorMsg()));
  }
  return absl::OkStatus();
}

}  // namespace geoloc
