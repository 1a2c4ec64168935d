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

absl::StatusOr<std::vector<ReferenceFootprint>> CandidateReferences(
    ReferenceStore* store, const KeyframeInput& input, ReferenceKind kind, double sigma_factor,
    double reach_m, bool global_search, int limit, const char* what, std::string* why_none) {
  if (!input.position && !global_search) {
    *why_none = "needs a position prior (global search off)";
    return std::vector<ReferenceFootprint>();
  }
  absl::StatusOr<std::vector<ReferenceFootprint>> found =
      store->QueryFootprints(PriorSearchBox(input, sigma_factor, reach_m), kind, limit);
  if (found.ok() && found->empty()) *why_none = std::string("no ") + what + " near the prior";
  return found;
}

}  // namespace geoloc::engine
