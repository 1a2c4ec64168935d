// Virtual views: view sets, warps, and keypoints mapped back to the original image.
#include "engine/localization/streetview/virtual_views.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "engine/localization/streetview/streetview_scene_test_util.h"

namespace geoloc::streetview {
namespace {

TEST(VirtualViews, DefaultIsThePapersThreeViews) {
  VirtualViewOptions o;
  ASSERT_TRUE(o.Validate().ok());
  const std::vector<VirtualView> v = o.Views();
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0].tilt_deg, 0);
  EXPECT_EQ(v[1].tilt_deg, 40);
  EXPECT_EQ(v[2].tilt_deg, -40);
  // The affine camera cannot tell +40 from -40.
  o.projection = ViewProjection::kAffine;
  EXPECT_EQ(o.Views().size(), 2u);
  o.longitudes_deg = {0, 90, 180};
  EXPECT_EQ(o.Views().size(), 3u);  // 0, (40, 0), (40, 90); 180 compresses the axis of 0
  o.projection = ViewProjection::kPerspective;
  EXPECT_EQ(o.Views().size(), 7u);
}

TEST(VirtualViews, RejectsBadOptions) {
  VirtualViewOptions o;
  o.tilts_deg = {0, 85};
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = VirtualViewOptions();
  o.features.affine_tilts = 2;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = VirtualViewOptions();
  o.tilts_deg.clear();
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  // A 70 deg turn of a 120 deg wide camera sends part of the image past the horizon.
  const cv::Matx33d wide(185, 0, 319.5, 0, 185, 239.5, 0, 0, 1);
  auto warp = ComputeViewWarp({70, 0}, cv::Size(640, 480), wide, ViewProjection::kPerspective,
                              1.5);
  EXPECT_EQ(warp.status().code(), absl::StatusCode::kInvalidArgument);
  auto no_focal = ComputeViewWarp({40, 0}, cv::Size(640, 480), cv::Matx33d::zeros(),
                                  ViewProjection::kPerspective, 1.5);
  EXPECT_EQ(no_focal.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(VirtualViews, PerspectiveWarpIsTheRotationHomographyUpToSimilarity) {
  const cv::Matx33d K = testing::TestK();
  auto warp = ComputeViewWarp({40, 0}, cv::Size(640, 480), K, ViewProjection::kPerspective, 1.5);
  ASSERT_TRUE(warp.ok()) << warp.status();
  EXPECT_LE(warp->size.area(), 1.5 * 640 * 480 + 2 * (640 + 480) + 1);
  // Straight lines stay straight and the warp preserves cross ratios: compare with K R K^-1 on
  // four collinear-free points through the normalised difference of the two maps.
  cv::Vec3d rvec(40 * M_PI / 180, 0, 0);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  const cv::Matx33d H = K * R * K.inv();
  const std::vector<cv::Point2d> pts = {{10, 10}, {600, 30}, {320, 240}, {50, 450}, {630, 470}};
  std::vector<cv::Point2d> a, b;
  for (const auto& p : pts) {
    cv::Vec3d x = warp->view_from_image * cv::Vec3d(p.x, p.y, 1);
    cv::Vec3d y = H * cv::Vec3d(p.x, p.y, 1);
    a.emplace_back(x[0] / x[2], x[1] / x[2]);
    b.emplace_back(y[0] / y[2], y[1] / y[2]);
    EXPECT_GE(a.back().x, -1);
    EXPECT_GE(a.back().y, -1);
    EXPECT_LE(a.back().x, warp->size.width + 1);
    EXPECT_LE(a.back().y, warp->size.height + 1);
  }
  // a = s * b + offset for one s and offset.
  const double s = cv::norm(a[1] - a[0]) / cv::norm(b[1] - b[0]);
  for (size_t i = 0; i < a.size(); ++i) {
    const cv::Point2d predicted = (b[i] - b[0]) * s + a[0];
    EXPECT_NEAR(predicted.x, a[i].x, 1e-6);
    EXPECT_NEAR(predicted.y, a[i].y, 1e-6);
  }
}

// Features found in a tilted view, mapped back, sit where the same features of the original
// view are (matched by descriptor): the back-projection is right.
TEST(VirtualViews, KeypointsMapBackToTheOriginalImage) {
  for (ViewProjection projection : {ViewProjection::kPerspective, ViewProjection::kAffine}) {
    VirtualViewOptions o;
    o.projection = projection;
    o.tilts_deg = {0, 30};
    auto f = ExtractViewFeatures(testing::Facade(3), testing::TestK(), o);
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_EQ(f->views.size(), 2u);
    ASSERT_EQ(f->keypoints.size(), f->view.size());
    ASSERT_EQ(static_cast<size_t>(f->descriptors.rows), f->keypoints.size());
    std::vector<int> v0, v1;
    for (size_t i = 0; i < f->view.size(); ++i) (f->view[i] == 0 ? v0 : v1).push_back(i);
    ASSERT_GT(v0.size(), 300u);
    ASSERT_GT(v1.size(), 300u);
    std::vector<double> errors;
    for (int i : v1) {
      double best = 1e300, second = 1e300;
      int arg = -1;
      for (int j : v0) {
        const double d = cv::norm(f->descriptors.row(i), f->descriptors.row(j), cv::NORM_L2);
        if (d < best) {
          second = best;
          best = d;
          arg = j;
        } else if (d < second) {
          second = d;
        }
      }
      if (best < 0.6 * second) {
        errors.push_back(cv::norm(f->keypoints[i].pt - f->keypoints[arg].pt));
      }
    }
    ASSERT_GT(errors.size(), 50u);
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    EXPECT_LT(errors[errors.size() / 2], 1.5) << "projection " << static_cast<int>(projection);
  }
}

}  // namespace
}  // namespace geoloc::streetview

namespace geoloc::streetview {
namespace {

// Camera axes OpenCV in ENU: looking north, pitched down by pitch_deg.
cv::Matx33d LookingNorth(double pitch_deg) {
  const double a = pitch_deg * M_PI / 180.0;
  const cv::Vec3d x(1, 0, 0), z(0, std::cos(a), -std::sin(a));
  const cv::Vec3d y = z.cross(x);
  return {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
}

double AxisElevationDeg(const VirtualView& v, const cv::Matx33d& enu_from_cam) {
  const cv::Vec3d axis = enu_from_cam * (ViewFromCamera(v).t() * cv::Vec3d(0, 0, 1));
  return std::atan2(axis[2], std::hypot(axis[0], axis[1])) * 180 / M_PI;
}

// Where the original principal point lands in the view image, as a fraction of its height
// (through the warp only): a camera turned up by 40 deg sees the original's +-24.8 deg rows at
// -15.2 .. -64.8 deg, its principal point (-40 deg) at 0.31 of the height from the top; one
// turned down by 40 deg puts it at 0.69.
double PrincipalPointRow(const VirtualView& v) {
  const cv::Matx33d K = testing::TestK();
  auto warp = ComputeViewWarp(v, cv::Size(640, 480), K, ViewProjection::kPerspective, 100);
  EXPECT_TRUE(warp.ok());
  const cv::Vec3d p = warp->view_from_image * cv::Vec3d(K(0, 2), K(1, 2), 1);
  return p[1] / p[2] / warp->size.height;
}

TEST(VirtualViews, AttitudeKeepsTheViewsTurnedTowardsTheHorizon) {
  const VirtualViewOptions o;
  const std::vector<VirtualView> all = o.Views();  // 0, +40, -40
  // Pitched 45 deg down: tilt 0 and the one view that looks 5 deg from the horizon.
  const cv::Matx33d down = LookingNorth(45);
  const std::vector<VirtualView> kept = ViewsForAttitude(all, down, o.projection, 5);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].tilt_deg, 0);
  EXPECT_NEAR(AxisElevationDeg(kept[1], down), -5, 1e-6);
  EXPECT_NEAR(PrincipalPointRow(kept[1]), 0.31, 0.02);  // the warp of a camera turned up
  for (const VirtualView& v : all) {
    if (v.tilt_deg != 0 && v.tilt_deg != kept[1].tilt_deg) {
      EXPECT_NEAR(AxisElevationDeg(v, down), -85, 1e-6);  // the dropped one: steeper
      EXPECT_NEAR(PrincipalPointRow(v), 0.69, 0.02);
    }
  }
  // Level: neither tilt helps. 30 deg down: the +-40 views reach 10 and 70 deg; the 10 deg
  // one is 20 deg nearer the horizon, kept; with a 25 deg margin it is not.
  EXPECT_EQ(ViewsForAttitude(all, LookingNorth(0), o.projection, 5).size(), 1u);
  EXPECT_EQ(ViewsForAttitude(all, LookingNorth(30), o.projection, 5).size(), 2u);
  EXPECT_EQ(ViewsForAttitude(all, LookingNorth(30), o.projection, 25).size(), 1u);
  // The affine camera has no rotation: every view kept.
  EXPECT_EQ(ViewsForAttitude(all, down, ViewProjection::kAffine, 5).size(), all.size());
}

// Shared tilt-0 features replace the extraction of that view (and must be SIFT).
TEST(VirtualViews, SharedZeroViewFeaturesAreUsed) {
  const cv::Mat grey = testing::Facade(3);
  VirtualViewOptions o;
  o.max_features_per_view = 400;
  FeatureOptions fo = o.features;
  fo.max_features = 400;
  auto zero = ExtractFeatures(grey, fo);
  ASSERT_TRUE(zero.ok());
  auto full = ExtractViewFeatures(grey, testing::TestK(), o);
  auto shared = ExtractViewFeatures(grey, testing::TestK(), o, o.Views(), &*zero);
  ASSERT_TRUE(full.ok() && shared.ok());
  ASSERT_EQ(full->keypoints.size(), shared->keypoints.size());
  EXPECT_EQ(cv::norm(full->descriptors, shared->descriptors, cv::NORM_L1), 0);
  Features orb = *zero;
  orb.detector = FeatureDetector::kOrb;
  EXPECT_EQ(ExtractViewFeatures(grey, testing::TestK(), o, o.Views(), &orb).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ExtractViewFeatures(grey, testing::TestK(), o, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace geoloc::streetview
