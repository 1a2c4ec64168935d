// ExtractFeatures (common/image/feature_extractor.h): one OpenCV detector per call (created per
// call, so concurrent calls share nothing), ASIFT views by affine skew as in Morel & Yu 2009 /
// OpenCV's asift sample, and the FeatureRecord blob codecs.
#include "common/image/feature_extractor.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace geoloc {
namespace {

static_assert(std::endian::native == std::endian::little, "blobs are little endian");

cv::Ptr<cv::Feature2D> MakeDetector(const FeatureOptions& options, int max_features) {
  switch (options.detector) {
    case FeatureDetector::kSift:
      return cv::SIFT::create(max_features, 3, options.sift_contrast_threshold);
    case FeatureDetector::kAkaze:
      return cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3,
                               static_cast<float>(options.akaze_threshold));
    case FeatureDetector::kOrb:
      return cv::ORB::create(max_features > 0 ? max_features : 100000, 1.2f, 8, 31, 0, 2,
                             cv::ORB::HARRIS_SCORE, 31, options.orb_fast_threshold);
  }
  return nullptr;
}

// Keeps the `limit` strongest (all when limit <= 0), strongest first; descriptors follow.
void KeepStrongest(std::vector<cv::KeyPoint>* keypoints, cv::Mat* descriptors, int limit) {
  std::vector<int> order(keypoints->size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return (*keypoints)[a].response > (*keypoints)[b].response;
  });
  if (limit > 0 && static_cast<int>(order.size()) > limit) order.resize(limit);
  std::vector<cv::KeyPoint> kept(order.size());
  cv::Mat kept_descriptors(static_cast<int>(order.size()), descriptors->cols, descriptors->type());
  for (size_t i = 0; i < order.size(); ++i) {
    kept[i] = (*keypoints)[order[i]];
    descriptors->row(order[i]).copyTo(kept_descriptors.row(static_cast<int>(i)));
  }
  *keypoints = std::move(kept);
  *descriptors = kept_descriptors;
}

struct View {
  cv::Mat image, mask;
  cv::Matx23d original_from_view;  // maps view pixels back to the input image
};

// The affine-skewed view of (tilt, phi_deg) of Morel & Yu: rotate by phi, blur along x with
// 0.8 * sqrt(t^2 - 1), compress x by 1 / t.
View AffineView(const cv::Mat& image, const cv::Mat& mask, double tilt, double phi_deg) {
  View view;
  cv::Matx23d view_from_original(1, 0, 0, 0, 1, 0);
  cv::Mat img = image, msk = mask.empty() ? cv::Mat(image.size(), CV_8U, cv::Scalar(255)) : mask;
  if (phi_deg != 0.0) {
    const double phi = phi_deg * CV_PI / 180.0, s = std::sin(phi), c = std::cos(phi);
    cv::Matx23d rotation(c, -s, 0, s, c, 0);
    std::vector<cv::Point2d> corners = {{0, 0},
                                        {double(image.cols), 0},
                                        {double(image.cols), double(image.rows)},
                                        {0, double(image.rows)}};
    double min_x = 1e18, min_y = 1e18, max_x = -1e18, max_y = -1e18;
    for (const cv::Point2d& p : corners) {
      const double x = c * p.x - s * p.y, y = s * p.x + c * p.y;
      min_x = std::min(min_x, x), max_x = std::max(max_x, x);
      min_y = std::min(min_y, y), max_y = std::max(max_y, y);
    }
    rotation(0, 2) = -min_x;
    rotation(1, 2) = -min_y;
    const cv::Size size(static_cast<int>(std::ceil(max_x - min_x)),
                        static_cast<int>(std::ceil(max_y - min_y)));
    cv::warpAffine(img, img, rotation, size, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::warpAffine(msk, msk, rotation, size, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
    view_from_original = rotation;
  }
  if (tilt != 1.0) {
    const double sigma = 0.8 * std::sqrt(tilt * tilt - 1.0);
    cv::GaussianBlur(img, img, cv::Size(0, 0), sigma, 0.01);
    cv::resize(img, img, cv::Size(), 1.0 / tilt, 1.0, cv::INTER_NEAREST);
    cv::resize(msk, msk, img.size(), 0, 0, cv::INTER_NEAREST);
    for (int j = 0; j < 3; ++j) view_from_original(0, j) /= tilt;
  }
  cv::invertAffineTransform(view_from_original, view.original_from_view);
  view.image = img;
  view.mask = msk;
  return view;
}

}  // namespace

const char* FeatureDetectorName(FeatureDetector detector) {
  switch (detector) {
    case FeatureDetector::kSift:
      return "SIFT";
    case FeatureDetector::kAkaze:
      return "AKAZE";
    case FeatureDetector::kOrb:
      return "ORB";
  }
  return "UNKNOWN";
}

absl::StatusOr<FeatureDetector> ParseFeatureDetector(std::string_view name) {
  const std::string upper = absl::AsciiStrToUpper(std::string(name));
  if (upper == "SIFT") return FeatureDetector::kSift;
  if (upper == "AKAZE") return FeatureDetector::kAkaze;
  if (upper == "ORB") return FeatureDetector::kOrb;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown feature detector '", std::string(name), "' (SIFT, AKAZE or ORB)"));
}

bool IsBinaryDetector(FeatureDetector detector) { return detector != FeatureDetector::kSift; }

absl::Status FeatureOptions::Validate() const {
  if (max_features < 0) return absl::InvalidArgumentError("max_features must be >= 0");
  if (affine_tilts < 0 || affine_tilts > 6) {
    return absl::InvalidArgumentError("affine_tilts must be in [0, 6]");
  }
  if (!(sift_contrast_threshold > 0 && sift_contrast_threshold < 1)) {
    return absl::InvalidArgumentError("sift_contrast_threshold must be in (0, 1)");
  }
  if (!(akaze_threshold > 0 && akaze_threshold < 1)) {
    return absl::InvalidArgumentError("akaze_threshold must be in (0, 1)");
  }
  if (!(clahe_clip_limit >= 0 && clahe_clip_limit <= 40)) {
    return absl::InvalidArgumentError("clahe_clip_limit must be in [0, 40]");
  }
  if (clahe_tile_px < 8) return absl::InvalidArgumentError("clahe_tile_px must be >= 8");
  if (orb_fast_threshold < 1 || orb_fast_threshold > 255) {
    return absl::InvalidArgumentError("orb_fast_threshold must be in [1, 255]");
  }
  return absl::OkStatus();
}

std::string FeatureOptions::ToParams() const {
  std::string params =
      absl::StrFormat("detector=%s;max=%d;tilts=%d;sift_contrast=%g;akaze=%g;orb_fast=%d",
                      FeatureDetectorName(detector), max_features, affine_tilts,
                      sift_contrast_threshold, akaze_threshold, orb_fast_threshold);
  if (clahe_clip_limit > 0) {
    absl::StrAppendFormat(&params, ";clahe=%g/%d", clahe_clip_limit, clahe_tile_px);
  }
  return params;
}

absl::StatusOr<Features> ExtractFeatures(const cv::Mat& image, const FeatureOptions& options,
                                         const cv::Mat& mask) {
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  if (image.empty() || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return absl::InvalidArgumentError("features need a non-empty 8-bit grey or BGR image");
  }
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != image.size())) {
    return absl::InvalidArgumentError("feature mask must be CV_8UC1 of the image's size");
  }
  Features features;
  features.detector = options.detector;
  try {
    cv::Mat gray;
    if (image.channels() == 1) {
      gray = image;
    } else {
      cv::cvtColor(image, gray, image.channels() == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
    }
    if (options.clahe_clip_limit > 0) {
      const cv::Size tiles(std::max(1, (gray.cols + options.clahe_tile_px / 2) / options.clahe_tile_px),
                           std::max(1, (gray.rows + options.clahe_tile_px / 2) / options.clahe_tile_px));
      cv::Mat equalised;
      cv::createCLAHE(options.clahe_clip_limit, tiles)->apply(gray, equalised);
      gray = equalised;
    }
    std::vector<View> views;
    views.push_back({gray, mask, cv::Matx23d(1, 0, 0, 0, 1, 0)});
    for (int k = 1; k <= options.affine_tilts; ++k) {
      const double tilt = std::pow(std::sqrt(2.0), k);
      for (double phi = 0; phi < 180.0; phi += 72.0 / tilt) {
        views.push_back(AffineView(gray, mask, tilt, phi));
      }
    }
    // Each view may contribute a generous share; the final cut keeps the strongest overall.
    // A single view (no affine tilts) gets exactly max_features: the detector keeps the
    // strongest by response before it computes descriptors, which is the final cut already, so
    // a larger share only computed descriptors for keypoints that KeepStrongest then dropped
    // (up to twice the SIFT descriptor work per keyframe).
    const int per_view =
        options.max_features == 0 ? 0
        : views.size() == 1
            ? options.max_features
            : std::max(100, 2 * options.max_features / static_cast<int>(views.size()));
    std::vector<cv::Mat> descriptor_blocks;
    for (const View& view : views) {
      cv::Ptr<cv::Feature2D> detector = MakeDetector(options, per_view);
      std::vector<cv::KeyPoint> keypoints;
      cv::Mat descriptors;
      detector->detectAndCompute(view.image, view.mask, keypoints, descriptors);
      if (keypoints.empty()) continue;
      if (options.detector == FeatureDetector::kSift) descriptors.convertTo(descriptors, CV_8U);
      for (cv::KeyPoint& kp : keypoints) {
        const cv::Matx23d& a = view.original_from_view;
        const double x = kp.pt.x, y = kp.pt.y;
        kp.pt = cv::Point2f(static_cast<float>(a(0, 0) * x + a(0, 1) * y + a(0, 2)),
                            static_cast<float>(a(1, 0) * x + a(1, 1) * y + a(1, 2)));
      }
      features.keypoints.insert(features.keypoints.end(), keypoints.begin(), keypoints.end());
      descriptor_blocks.push_back(descriptors);
    }
    if (!descriptor_blocks.empty()) cv::vconcat(descriptor_blocks, features.descriptors);
    if (features.descriptors.empty()) {
      features.keypoints.clear();
      features.descriptors =
          cv::Mat(0, options.detector == FeatureDetector::kSift ? 128 : 32, CV_8U);
    }
    KeepStrongest(&features.keypoints, &features.descriptors, options.max_features);
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("feature extraction failed: ", e.what()));
  }
  return features;
}

cv::Mat MatchableDescriptors(const cv::Mat& descriptors, FeatureDetector detector, bool root_sift) {
  if (IsBinaryDetector(detector)) return descriptors;
  cv::Mat out;
  if (!root_sift || descriptors.empty()) {
    descriptors.convertTo(out, CV_32F);
    return out;
  }
  // RootSIFT per row: float(sqrt(double(float(v)) / L1)). In doubles throughout (a float
  // promotes exactly), the square roots taken by cv::sqrt's SIMD loop (IEEE, correctly
  // rounded as std::sqrt), then rounded to float once: the same bits as the scalar loop, at a
  // fraction of its cost (the query's and every gathered map row pass here per keyframe).
  cv::Mat as_float, values;
  descriptors.convertTo(as_float, CV_32F);
  as_float.convertTo(values, CV_64F);
  for (int r = 0; r < values.rows; ++r) {
    double* row = values.ptr<double>(r);
    double l1 = 0;
    for (int c = 0; c < values.cols; ++c) l1 += std::abs(row[c]);
    const double inv = l1 > 0 ? 1.0 / l1 : 0.0;
    for (int c = 0; c < values.cols; ++c) row[c] *= inv;
  }
  cv::sqrt(values, values);
  values.convertTo(out, CV_32F);
  return out;
}

std::string EncodeKeypoints(const std::vector<cv::KeyPoint>& keypoints) {
  std::string blob(keypoints.size() * 16, '\0');
  char* out = blob.data();
  for (const cv::KeyPoint& kp : keypoints) {
    const float values[4] = {kp.pt.x, kp.pt.y, kp.size, kp.angle};
    std::memcpy(out, values, sizeof(values));
    out += sizeof(values);
  }
  return blob;
}

absl::StatusOr<std::vector<cv::KeyPoint>> DecodeKeypoints(std::string_view blob, int count) {
  if (count < 0 || blob.size() != static_cast<size_t>(count) * 16) {
    return absl::InvalidArgumentError(
        absl::StrCat("keypoint blob of ", blob.size(), " bytes does not hold ", count));
  }
  std::vector<cv::KeyPoint> keypoints(count);
  for (int i = 0; i < count; ++i) {
    float values[4];
    std::memcpy(values, blob.data() + 16 * i, sizeof(values));
    keypoints[i] = cv::KeyPoint(values[0], values[1], values[2], values[3]);
    keypoints[i].response = static_cast<float>(count - i);  // stored strongest first
  }
  return keypoints;
}

std::string EncodeDescriptors(const cv::Mat& descriptors) {
  std::string blob;
  blob.reserve(descriptors.total() * descriptors.elemSize());
  for (int r = 0; r < descriptors.rows; ++r) {
    blob.append(reinterpret_cast<const char*>(descriptors.ptr(r)),
                descriptors.cols * descriptors.elemSize());
  }
  return blob;
}

absl::StatusOr<cv::Mat> DecodeDescriptors(std::string_view blob, int count,
                                          int bytes_per_descriptor) {
  if (count < 0 || bytes_per_descriptor <= 0 ||
      blob.size() != static_cast<size_t>(count) * bytes_per_descriptor) {
    return absl::InvalidArgumentError(absl::StrCat("descriptor blob of ", blob.size(),
                                                   " bytes does not hold ", count, " x ",
                                                   bytes_per_descriptor));
  }
  cv::Mat descriptors(count, bytes_per_descriptor, CV_8U);
  if (count > 0) std::memcpy(descriptors.data, blob.data(), blob.size());
  return descriptors;
}

}  // namespace geoloc
