// GeoJSON feature collection of truth and estimates.
#include "tests/eval/geojson_writer.h"

#include <map>

namespace geoloc::eval {
namespace {

Json Coordinates(const GeodeticPoint& p) {
  Json c = Json::array();
  c.push_back(p.longitude_deg);
  c.push_back(p.latitude_deg);
  c.push_back(p.height_m);
  return c;
}

Json Feature(const std::string& type, Json coordinates, Json properties) {
  Json geometry = Json::object();
  geometry["type"] = type;
  geometry["coordinates"] = std::move(coordinates);
  Json f = Json::object();
  f["type"] = "Feature";
  f["geometry"] = std::move(geometry);
  f["properties"] = std::move(properties);
  return f;
}

Json Properties(const std::string& kind, const std::string& colour) {
  Json p = Json::object();
  p["kind"] = kind;
  p["marker-color"] = colour;
  p["stroke"] = colour;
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
    props["seq"] = p.seq;
    props["status"] = p.status_name;
    props["fix_source"] = p.fix_source;
    props["marker-size"] = "small";
    if (auto it = records.find(p.seq); it != records.end()) {
      props["horizontal_error_m"] = it->second->horizontal_m;
      props["vertical_error_m"] = it->second->vertical_m;
    }
    features.push_back(Feature("Point", Coordinates(*p.position), std::move(props)));
  }
}

}  // namespace

Json BuildEvalGeoJson(const EvalInputs& inputs, const TrajectoryMetrics* fused,
                      const TrajectoryMetrics* live, const ObjectMetrics* objects) {
  Json features = Json::array();
  Json truth_line = Json::array();
  for (const TruthPose& p : inputs.truth_poses) truth_line.push_back(Coordinates(p.position));
  if (truth_line.size() >= 2) {
    Json props = Properties("truth_trajectory", "#28c828");
    props["stroke-width"] = 3;
    features.push_back(Feature("LineString", std::move(truth_line), std::move(props)));
  }
  if (inputs.fused_poses) {
    Json line = Json::array();
    for (const EstimatedPose& p : *inputs.fused_poses) {
      if (p.position) line.push_back(Coordinates(*p.position));
    }
    if (line.size() >= 2) {
      Json props = Properties("estimated_trajectory", "#1f6fe6");
      props["stroke-width"] = 2;
      features.push_back(Feature("LineString", std::move(line), std::move(props)));
    }
    AddPoses(*inputs.fused_poses, fused, "estimated_pose", features);
  }
  if (inputs.live_poses) AddPoses(*inputs.live_poses, live, "live_pose", features);
  if (inputs.truth_objects) {
    for (const TruthObject& o : *inputs.truth_objects) {
      Json props = Properties("truth_object", "#ffe600");
      props["track_id"] = o.track_id;
      props["class_name"] = o.class_name;
      props["moving"] = o.moving;
      features.push_back(Feature("Point", Coordinates(o.position), std::move(props)));
    }
  }
  if (inputs.objects) {
    std::map<std::string, const ObjectErrorRow*> rows;
    if (objects)
      for (const auto& r : objects->rows) rows[r.track_id] = &r;
    for (const EstimatedObject& o : *inputs.objects) {
      Json props = Properties("estimated_object", "#e62828");
      props["track_id"] = o.track_id;
      props["class_name"] = o.class_name;
      if (o.sigma_m) props["sigma_m"] = *o.sigma_m;
      if (auto it = rows.find(o.track_id); it != rows.end() && it->second->matched_by != "none") {
        props["horizontal_error_m"] = it->second->horizontal_m;
        props["truth_track_id"] = it->second->truth_track_id;
      }
      features.push_back(Feature("Point", Coordinates(o.position), std::move(props)));
    }
  }
  if (inputs.truth_markers) {
    for (const TruthMarker& m : *inputs.truth_markers) {
      Json props = Properties("truth_marker", "#ffffff");
      props["marker_id"] = m.marker_id;
      props["dictionary"] = m.dictionary;
      features.push_back(Feature("Point", Coordinates(m.position), std::move(props)));
    }
  }
  if (inputs.markers) {
    for (const EstimatedMarker& m : *inputs.markers) {
      Json props = Properties("estimated_marker", "#e600e6");
      props["marker_id"] = m.marker_id;
      features.push_back(Feature("Point", Coordinates(m.position), std::move(props)));
    }
  }
  Json collection = Json::object();
  collection["type"] = "FeatureCollection";
  collection["features"] = std::move(features);
  return collection;
}

}  // namespace geoloc::eval
