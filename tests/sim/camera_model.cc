// CameraModel: OpenCV distortion forward and inverse.
#include "tests/sim/camera_model.h"

#include "absl/strings/str_format.h"

namespace geoloc::sim {

CameraModel CameraModel::Default(int width, int height) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = 0.8 * width;
  c.cx = 0.5 * width - 0.5 + 0.004 * width;
  c.cy = 0.5 * height - 0.5 - 0.003 * height;
  c.k1 = -0.06;
  c.k2 = 0.012;
  c.p1 = 0.0004;
  c.p2 = -0.0003;
  c.k3 = 0;
  return c;
}

Eigen::Vector2d CameraModel::Distort(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d CameraModel::Undistort(const Eigen::Vector2d& xd) const {
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 30; ++it) {
    const double r2 = x.squaredNorm();
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dx = 2 * p1 * x.x() * x.y() + p2 * (r2 + 2 * x.x() * x.x());
    const double dy = p1 * (r2 + 2 * x.y() * x.y()) + 2 * p2 * x.x() * x.y();
    const Eigen::Vector2d next((xd.x() - dx) / radial, (xd.y() - dy) / radial);
    const double change = (next - x).squaredNorm();
    x = next;
    if (change < 1e-26) break;
  }
  return x;
}

bool CameraModel::Project(const Eigen::Vector3d& p, Eigen::Vector2d* pixel) const {
  if (p.z() <= 1e-6) return false;
  const Eigen::Vector2d d = Distort(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  *pixel = Eigen::Vector2d(fx * d.x() + cx, fy * d.y() + cy);
  return true;
}

Eigen::Vector3d CameraModel::PixelRay(double u, double v) const {
  const Eigen::Vector2d x = Undistort(Eigen::Vector2d((u - cx) / fx, (v - cy) / fy));
  return Eigen::Vector3d(x.x(), x.y(), 1.0);
}

std::string CameraModel::ToYaml() const {
  return absl::StrFormat(
      "# Pinhole + OpenCV distortion; pixel centres at integer coordinates.\n"
      "width: %d\nheight: %d\nfx: %.6f\nfy: %.6f\ncx: %.6f\ncy: %.6f\n"
      "distortion: [%.8f, %.8f, %.8f, %.8f, %.8f]\n",
      width, height, fx, fy, cx, cy, k1, k2, p1, p2, k3);
}

CameraModel CameraModel::Resized(int new_width, int new_height) const {
  CameraModel c = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  c.width = new_width;
  c.height = new_height;
  c.fx = fx * sx;
  c.fy = fy * sy;
  c.cx = (cx + 0.5) * sx - 0.5;
  c.cy = (cy + 0.5) * sy - 0.5;
  return c;
}

}  // namespace geoloc::sim
