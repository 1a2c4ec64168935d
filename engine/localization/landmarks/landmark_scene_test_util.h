// Synthetic landmark scenes for the landmark tests (test code only): an aerial texture with a
// known ENU georeference (1 px = gsd metres, north up), templates cut from it with GCPs, nadir
// pinhole views of it (known pose, so the truth of every query pixel is known), and an "other
// sensor" radiometry (gamma, colour mix, blur, noise) for seed 003's cross-sensor experiment.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/geo/geodetic.h"
#include "common/image/camera_model.h"
#include "common/map/reference_store.h"
#include "tests/testing/synthetic_texture.h"

namespace geoloc::testing {

struct LandmarkScene {
  cv::Mat bgr;                   // the "satellite" image the templates are cut from
  double gsd_m = 1.0;
  Eigen::Vector2d origin_en{-800, 600};  // ENU of scene pixel (0, 0)
  LocalFrame frame{GeodeticPoint{-33.7, 24.4, 350}};

  Eigen::Vector2d EnuOfScenePx(const Eigen::Vector2d& p) const {
    return {origin_en.x() + gsd_m * p.x(), origin_en.y() - gsd_m * p.y()};
  }
  Eigen::Vector2d ScenePxOfEnu(const Eigen::Vector2d& en) const {
    return {(en.x() - origin_en.x()) / gsd_m, (origin_en.y() - en.y()) / gsd_m};
  }
  // A template cut at `rect` with GCPs at its 4 corners and centre (WGS84 at up = 0).
  LandmarkRecord Template(const cv::Rect& rect, const std::string& name, cv::Mat* image) const {
    *image = bgr(rect).clone();
    LandmarkRecord r;
    r.name = name;
    const double w = rect.width - 1.0, h = rect.height - 1.0;
    for (const Eigen::Vector2d& t : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0),
                                     Eigen::Vector2d(w, h), Eigen::Vector2d(0, h),
                                     Eigen::Vector2d(w / 2, h / 2)}) {
      const Eigen::Vector2d en = EnuOfScenePx(t + Eigen::Vector2d(rect.x, rect.y));
      const GeodeticPoint g = frame.ToGeodetic({en.x(), en.y(), 0});
      r.gcps.push_back({t.x(), t.y(), g.latitude_deg, g.longitude_deg, g.height_m});
    }
    const Eigen::Vector2d a = EnuOfScenePx({rect.x - 0.5, rect.y - 0.5});
    const Eigen::Vector2d b = EnuOfScenePx({rect.x + rect.width - 0.5, rect.y + rect.height - 0.5});
    r.footprint = {a.x(), b.y(), b.x(), a.y()};
    return r;
  }
};

inline LandmarkScene MakeLandmarkScene(int width, int height, uint64_t seed) {
  LandmarkScene s;
  s.bgr = SyntheticAerialTexture(width, height, seed, 10);
  return s;
}

// A nadir pinhole camera over flat ground (up = 0) at `centre_en`, `altitude_m`, heading
// `yaw_deg` (image top towards yaw, clockwise from north), focal `f_px`, 640 x 480.
struct NadirView {
  CameraModel camera;
  Eigen::Vector3d centre_enu;
  Eigen::Matrix3d enu_from_cam;
  Eigen::Matrix3d query_from_scene;  // affine: scene px -> query px
  cv::Mat bgr;

  // Ground ENU under query pixel (u, v) (the truth of the georeference).
  Eigen::Vector2d GroundOf(double u, double v) const {
    const cv::Vec3d r = camera.K.inv() * cv::Vec3d(u, v, 1);
    const Eigen::Vector3d d = enu_from_cam * Eigen::Vector3d(r[0], r[1], r[2]);
    const double s = -centre_enu.z() / d.z();
    return (centre_enu + s * d).head<2>();
  }
};

inline NadirView MakeNadirView(const LandmarkScene& scene, const Eigen::Vector2d& centre_en,
                               double altitude_m, double yaw_deg, double f_px,
                               cv::Size size = {640, 480}) {
  NadirView v;
  v.camera.K = cv::Matx33d(f_px, 0, (size.width - 1) / 2.0, 0, f_px, (size.height - 1) / 2.0, 0,
                           0, 1);
  v.camera.width = size.width;
  v.camera.height = size.height;
  v.centre_enu = {centre_en.x(), centre_en.y(), altitude_m};
  const double yaw = yaw_deg * M_PI / 180;
  // Camera x right, y down (image top = heading), z down.
  const Eigen::Vector3d top(std::sin(yaw), std::cos(yaw), 0);
  const Eigen::Vector3d right(std::cos(yaw), -std::sin(yaw), 0);
  v.enu_from_cam.col(0) = right;
  v.enu_from_cam.col(1) = -top;
  v.enu_from_cam.col(2) = Eigen::Vector3d(0, 0, -1);
  // Scene px -> ENU -> camera -> query px is a similarity: fit it from three points.
  cv::Point2f src[3], dst[3];
  const Eigen::Vector2d probes[3] = {{0, 0}, {1000, 0}, {0, 1000}};
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d en = scene.EnuOfScenePx(probes[i]);
    const Eigen::Vector3d pc = v.enu_from_cam.transpose() *
                               (Eigen::Vector3d(en.x(), en.y(), 0) - v.centre_enu);
    const cv::Vec3d q = v.camera.K * cv::Vec3d(pc.x() / pc.z(), pc.y() / pc.z(), 1);
    src[i] = cv::Point2f(float(probes[i].x()), float(probes[i].y()));
    dst[i] = cv::Point2f(float(q[0]), float(q[1]));
  }
  const cv::Mat a = cv::getAffineTransform(src, dst);
  v.query_from_scene.setIdentity();
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 3; ++c) v.query_from_scene(r, c) = a.at<double>(r, c);
  }
  cv::warpAffine(scene.bgr, v.bgr, a, size, cv::INTER_AREA, cv::BORDER_REFLECT);
  return v;
}

// "Another sensor": gamma, a colour mix, blur and Gaussian noise (seeded).
inline cv::Mat OtherSensor(const cv::Mat& bgr, double gamma, double blur_px, double noise,
                           uint64_t seed) {
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3, 1.0 / 255);
  cv::pow(f, gamma, f);
  cv::Mat mixed;
  cv::transform(f, mixed, cv::Matx33f(0.5f, 0.3f, 0.2f, 0.2f, 0.6f, 0.2f, 0.1f, 0.5f, 0.4f));
  if (blur_px > 0) cv::GaussianBlur(mixed, mixed, cv::Size(0, 0), blur_px);
  cv::Mat n(mixed.size(), mixed.type());
  cv::RNG rng(seed);
  rng.fill(n, cv::RNG::NORMAL, 0, noise / 255.0);
  mixed += n;
  cv::Mat out;
  mixed.convertTo(out, CV_8UC3, 255);
  return out;
}

}  // namespace geoloc::testing
