// ArUco marker detection and per-detection pose (seed 002 sec. 2.2, issue 13 item 1): OpenCV
// aruco, sub-pixel corners (cornerSubPix, then lines fitted to the four outer edges and
// intersected), IPPE-square PnP + Levenberg-Marquardt per marker, the pose
// covariance sigma^2 (J^T J)^-1 of the four corner reprojections, and the VO scale a metric
// detection implies. Marker frame: x right, y up in the marker plane, z out of it (towards a
// camera that sees the marker), as common/map MarkerRecord.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/geometry/rigid3.h"
#include "common/image/camera_model.h"

namespace geoloc {

// The predefined OpenCV dictionary of a name such as "DICT_4X4_50" or "DICT_APRILTAG_36h11";
// INVALID_ARGUMENT for an unknown name.
absl::StatusOr<cv::Ptr<cv::aruco::Dictionary>> MarkerDictionaryByName(const std::string& name);

struct MarkerDetectorOptions {
  std::string dictionary = "DICT_4X4_50";
  // Black-border side length per marker id (metres); ids not listed use default_size_m, and
  // when that is <= 0 they are reported without a pose.
  std::map<int, double> size_m_by_id;
  double default_size_m = 0;
  bool subpixel_refinement = true;  // CORNER_REFINE_SUBPIX
  // Then fit a line to each side's outer edge and intersect (unbiased for blurred corners).
  bool edge_refinement = true;
  int subpixel_window_px = 3;       // cornerRefinementWinSize
  double min_sigma_px = 0.1;        // floor of the corner sigma used by the covariance
  // A detection whose PnP reprojection RMS exceeds this keeps its corners but has no pose.
  double max_reprojection_px = 3.0;
  double min_side_px = 8;  // smaller detections are dropped (too few pixels for a pose)
  // Candidate search (OpenCV's adaptive thresholds: one pass per window size min, min + step,
  // ... <= max); fewer passes are faster, more find markers under uneven light.
  int threshold_window_min_px = 3;
  int threshold_window_max_px = 23;
  int threshold_window_step_px = 10;
  // Contours whose perimeter is below 4 * min_side_px are dropped inside OpenCV's candidate
  // search (they would be dropped afterwards anyway), which skips most texture contours.
  bool prune_small_contours = true;
  // OpenCV's ArUco3 strategy (Romero-Ramirez et al. 2018): candidates searched on an image
  // downscaled so that a marker of min_side_px becomes aruco3_canonical_side_px, one threshold
  // pass; the corners are then refined at full resolution (sub-pixel + edges).
  bool use_aruco3 = false;
  int aruco3_canonical_side_px = 16;
  // Tracking search (MarkerTracker): one threshold pass of this window over the whole image,
  // every window in a region (the marker's box plus max(margin, half its size)) around each
  // marker of the previous keyframe that the one pass missed.
  int tracking_window_px = 11;
  double tracking_margin_px = 24;

  // INVALID_ARGUMENT for an unknown dictionary, non-positive listed sizes or thresholds.
  absl::Status Validate() const;
};

struct MarkerPose {
  Rigid3d cam_from_marker;
  // [t_x, t_y, t_z, w_x, w_y, w_z] in the camera frame: translation of cam_from_marker (m) and
  // a small rotation applied on the left of its rotation (rad).
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  double rms_px = 0;    // corner reprojection RMS
  double sigma_px = 0;  // the pixel sigma of the covariance: max(floor, residual estimate)
  // Reprojection RMS of the other IPPE solution (the mirror ambiguity); a small ratio of the
  // two means the rotation is poorly determined.
  double alternative_rms_px = 0;
};

struct MarkerDetection {
  int marker_id = 0;
  std::array<cv::Point2d, 4> corners_px;  // raw pixels, marker TL, TR, BR, BL
  double size_m = 0;                      // 0 when unknown
  bool has_pose = false;
  MarkerPose pose;                        // valid when has_pose
};

// Marker pose from its four raw corners (TL, TR, BR, BL) and side length. INVALID_ARGUMENT for
// a bad camera, non-positive size or non-finite corners; FAILED_PRECONDITION when PnP fails or
// puts the marker behind the camera.
absl::StatusOr<MarkerPose> EstimateMarkerPose(const std::array<cv::Point2d, 4>& corners_px,
                                              double size_m, const CameraModel& camera,
                                              double min_sigma_px = 0.1);

// sigma_px^2 (J^T J)^-1 of the corner reprojections under cam_from_marker (parameterized as
// MarkerPose::covariance); a huge diagonal when J^T J is singular.
Eigen::Matrix<double, 6, 6> MarkerPoseCovariance(const Rigid3d& cam_from_marker, double size_m,
                                                 const CameraModel& camera, double sigma_px);

// The marker corners (TL, TR, BR, BL) in the marker frame, metres.
std::array<Eigen::Vector3d, 4> MarkerCornersInMarker(double size_m);

class MarkerDetector {
 public:
  // INVALID_ARGUMENT when the options do not validate.
  static absl::StatusOr<MarkerDetector> Create(const MarkerDetectorOptions& options);

  // All markers of the dictionary in `image` (8-bit grey or BGR, camera.width x camera.height),
  // ordered by id. INVALID_ARGUMENT for an empty image, wrong size or type, or a bad camera.
  // Thread-safe.
  absl::StatusOr<std::vector<MarkerDetection>> Detect(const cv::Mat& image,
                                                      const CameraModel& camera) const;

  // Detect with a search plan: full_search: every threshold window over the image (Detect);
  // otherwise one pass of tracking_window_px over the image plus every window around each
  // marker of `previous` (may be null) that the pass missed. Thread-safe.
  absl::StatusOr<std::vector<MarkerDetection>> DetectTracked(
      const cv::Mat& image, const CameraModel& camera,
      const std::vector<MarkerDetection>* previous, bool full_search) const;

  const MarkerDetectorOptions& options() const { return options_; }

 private:
  MarkerDetector() = default;
  MarkerDetectorOptions options_;
  cv::Ptr<cv::aruco::Dictionary> dictionary_;
  cv::Ptr<cv::aruco::DetectorParameters> parameters_;
};

struct MarkerTrackerOptions {
  // A full search (every threshold window) on the first keyframe and every this many keyframes (new markers the one-pass search misses are found
  // there); tracking searches between.
  int full_search_every = 4;
  absl::Status Validate() const;  // INVALID_ARGUMENT when full_search_every < 1
};

// Per-sequence detection (one session's keyframes, in order): cheaper than Detect on every
// keyframe by reusing the previous keyframe's markers as regions of interest. Not thread-safe.
class MarkerTracker {
 public:
  // `detector` must outlive the tracker. INVALID_ARGUMENT for a null detector or bad options.
  static absl::StatusOr<MarkerTracker> Create(const MarkerDetector* detector,
                                              const MarkerTrackerOptions& options = {});
  absl::StatusOr<std::vector<MarkerDetection>> Detect(const cv::Mat& image, const CameraModel& camera);

 private:
  MarkerTracker(const MarkerDetector* detector, MarkerTrackerOptions options)
      : detector_(detector), options_(options) {}
  const MarkerDetector* detector_;
  MarkerTrackerOptions options_;
  std::vector<MarkerDetection> previous_;
  int frames_since_full_ = 0;
  bool first_ = true;
};

// Metres per VO unit implied by one metric detection: camera-to-marker range from the PnP over
// the VO range |marker_in_vo - camera centre|. INVALID_ARGUMENT without a pose or when the VO
// range is (almost) zero or not finite.
absl::StatusOr<double> VoScaleFromDetection(const MarkerDetection& detection,
                                            const Rigid3d& vo_from_cam,
                                            const Eigen::Vector3d& marker_in_vo);

}  // namespace geoloc
