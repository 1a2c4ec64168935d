// GeoJSON feature collection of truth and estimates.
#include "tests/eval/geojson_writer.h"

#include <map>

namespace geoloc::eval {
namespace {

Json Coordinates(const GeodeticPoint& p) {
  Json c = Json::Array();
  c.Push(p.longitude_deg);
  c.Push(p.latitude_deg);
  c.Push(p.height_m);
  return c;
}

Json Feature(const std::string& type, Json coordinates, Json properties) {
  Json geometry = Json::Object();
  geometry.Set("type", type);
  geometry.Set("coordinates", std::move(coordinates));
  Json f = Json::Object();
  f.Set("type", "Feature");
  f.Set("geometry", std::move(geometry));
  f.Set("properties", std::move(properties));
  return f;
}

Json Properties(const std::string& kind, const std::string& colour) {
  Json p = Json::Object();
  p.Set("kind", kind);
  p.Set("marker-color", colour);
  p.Set("stroke", colour);
  return p;
}

std::map<int64_t, const PoseErrorRecord*> RecordsBySeq(const TrajectoryMetrics* m) {
  std::map<int64_t, const PoseErrorRecord*> out;
  if (m)
    for (const auto& r : m->records) out[r.seq] = &r;
  return out;
}

void AddPoses(const std::vector<EstimatedPose>& poses, const TrajectoryMetrics* metrics,
              const std::string& kind, Json& features) {
  const auto records = RecordsBySeq(metrics);
  for (const EstimatedPose& p : poses) {
    if (!p.position) continue;
    Json props = Properties(kind, p.status == PoseStatus::kLocalized   ? "#1f6fe6"
                                  : p.status == PoseStatus::kPredicted ? "#ff8c00"
                                                                       : "#969696");
    props.Set("seq", p.seq);
    props.Set("status", p.status_name);
    props.Set("fix_source", p.fix_source);
    props.Set("marker-size", "small");
    if (auto it = records.find(p.seq); it != records.end()) {
      props.Set("horizontal_error_m", it->second->horizontal_m);
      props.Set("vertical_error_m", it->second->vertical_m);
    }
    features.Push(Feature("Point", Coordinates(*p.position), std::move(props)));
  }
}

}  // namespace

Json BuildEvalGeoJson(const EvalInputs& inputs, const TrajectoryMetrics* fused,
                      const TrajectoryMetrics* live, const ObjectMetrics* objects) {
  Json features = Json::Array();
  Json truth_line = Json::Array();
  for (const TruthPose& p : inputs.truth_poses) truth_line.Push(Coordinates(p.position));
  if (truth_line.size() >= 2) {
    Json props = Properties("truth_trajectory", "#28c828");
    props.Set("stroke-width", 3);
    features.Push(Feature("LineString", std::move(truth_line), std::move(props)));
  }
  if (inputs.fused_poses) {
    Json line = Json::Array();
    for (const EstimatedPose& p : *inputs.fused_poses) {
      if (p.position) line.Push(Coordinates(*p.position));
    }
    if (line.size() >= 2) {
      Json props = Properties("estimated_trajectory", "#1f6fe6");
      props.Set("stroke-width", 2);
      features.Push(Feature("LineString", std::move(line), std::move(props)));
    }
    AddPoses(*inputs.fused_poses, fused, "estimated_pose", features);
  }
  if (inputs.live_poses) AddPoses(*inputs.live_poses, live, "live_pose", features);
  if (inputs.truth_objects) {
    for (const TruthObject& o : *inputs.truth_objects) {
      Json props = Properties("truth_object", "#ffe600");
      props.Set("track_id", o.track_id);
      props.Set("class_name", o.class_name);
      props.Set("moving", o.moving);
      features.Push(Feature("Point", Coordinates(o.position), std::move(props)));
    }
  }
  if (inputs.objects) {
    std::map<std::string, const ObjectErrorRow*> rows;
    if (objects)
      for (const auto& r : objects->rows) rows[r.track_id] = &r;
    for (const EstimatedObject& o : *inputs.objects) {
      Json props = Properties("estimated_object", "#e62828");
      props.Set("track_id", o.track_id);
      props.Set("class_name", o.class_name);
      if (o.sigma_m) props.Set("sigma_m", *o.sigma_m);
      if (auto it = rows.find(o.track_id); it != rows.end() && it->second->matched_by != "none") {
        props.Set("horizontal_error_m", it->second->horizontal_m);
        props.Set("truth_track_id", it->second->truth_track_id);
      }
      features.Push(Feature("Point", Coordinates(o.position), std::move(props)));
    }
  }
  if (inputs.truth_markers) {
    for (const TruthMarker& m : *inputs.truth_markers) {
      Json props = Properties("truth_marker", "#ffffff");
      props.Set("marker_id", m.marker_id);
      props.Set("dictionary", m.dictionary);
      features.Push(Feature("Point", Coordinates(m.position), std::move(props)));
    }
  }
  if (inputs.markers) {
    for (const EstimatedMarker& m : *inputs.markers) {
      Json props = Properties("estimated_marker", "#e600e6");
      props.Set("marker_id", m.marker_id);
      features.Push(Feature("Point", Coordinates(m.position), std::move(props)));
    }
  }
  Json collection = Json::Object();
  collection.Set("type", "FeatureCollection");
  collection.Set("features", std::move(features));
  return collection;
}

}  // namespace geoloc::eval
