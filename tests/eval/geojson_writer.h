// eval.geojson: ground truth and estimates as GeoJSON features (RFC 7946, WGS84 lon/lat/h),
// with simplestyle colours so geojson.io and QGIS show truth and estimates apart.
#pragma once

#include <vector>

#include "tests/eval/eval_inputs.h"
#include "tests/eval/json_io.h"
#include "tests/eval/object_metrics.h"
#include "tests/eval/trajectory_metrics.h"

namespace geoloc::eval {

// Feature "kind" properties: truth_trajectory, estimated_trajectory, estimated_pose,
// live_pose, truth_object, estimated_object, truth_marker, estimated_marker.
// `fused`/`live`/`objects` may be null; errors are attached where known.
Json BuildEvalGeoJson(const EvalInputs& inputs, const TrajectoryMetrics* fused,
                      const TrajectoryMetrics* live, const ObjectMetrics* objects);

}  // namespace geoloc::eval
