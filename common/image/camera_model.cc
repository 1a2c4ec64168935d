#include "common/image/camera_model.h"

#include <cmath>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {

absl::Status CameraModel::Validate() const {
  if (width <= 0 || height <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("camera size ", width, "x", height));
  }
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(K.val[i])) return absl::InvalidArgumentError("camera K is not finite");
  }
  if (!(K(0, 0) > 0 && K(1, 1) > 0) || K(2, 2) != 1 || K(1, 0) != 0 || K(2, 0) != 0 ||
      K(2, 1) != 0) {
    return absl::InvalidArgumentError("camera K must be [fx s cx; 0 fy cy; 0 0 1], fx, fy > 0");
  }
  if (!dist.empty()) {
    const int n = static_cast<int>(dist.total());
    if (dist.type() != CV_64F || (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)) {
      return absl::InvalidArgumentError("camera dist must be CV_64F with 4/5/8/12/14 values");
    }
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(dist.at<double>(i))) {
        return absl::InvalidArgumentError("camera dist is not finite");
      }
    }
  }
  return absl::OkStatus();
}

cv::Point2d CameraModel::Undistort(const cv::Point2d& raw_px) const {
  if (dist.empty()) return raw_px;
  std::vector<cv::Point2d> in = {raw_px}, out;
  cv::undistortPoints(in, out, K, dist, cv::noArray(), K);
  return out[0];
}

}  // namespace geoloc
