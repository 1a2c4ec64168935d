// The stored form of a FusionInputsRecord (db/database.h), shared by the SQLite and PostgreSQL
// results logs: one JSON object per keyframe in keyframe_fusion_inputs.inputs (TEXT), e.g.
//   {"v":1,"gnss":{"p":[e,n,u],"h":2,"v":3},"attitude":{"q":[w,x,y,z],"tilt":0.01,"yaw":0},
//    "height":{"up":12.5,"sigma":0.5},"fixes":[{"source":4,"p":[...],"cov":[9 values],
//    "q":[w,x,y,z],"rot_sigma":0.01}],"answer":[lat,lon,h]}
// Why one JSON column rather than columns: the record is nested and optional (0..n fixes, each
// observation optional), written once per keyframe and read whole only on resume; as columns it
// would take two tables and about 45 columns in each backend, and every new kind of fusion input
// a migration. Doubles are written as the shortest decimal that reads back to the same double
// (nlohmann::json), so a resumed fusion gets bit-identical inputs. Internal to db/.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "db/database.h"

namespace geoloc::internal {

// INVALID_ARGUMENT naming the field for seq 0 or a non-finite value.
absl::Status CheckFusionInputs(const FusionInputsRecord& inputs);
// The "inputs" column of `inputs` (session_id and seq are columns of their own).
std::string EncodeFusionInputs(const FusionInputsRecord& inputs);
// Parses an "inputs" column into a record with `session_id` and `seq`; DATA_LOSS when the text
// is not a stored form of this version (or an older one).
absl::StatusOr<FusionInputsRecord> DecodeFusionInputs(const std::string& text, int64_t session_id,
                                                      uint64_t seq);

}  // namespace geoloc::internal
