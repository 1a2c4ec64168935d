// PriorSearchBox / HasReferencesIn (engine/core/search_region.h).
#include "engine/core/search_region.h"

namespace geoloc::engine {

EnuBox PriorSearchBox(const KeyframeInput& input, double sigma_factor, double reach_m) {
  if (!input.position) {
    constexpr double kWorld = 4e7;
    return {-kWorld, -kWorld, kWorld, kWorld};
  }
  const Eigen::Vector3d& c = input.position->position_in_enu;
  const double r = sigma_factor * input.position->horizontal_sigma_m + reach_m;
  return {c.x() - r, c.y() - r, c.x() + r, c.y() + r};
}

absl::StatusOr<bool> HasReferencesIn(ReferenceStore* store, const EnuBox& box,
                                     ReferenceKind kind) {
  absl::StatusOr<std::vector<ReferenceFootprint>> found = store->QueryFootprints(box, kind, 1);
  if (!found.ok()) return found.status();
  return !found->empty();
}

}  // namespace geoloc::engine
