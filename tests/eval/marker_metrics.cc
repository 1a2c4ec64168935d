// Marker metrics (seed 002 Table 4).
#include "tests/eval/marker_metrics.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace geoloc::eval {

MarkerMetrics EvaluateMarkers(const std::vector<TruthMarker>& truth,
                              const std::vector<EstimatedMarker>& estimates,
                              const LocalFrame& frame) {
  MarkerMetrics m;
  m.truth_markers = truth.size();
  std::map<int, Eigen::Vector3d> true_enu, est_enu;
  for (const TruthMarker& t : truth) true_enu[t.marker_id] = frame.ToEnu(t.position);
  for (const EstimatedMarker& e : estimates) {
    if (true_enu.count(e.marker_id) == 0) {
      ++m.unmatched_estimates;
      continue;
    }
    est_enu[e.marker_id] = frame.ToEnu(e.position);
  }
  if (!est_enu.empty()) m.origin_marker_id = est_enu.begin()->first;  // lowest estimated id
  std::vector<double> x, y, z, dist;
  double xy_sq = 0;
  for (const auto& [id, est] : est_enu) {
    MarkerErrorRow row;
    row.marker_id = id;
    row.error_enu = est - true_enu[id];
    if (id != *m.origin_marker_id) {
      const double d_est = (est - est_enu[*m.origin_marker_id]).norm();
      const double d_true = (true_enu[id] - true_enu[*m.origin_marker_id]).norm();
      row.distance_error_m = d_est - d_true;
      dist.push_back(std::abs(*row.distance_error_m));
    }
    x.push_back(std::abs(row.error_enu.x()));
    y.push_back(std::abs(row.error_enu.y()));
    z.push_back(std::abs(row.error_enu.z()));
    xy_sq += row.error_enu.head<2>().squaredNorm();
    m.rows.push_back(row);
  }
  m.x_abs_m = ComputeStats(x);
  m.y_abs_m = ComputeStats(y);
  m.z_abs_m = ComputeStats(z);
  m.distance_abs_m = ComputeStats(dist);
  if (!m.rows.empty()) m.rmse_xy_m = std::sqrt(xy_sq / static_cast<double>(m.rows.size()));
  return m;
}

Json MarkerMetricsToJson(const MarkerMetrics& m) {
  Json j = Json::object();
  j["truth_markers"] = m.truth_markers;
  j["estimated_markers"] = m.rows.size();
  j["unmatched_estimates"] = m.unmatched_estimates;
  j["origin_marker_id"] = m.origin_marker_id ? Json(*m.origin_marker_id) : Json();
  const std::string none = "no estimated marker matches a true marker";
  j["x_abs_m"] = StatsToJson(m.x_abs_m, "m", none);
  j["y_abs_m"] = StatsToJson(m.y_abs_m, "m", none);
  j["z_abs_m"] = StatsToJson(m.z_abs_m, "m", none);
  j["distance_abs_m"] = StatsToJson(m.distance_abs_m, "m", "fewer than two estimated markers");
  j["rmse_xy_m"] = m.rows.empty() ? Json() : Json(m.rmse_xy_m);
  Json rows = Json::array();
  for (const MarkerErrorRow& r : m.rows) {
    Json o = Json::object();
    o["marker_id"] = r.marker_id;
    o["dx_m"] = r.error_enu.x();
    o["dy_m"] = r.error_enu.y();
    o["dz_m"] = r.error_enu.z();
    o["distance_error_m"] = r.distance_error_m ? Json(*r.distance_error_m) : Json();
    rows.push_back(std::move(o));
  }
  j["markers"] = std::move(rows);
  return j;
}

}  // namespace geoloc::eval
