// What every localization engine gets for one keyframe or photo: the grey image decoded once,
// features computed on first request and shared by all engines of the keyframe, the camera, the
// priors (position, camera attitude, height above ground) and the object detections. All in the
// map's local ENU frame (common/geo LocalFrame); camera axes OpenCV.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "common/image/feature_extractor.h"
#include "common/image/camera_model.h"

namespace geoloc::engine {

// An 8-bit grey keyframe image plus its features per FeatureOptions, computed on first request.
// Thread-safe: engines running concurrently on one keyframe share one computation per options.
class KeyframeImage {
 public:
  explicit KeyframeImage(cv::Mat grey);
  // Decodes JPEG or PNG bytes to grey (as OrthoRegistrar::RegisterEncoded does) and records the
  // decode time. INVALID_ARGUMENT when the bytes do not decode.
  static absl::StatusOr<std::shared_ptr<const KeyframeImage>> Decode(const std::string& bytes);

  const cv::Mat& grey() const { return grey_; }
  double decode_ms() const { return decode_ms_; }
  // Features of the full-resolution grey image with `options`; the first call per distinct
  // options computes them, later calls (any thread) share the result. Errors are not cached.
  absl::StatusOr<std::shared_ptr<const Features>> GetFeatures(const FeatureOptions& options) const;

 private:
  struct Entry {
    absl::Mutex mutex;
    std::shared_ptr<const Features> features ABSL_GUARDED_BY(mutex);
  };
  cv::Mat grey_;
  double decode_ms_ = 0;
  mutable absl::Mutex mutex_;
  mutable std::map<std::string, std::shared_ptr<Entry>> features_ ABSL_GUARDED_BY(mutex_);
};

// Where the camera is believed to be (camera centre).
struct PositionPrior {
  Eigen::Vector3d position_in_enu = Eigen::Vector3d::Zero();
  double horizontal_sigma_m = 30;  // 1-sigma, > 0
  bool height_known = false;       // position_in_enu.z() is the camera's ENU up
  double vertical_sigma_m = 0;     // 1-sigma of that height, >= 0; 0 = not given
};

// Camera attitude prior (IMU + mount, gimbal, or the fused pose), camera axes in map ENU.
struct CameraAttitudePrior {
  Eigen::Quaterniond enu_from_cam = Eigen::Quaterniond::Identity();
  double tilt_sigma_deg = 5;  // 1-sigma of roll / pitch (the gravity direction), > 0
  double yaw_sigma_deg = 5;   // 1-sigma of the heading, > 0; >= 180 = heading unknown
};

// A VO map point the keyframe observes (the client's VO, e.g. ORB-SLAM map points): its
// position in the VO frame of the keyframe's segment (VO units, arbitrary scale) and its raw
// pixel in this keyframe. The same point_id in several keyframes is the same point.
struct MapPointObservation {
  uint64_t point_id = 0;
  Eigen::Vector3d point_in_vo = Eigen::Vector3d::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct KeyframeInput {
  uint64_t seq = 0;        // keyframe seq; 0 for a single photo
  double timestamp_s = 0;  // capture time (0 if unknown)
  std::shared_ptr<const KeyframeImage> image;  // required
  CameraModel camera;
  std::optional<PositionPrior> position;       // none: only engines with a global search run
  std::optional<CameraAttitudePrior> attitude;
  std::optional<double> agl_m;                 // camera height above ground (rangefinder), > 0
  std::vector<DetectionBox> detections;        // raw image pixels
  std::vector<MapPointObservation> map_points; // empty when the client sends none
  // Metres per VO unit at this keyframe (the session's fused scale), when known: lets an
  // engine that works in the VO frame (street view PnP) turn VO distances into metres.
  std::optional<double> vo_metres_per_unit;
};

}  // namespace geoloc::engine
