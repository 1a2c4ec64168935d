// Renderer: ray table, parallel rows, supersampled shading.
#include "tests/sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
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
  if (options_.adaptive) {
    centre_rays_.resize(static_cast<size_t>(camera.width) * camera.height);
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u)
        centre_rays_[static_cast<size_t>(v) * camera.width + u] = camera.PixelRay(u, v).normalized();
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
  // Rows t, t + threads, ... on thread t (each pixel a pure function of its rays).
  auto for_rows = [&](auto&& row_pass) {
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(row_pass, t);
    row_pass(0);
    for (auto& th : pool) th.join();
  };
  // The mean of pixel (v, u)'s s x s supersamples.
  auto supersampled = [&](int v, int u) {
    cv::Vec3f sum(0, 0, 0);
    const size_t base = (static_cast<size_t>(v) * w + u) * s * s;
    for (int k = 0; k < s * s; ++k) {
      const Eigen::Vector3d d = r * rays_[base + k];
      const RayHit hit = scene.CastRay(o, d, options_.max_distance_m);
      sum += scene.Shade(hit, d, hit.t * pixel_angle);
    }
    sum *= 1.0f / (s * s);
    return sum;
  };
  auto to_pixel = [](const cv::Vec3f& c) {
    return cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                     cv::saturate_cast<uchar>(c[2]));
  };
  if (options_.adaptive) {
    // Pass 1: the pixel centres (colour and surface id); pass 2: full supersampling where a
    // pixel differs from a 4-neighbour. Each pass is a pure function of pass 1: deterministic.
    cv::Mat centre(h, w, CV_32FC3);
    std::vector<int64_t> surface(static_cast<size_t>(w) * h);
    auto first = [&](int t) {
      for (int v = t; v < h; v += threads) {
        cv::Vec3f* row = centre.ptr<cv::Vec3f>(v);
        for (int u = 0; u < w; ++u) {
          const Eigen::Vector3d d = r * centre_rays_[static_cast<size_t>(v) * w + u];
          const RayHit hit = scene.CastRay(o, d, options_.max_distance_m);
          row[u] = scene.Shade(hit, d, hit.t * pixel_angle * s);
          surface[static_cast<size_t>(v) * w + u] =
              (static_cast<int64_t>(hit.kind) << 40) ^ (static_cast<int64_t>(hit.index + 1) << 4) ^ (hit.face + 1);
        }
      }
    };
    auto second = [&](int t) {
      const float c = options_.adaptive_contrast;
      for (int v = t; v < h; v += threads) {
        cv::Vec3b* row = out.ptr<cv::Vec3b>(v);
        for (int u = 0; u < w; ++u) {
          const size_t i = static_cast<size_t>(v) * w + u;
          const cv::Vec3f& p = centre.at<cv::Vec3f>(v, u);
          bool edge = false;
          const int nu[4] = {u - 1, u + 1, u, u}, nv[4] = {v, v, v - 1, v + 1};
          for (int n = 0; n < 4 && !edge; ++n) {
            if (nu[n] < 0 || nv[n] < 0 || nu[n] >= w || nv[n] >= h) continue;
            const size_t j = static_cast<size_t>(nv[n]) * w + nu[n];
            const cv::Vec3f& q = centre.at<cv::Vec3f>(nv[n], nu[n]);
            edge = surface[j] != surface[i] || std::abs(p[0] - q[0]) > c ||
                   std::abs(p[1] - q[1]) > c || std::abs(p[2] - q[2]) > c;
          }
          row[u] = to_pixel(edge ? supersampled(v, u) : p);
        }
      }
    };
    for_rows(first);
    for_rows(second);
    return out;
  }
  for_rows([&](int t) {
    for (int v = t; v < h; v += threads) {
      cv::Vec3b* row = out.ptr<cv::Vec3b>(v);
      for (int u = 0; u < w; ++u) row[u] = to_pixel(supersampled(v, u));
    }
  });
  return out;
}

}  // namespace geoloc::sim
