// Verification of an image-to-ground model before it is trusted: geometric sanity of the
// homography (orientation preserved, horizon outside the image, plausible scale, bounded
// anisotropy) and seed 003's false-positive guard, the normalized correlation of the edge
// images of the warped keyframe and the orthophoto under it.
#pragma once

#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace geoloc {

struct GroundModelCheck {
  bool ok = false;
  std::string reason;     // why not, when !ok
  double gsd_m = 0;       // sqrt(ground area / image area): metres per pixel
  double anisotropy = 0;  // singular value ratio of the Jacobian at the image centre
};

// Checks ground_from_image ((u, v, 1) undistorted pixels -> (east, north, 1)) over an image of
// `size`: every corner maps in front (w > 0, no horizon in view), the footprint is a convex
// quadrilateral with the image's orientation (no mirror), anisotropy <= max_anisotropy and,
// when expected_gsd_m is given, gsd within a factor max_scale_error of it.
GroundModelCheck CheckGroundModel(const cv::Matx33d& ground_from_image, const cv::Size& size,
                                  std::optional<double> expected_gsd_m, double max_anisotropy,
                                  double max_scale_error);

// Normalized edge correlation in [-1, 1] of two equally sized 8-bit grey images over the
// non-zero pixels of `mask`: edges by Canny with thresholds from each image's own median
// (so brightness and contrast differences cancel), softened by a Gaussian of `blur_px` so
// small misalignments still correlate, then the Pearson coefficient (seed 003, eq. 1).
// Returns 0 when the mask is (almost) empty or an image is flat.
double EdgeCorrelation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask,
                       double blur_px = 1.5);

// log10 of the number of false alarms of a robust model's inlier set (the a-contrario test of
// Moisan and Stival, ORSA): `inliers` of `matches` lie within `radius_px` of the model's
// prediction, the model having been fitted from minimal samples of `sample_size` matches. Under
// the background hypothesis (wrong place: each match's target point uniform over `area_px`, the
// region the matched points can land in) a match fits by chance with probability
// alpha = pi r^2 / area, and NFA = (n - s) C(n, k) C(k, s) alpha^(k - s). NFA < 10^t means fewer
// than 10^t such inlier sets are expected by chance. +infinity when k <= s.
double LogNfa(int matches, int inliers, int sample_size, double radius_px, double area_px);

}  // namespace geoloc
