// Renderer: ray table, parallel rows, supersampled shading.
#include "tests/sim/renderer.h"

#include <algorithm>
#include <thread>

namespace geoloc::sim {

Renderer::Renderer(const CameraModel& camera, const RenderOptions& options)
    : camera_(camera), options_(options) {
  const int s = std::max(1, options_.supersample);
  options_.supersample = s;
  rays_.resize(static_cast<size_t>(camera.width) * camera.height * s * s);
  size_t k = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      for (int sy = 0; sy < s; ++sy) {
        for (int sx = 0; sx < s; ++sx) {
          const double pu = u + (sx + 0.5) / s - 0.5, pv = v + (sy + 0.5) / s - 0.5;
          rays_[k++] = camera.PixelRay(pu, pv).normalized();
        }
      }
    }
  }
}

cv::Mat Renderer::Render(const Scene& scene, const Rigid3d& enu_from_cam) const {
  const int s = options_.supersample, w = camera_.width, h = camera_.height;
  cv::Mat out(h, w, CV_8UC3);
  const Eigen::Matrix3d r = enu_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d o = enu_from_cam.translation;
  const double pixel_angle = 1.0 / (camera_.fx * s);
  int threads = options_.threads > 0 ? options_.threads
                                     : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, 64);
  auto work = [&](int t) {
    for (int v = t; v < h; v += threads) {
      cv::Vec3b* row = out.ptr<cv::Vec3b>(v);
      for (int u = 0; u < w; ++u) {
        cv::Vec3f sum(0, 0, 0);
        const size_t base = (static_cast<size_t>(v) * w + u) * s * s;
        for (int k = 0; k < s * s; ++k) {
          const Eigen::Vector3d d = r * rays_[base + k];
          const RayHit hit = scene.CastRay(o, d, options_.max_distance_m);
          sum += scene.Shade(hit, d, hit.t * pixel_angle);
        }
        sum *= 1.0f / (s * s);
        row[u] = cv::Vec3b(cv::saturate_cast<uchar>(sum[0]), cv::saturate_cast<uchar>(sum[1]),
                           cv::saturate_cast<uchar>(sum[2]));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  return out;
}

}  // namespace geoloc::sim
