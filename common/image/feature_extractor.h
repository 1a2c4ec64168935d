// Local features for image-to-map registration: SIFT (default; RootSIFT at matching time),
// AKAZE and ORB through OpenCV, optional ASIFT-style affine simulation for oblique frames, and
// the blob encoding the map store keeps precomputed features in (db FeatureRecord).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace geoloc {

enum class FeatureDetector { kSift, kAkaze, kOrb };

// "SIFT", "AKAZE", "ORB": the detector key of stored FeatureRecords.
const char* FeatureDetectorName(FeatureDetector detector);
// Case-insensitive inverse of FeatureDetectorName; INVALID_ARGUMENT for anything else.
absl::StatusOr<FeatureDetector> ParseFeatureDetector(std::string_view name);
// True for detectors with binary (Hamming) descriptors.
bool IsBinaryDetector(FeatureDetector detector);

struct FeatureOptions {
  FeatureDetector detector = FeatureDetector::kSift;
  int max_features = 2000;                // strongest by response over all views; 0 = no limit
  int affine_tilts = 0;                   // ASIFT tilts t = sqrt(2)^k, k = 1..affine_tilts; 0 off
  double sift_contrast_threshold = 0.02;  // below OpenCV's 0.04: aerial texture is low-contrast
  double akaze_threshold = 0.0005;
  int orb_fast_threshold = 10;
  // > 0: contrast-limited adaptive histogram equalisation (CLAHE, clip limit, tiles of about
  // clahe_tile_px) of the grey image before detection, against exposure, gamma and shadow
  // differences between the keyframe and the map. 0 = off.
  double clahe_clip_limit = 0;
  int clahe_tile_px = 128;

  absl::Status Validate() const;
  // "detector=SIFT;max=2000;..." recorded with stored features.
  std::string ToParams() const;
};

struct Features {
  FeatureDetector detector = FeatureDetector::kSift;
  std::vector<cv::KeyPoint> keypoints;  // image pixels, strongest response first
  cv::Mat descriptors;                  // CV_8U, one row per keypoint (SIFT values 0..255)
};

// Features of an 8-bit grey or BGR(A) image; `mask` (CV_8U, same size, non-zero = allowed) is
// optional. INVALID_ARGUMENT for an empty or unsupported image or mask, INTERNAL when OpenCV
// throws. Deterministic for the same input and options.
absl::StatusOr<Features> ExtractFeatures(const cv::Mat& image, const FeatureOptions& options,
                                         const cv::Mat& mask = cv::Mat());

// Descriptors as the matcher wants them: SIFT -> CV_32F (RootSIFT: L1-normalised, square root
// when `root_sift`); binary descriptors are returned unchanged.
cv::Mat MatchableDescriptors(const cv::Mat& descriptors, FeatureDetector detector, bool root_sift);

// Keypoint blob: count * (x, y, size, angle) float32 little endian (16 bytes each).
std::string EncodeKeypoints(const std::vector<cv::KeyPoint>& keypoints);
// INVALID_ARGUMENT when the blob is not count * 16 bytes.
absl::StatusOr<std::vector<cv::KeyPoint>> DecodeKeypoints(std::string_view blob, int count);
// Descriptor blob: the CV_8U rows back to back.
std::string EncodeDescriptors(const cv::Mat& descriptors);
// INVALID_ARGUMENT when the blob is not count * bytes_per_descriptor bytes.
absl::StatusOr<cv::Mat> DecodeDescriptors(std::string_view blob, int count,
                                          int bytes_per_descriptor);

}  // namespace geoloc
