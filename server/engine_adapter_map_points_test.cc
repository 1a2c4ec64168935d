// The keyframe's VO map points and the fused metric scale reach the engines' input (issue 11:
// StreetViewEngine's PnP against the map points needs both).
#include <gtest/gtest.h>

#include "server/engine_adapter.h"

namespace geoloc {
namespace {

TEST(EngineAdapterMapPoints, WireMapPointsBecomeEngineObservations) {
  v1::Keyframe k;
  for (int i = 0; i < 3; ++i) {
    v1::MapPointObservation* m = k.add_map_points();
    m->set_point_id(100 + i);
    m->mutable_point_in_vo()->set_x(1.5 * i);
    m->mutable_point_in_vo()->set_y(-2.0);
    m->mutable_point_in_vo()->set_z(7.25);
    m->set_u_px(10.5f + i);
    m->set_v_px(20.25f);
  }
  const std::vector<engine::MapPointObservation> points = ToMapPointObservations(k);
  ASSERT_EQ(points.size(), 3u);
  EXPECT_EQ(points[2].point_id, 102u);
  EXPECT_EQ(points[2].point_in_vo, Eigen::Vector3d(3.0, -2.0, 7.25));
  EXPECT_EQ(points[2].pixel, Eigen::Vector2d(12.5, 20.25));
  EXPECT_TRUE(ToMapPointObservations(v1::Keyframe()).empty());
}

TEST(EngineAdapterMapPoints, FusedScaleIsTheEnginesVoScale) {
  MapContext map;
  map.frame = LocalFrame(GeodeticPoint{47.0, 8.0, 400.0});
  v1::Keyframe k;
  engine::KeyframeInput input;
  FusedPose fused;  // not initialized: no scale
  fused.metric_scale = 2.0;
  SetKeyframePriors(map, k, fused, std::nullopt, &input);
  EXPECT_FALSE(input.vo_metres_per_unit.has_value());
  fused.state = PoseState::kPredicted;
  fused.position_covariance = Eigen::Matrix3d::Identity();
  SetKeyframePriors(map, k, fused, std::nullopt, &input);
  ASSERT_TRUE(input.vo_metres_per_unit.has_value());
  EXPECT_EQ(*input.vo_metres_per_unit, 2.0);
  fused.metric_scale = 0;  // unknown
  SetKeyframePriors(map, k, fused, std::nullopt, &input);
  EXPECT_FALSE(input.vo_metres_per_unit.has_value());
}

}  // namespace
}  // namespace geoloc
