// Synthetic street scenes for the street-view tests: random "facade" textures (one per
// building) and the homography of a facade plane seen from a camera that is raised and
// pitched (air-ground geometry).
#pragma once

#include <cmath>
#include <cstdint>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace geoloc::streetview::testing {

inline cv::Matx33d TestK() { return {520, 0, 319.5, 0, 520, 239.5, 0, 0, 1}; }

// A 640 x 480 texture of random rectangles, discs and strokes, distinct per seed.
inline cv::Mat Facade(uint64_t seed) {
  cv::RNG rng(seed * 7919 + 17);
  cv::Mat img(480, 640, CV_8U, cv::Scalar(rng.uniform(70, 180)));
  for (int i = 0; i < 260; ++i) {
    const cv::Scalar grey(rng.uniform(0, 256));
    const cv::Point p(rng.uniform(0, 640), rng.uniform(0, 480));
    switch (rng.uniform(0, 3)) {
      case 0:
        cv::rectangle(img, cv::Rect(p.x, p.y, rng.uniform(6, 60), rng.uniform(6, 60)), grey,
                      cv::FILLED);
        break;
      case 1:
        cv::circle(img, p, rng.uniform(3, 25), grey, cv::FILLED, cv::LINE_AA);
        break;
      default:
        cv::line(img, p, cv::Point(p.x + rng.uniform(-60, 60), p.y + rng.uniform(-60, 60)), grey,
                 rng.uniform(1, 5), cv::LINE_AA);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.8);
  return img;
}

// Homography reference pixel -> query pixel of the plane z = depth_m in front of the reference
// camera, for a query camera raised by rise_m (OpenCV y down: up is -y) and pitched down by
// pitch_deg (rotation about its x axis).
inline cv::Matx33d AirGroundHomography(double depth_m, double rise_m, double pitch_deg) {
  const cv::Matx33d K = TestK();
  const double a = pitch_deg * M_PI / 180.0;
  // query_from_ref rotation: the query looks down (its z turns towards +y of the reference).
  const cv::Matx33d R(1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a));
  const cv::Vec3d c(0, -rise_m, 0);     // query centre in the reference frame
  const cv::Vec3d t = -(R * c);          // X_q = R X_r + t
  const cv::Matx33d plane = R + cv::Matx33d(0, 0, t[0], 0, 0, t[1], 0, 0, t[2]) * (1.0 / depth_m);
  return K * plane * K.inv();
}

// General form: plane z = depth_m of the reference camera, query centre `centre` in the
// reference camera frame, query_from_ref rotation R (X_q = R (X_r - centre)).
inline cv::Matx33d PlaneHomography(double depth_m, const cv::Vec3d& centre, const cv::Matx33d& R) {
  const cv::Matx33d K = TestK();
  const cv::Vec3d t = -(R * centre);
  const cv::Matx33d plane = R + cv::Matx33d(0, 0, t[0], 0, 0, t[1], 0, 0, t[2]) * (1.0 / depth_m);
  return K * plane * K.inv();
}

// Rotation about the camera x axis: the camera pitched down by pitch_deg (query_from_ref).
inline cv::Matx33d PitchDown(double pitch_deg) {
  const double a = pitch_deg * M_PI / 180.0;
  return {1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)};
}

// A two-depth scene seen from the query: the reference's upper half on the plane z = near_m,
// its lower half on z = far_m (behind), so the relative pose is not a homography.
inline cv::Mat TwoPlaneQuery(const cv::Mat& reference, double near_m, double far_m,
                             const cv::Vec3d& centre, const cv::Matx33d& R, uint64_t seed) {
  cv::Mat top_mask = cv::Mat::zeros(reference.size(), CV_8U);
  top_mask(cv::Rect(0, 0, reference.cols, reference.rows / 2)).setTo(255);
  const cv::Matx33d H_near = PlaneHomography(near_m, centre, R);
  const cv::Matx33d H_far = PlaneHomography(far_m, centre, R);
  cv::Mat near_img, near_mask, far_img;
  cv::warpPerspective(reference, near_img, cv::Mat(H_near), reference.size());
  cv::warpPerspective(top_mask, near_mask, cv::Mat(H_near), reference.size(), cv::INTER_NEAREST);
  cv::warpPerspective(reference, far_img, cv::Mat(H_far), reference.size(), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar(110));
  far_img.copyTo(near_img, 255 - near_mask);
  cv::Mat noise(near_img.size(), CV_16S);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 3);
  cv::Mat out;
  near_img.convertTo(out, CV_16S, 0.85, 15);
  out += noise;
  out.convertTo(out, CV_8U);
  return out;
}

// The query image: the reference warped by H, darker, with sensor noise.
inline cv::Mat QueryImage(const cv::Mat& reference, const cv::Matx33d& H, uint64_t seed) {
  cv::Mat warped;
  cv::warpPerspective(reference, warped, cv::Mat(H), reference.size(), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar(110));
  cv::Mat noise(warped.size(), CV_16S);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 4);
  cv::Mat out;
  warped.convertTo(out, CV_16S, 0.8, 20);
  out += noise;
  out.convertTo(out, CV_8U);
  return out;
}

}  // namespace geoloc::streetview::testing
