// SimulateDetections: projection, clipping, occlusion, noise.
#include "tests/sim/detection_sim.h"

#include <algorithm>
#include <cmath>

namespace geoloc::sim {

absl::Status DetectionOptions::Validate() const {
  if (box_sigma_px < 0 || miss_probability < 0 || miss_probability > 1 || false_positives_per_frame < 0)
    return absl::InvalidArgumentError("detection noise parameters out of range");
  return absl::OkStatus();
}

std::vector<Detection> SimulateDetections(const Scene& scene, const CameraModel& cam,
                                          const Rigid3d& enu_from_cam, const DetectionOptions& o,
                                          Rng& rng, int* next_false_id, std::vector<int>* visible) {
  std::vector<Detection> out;
  const Rigid3d cam_from_enu = enu_from_cam.Inverse();
  const World& w = scene.world();
  for (const SceneBox& b : scene.vehicle_boxes()) {
    const Eigen::Vector3d c3(b.center.x(), b.center.y(), 0.5 * (b.z_min + b.z_max));
    const Eigen::Vector3d in_cam = cam_from_enu * c3;
    if (in_cam.z() < 1.0 || in_cam.z() > 250) continue;
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    bool ok = true;
    for (int k = 0; k < 8; ++k) {
      const double lx = (k & 1 ? 1 : -1) * b.half_x, ly = (k & 2 ? 1 : -1) * b.half_y;
      const Eigen::Vector3d p(b.center.x() + b.cos_yaw * lx - b.sin_yaw * ly,
                              b.center.y() + b.sin_yaw * lx + b.cos_yaw * ly, k & 4 ? b.z_max : b.z_min);
      Eigen::Vector2d px;
      if (!cam.Project(cam_from_enu * p, &px)) { ok = false; break; }
      x0 = std::min(x0, px.x()); y0 = std::min(y0, px.y());
      x1 = std::max(x1, px.x()); y1 = std::max(y1, px.y());
    }
    if (!ok) continue;
    const double area = (x1 - x0) * (y1 - y0);
    const double cx0 = std::max(x0, -0.5), cy0 = std::max(y0, -0.5);
    const double cx1 = std::min(x1, cam.width - 0.5), cy1 = std::min(y1, cam.height - 0.5);
    if (cx1 - cx0 < o.min_box_px || cy1 - cy0 < o.min_box_px) continue;
    if ((cx1 - cx0) * (cy1 - cy0) < 0.5 * area) continue;
    // Visible when a ray to the top centre or the centre hits this vehicle first.
    bool seen = false;
    for (double z : {b.z_max - 0.05, 0.5 * (b.z_min + b.z_max)}) {
      const Eigen::Vector3d target(b.center.x(), b.center.y(), z);
      const Eigen::Vector3d d = (target - enu_from_cam.translation).normalized();
      const RayHit hit = scene.CastRay(enu_from_cam.translation, d, 400);
      seen |= hit.kind == HitKind::kVehicle && hit.index == b.index;
    }
    if (!seen) continue;
    visible->push_back(b.index);
    if (rng.Bernoulli(o.miss_probability)) continue;
    Detection det;
    det.vehicle = b.index;
    det.track_id = w.vehicles[b.index].id;
    det.class_name = w.vehicles[b.index].class_name;
    const double n[4] = {rng.Normal(0, o.box_sigma_px), rng.Normal(0, o.box_sigma_px),
                         rng.Normal(0, o.box_sigma_px), rng.Normal(0, o.box_sigma_px)};
    const double bx0 = std::clamp(cx0 + n[0], 0.0, cam.width - 1.0), by0 = std::clamp(cy0 + n[1], 0.0, cam.height - 1.0);
    const double bx1 = std::clamp(cx1 + n[2], bx0 + 1, cam.width - 0.0), by1 = std::clamp(cy1 + n[3], by0 + 1, cam.height - 0.0);
    det.box = cv::Rect2d(bx0, by0, bx1 - bx0, by1 - by0);
    det.score = std::clamp(0.55 + 0.4 * rng.Uniform(), 0.0, 0.99);
    out.push_back(det);
  }
  const int false_count = rng.Bernoulli(o.false_positives_per_frame) ? 1 : 0;
  for (int k = 0; k < false_count; ++k) {
    Detection det;
    det.track_id = (*next_false_id)++;
    det.class_name = "car";
    const double sw = rng.Uniform(12, 60), sh = rng.Uniform(12, 60);
    det.box = cv::Rect2d(rng.Uniform(0, cam.width - sw), rng.Uniform(0, cam.height - sh), sw, sh);
    det.score = rng.Uniform(0.3, 0.6);
    out.push_back(det);
  }
  return out;
}

}  // namespace geoloc::sim
