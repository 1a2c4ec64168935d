// Seed 000 section 3: ASIFT-style virtual views of an image. Each view simulates a camera
// turned by `tilt_deg` about an axis in the image plane at `longitude_deg` from the image x
// axis (longitude 0, tilt > 0: the camera pitched up). Two projection models:
//  - kPerspective: the homography K R K^-1 of that rotation (needs the intrinsics); the sign
//    of the tilt matters, so the paper's tilts {0, +40, -40} are three distinct views;
//  - kAffine: ASIFT's affine camera, a compression by t = 1 / cos(tilt) along the longitude
//    direction (the sign of the tilt does not matter; duplicates are dropped).
// SIFT runs on every view; keypoints are mapped back to the original image, each remembering
// the view it came from (the histogram voting of the place recognizer bins by view).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/image/feature_extractor.h"

namespace geoloc::streetview {

enum class ViewProjection { kPerspective, kAffine };

struct VirtualView {
  double tilt_deg = 0;       // in (-80, 80)
  double longitude_deg = 0;  // direction of the tilt axis in the image, degrees
};

struct VirtualViewOptions {
  // Seed 000 / Majdik et al.: 0 and +-40 degrees about the image x axis.
  std::vector<double> tilts_deg = {0, 40, -40};
  std::vector<double> longitudes_deg = {0};  // every non-zero tilt is simulated at each one
  ViewProjection projection = ViewProjection::kPerspective;
  // A warped view is scaled down to at most this many times the original pixel count.
  double max_area_ratio = 1.5;
  FeatureOptions features;  // per view; affine_tilts must stay 0 (the views are the tilts)
  int max_features_per_view = 1500;  // strongest per view; 0 = no limit

  absl::Status Validate() const;
  // The distinct views these options simulate (the zero tilt once, first).
  std::vector<VirtualView> Views() const;
};

// Forward map of one view: original pixel -> view pixel (3x3, affine ones have last row 001),
// and the size of the view image.
struct ViewWarp {
  cv::Matx33d view_from_image;
  cv::Size size;
};

// INVALID_ARGUMENT when the perspective model lacks a focal length (K(0,0) <= 0) or the view
// maps the image outside the plane (a tilt past the field of view).
absl::StatusOr<ViewWarp> ComputeViewWarp(const VirtualView& view, cv::Size image_size,
                                         const cv::Matx33d& K, ViewProjection projection,
                                         double max_area_ratio);

struct ViewFeatures {
  std::vector<cv::KeyPoint> keypoints;  // original image pixels
  cv::Mat descriptors;                  // CV_8U SIFT rows
  std::vector<int> view;                // index into `views` per keypoint
  std::vector<VirtualView> views;
};

// The rotation of a perspective view's virtual camera: X_view = view_from_cam * X_cam (camera
// axes OpenCV); ComputeViewWarp's homography is K * view_from_cam * K^-1.
cv::Matx33d ViewFromCamera(const VirtualView& view);

// The views of `views` worth simulating for a camera with attitude enu_from_cam (camera axes in
// ENU, z up): the zero tilt, and every perspective view whose optical axis is nearer the
// horizon than the camera's by more than margin_deg (street views look along the street, so a
// view turning a forward-oblique camera further from the horizon cannot help). The affine
// model (no rotation) keeps every view.
std::vector<VirtualView> ViewsForAttitude(const std::vector<VirtualView>& views,
                                          const cv::Matx33d& enu_from_cam,
                                          ViewProjection projection, double margin_deg);

// Features of every view of an 8-bit grey image. `K` gives the perspective model's
// intrinsics (when K(0,0) <= 0 a focal length of the image width is assumed, about 53 deg
// horizontal field of view). Deterministic.
absl::StatusOr<ViewFeatures> ExtractViewFeatures(const cv::Mat& grey, const cv::Matx33d& K,
                                                 const VirtualViewOptions& options);
// The same for an explicit list of views (e.g. ViewsForAttitude's); `zero_view` (optional): the
// tilt-0 view's features already computed with options.features and max_features_per_view
// (e.g. shared by the keyframe's other engines), used instead of extracting them again.
absl::StatusOr<ViewFeatures> ExtractViewFeatures(const cv::Mat& grey, const cv::Matx33d& K,
                                                 const VirtualViewOptions& options,
                                                 const std::vector<VirtualView>& views,
                                                 const Features* zero_view = nullptr);

}  // namespace geoloc::streetview
