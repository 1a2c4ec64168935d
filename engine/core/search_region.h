// Where a prior-driven engine looks for its map data: a square around the keyframe's position
// prior (sigma_factor sigmas plus the engine's reach), or the whole map without a prior (the
// global search of engines that can afford one), and the one R*Tree lookup behind HasDataNear.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/map/reference_store.h"
#include "engine/core/keyframe_input.h"

namespace geoloc::engine {

// East/north box of half-side sigma_factor * horizontal_sigma + reach_m around the position
// prior; every footprint of a map (+-40,000 km) when the input has no position prior.
EnuBox PriorSearchBox(const KeyframeInput& input, double sigma_factor, double reach_m);

// Whether `store` holds at least one reference of `kind` whose footprint meets `box`.
absl::StatusOr<bool> HasReferencesIn(ReferenceStore* store, const EnuBox& box, ReferenceKind kind);

// The references of `kind` an engine tries for `input`: those in PriorSearchBox (at most
// `limit`, nearest first). Empty, with *why_none set ("needs a position prior (global search
// off)" or "no <what> near the prior"), when the input has no position prior and
// global_search is off, or when nothing is there. Store errors pass through.
absl::StatusOr<std::vector<ReferenceFootprint>> CandidateReferences(
    ReferenceStore* store, const KeyframeInput& input, ReferenceKind kind, double sigma_factor,
    double reach_m, bool global_search, int limit, const char* what, std::string* why_none);

}  // namespace geoloc::engine
