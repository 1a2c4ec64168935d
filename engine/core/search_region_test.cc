// PriorSearchBox: the prior's square (sigmas + reach), the whole map without a prior.
#include "engine/core/search_region.h"

#include <gtest/gtest.h>

namespace geoloc::engine {
namespace {

TEST(SearchRegion, BoxAroundThePriorOrTheWholeMap) {
  KeyframeInput input;
  const EnuBox world = PriorSearchBox(input, 3, 100);
  EXPECT_LE(world.min_east_m, -4e7);
  EXPECT_GE(world.max_north_m, 4e7);
  PositionPrior prior;
  prior.position_in_enu = {10, -20, 50};
  prior.horizontal_sigma_m = 5;
  input.position = prior;
  const EnuBox box = PriorSearchBox(input, 3, 100);
  EXPECT_DOUBLE_EQ(box.min_east_m, 10 - 115);
  EXPECT_DOUBLE_EQ(box.max_east_m, 10 + 115);
  EXPECT_DOUBLE_EQ(box.min_north_m, -20 - 115);
  EXPECT_DOUBLE_EQ(box.max_north_m, -20 + 115);
}

}  // namespace
}  // namespace geoloc::engine
