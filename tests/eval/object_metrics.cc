// Object metrics: matching, errors, per-frame errors, DBSCAN cluster spread.
#include "tests/eval/object_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <unordered_map>

#include "absl/strings/str_format.h"

namespace geoloc::eval {

std::vector<int> Dbscan(const std::vector<Eigen::Vector2d>& points, double eps, int min_samples) {
  const size_t n = points.size();
  std::vector<std::vector<size_t>> neighbours(n);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < n; ++j) {
      if ((points[i] - points[j]).norm() <= eps) neighbours[i].push_back(j);  // includes i
    }
  }
  std::vector<int> label(n, -1);
  std::vector<bool> visited(n, false);
  int cluster = 0;
  for (size_t i = 0; i < n; ++i) {
    if (visited[i] || static_cast<int>(neighbours[i].size()) < min_samples) continue;
    // Expand a new cluster from core point i.
    std::vector<size_t> queue{i};
    visited[i] = true;
    label[i] = cluster;
    for (size_t q = 0; q < queue.size(); ++q) {
      const size_t p = queue[q];
      if (static_cast<int>(neighbours[p].size()) < min_samples) continue;  // border point
      for (size_t nb : neighbours[p]) {
        if (label[nb] == -1) label[nb] = cluster;
        if (!visited[nb]) {
          visited[nb] = true;
          queue.push_back(nb);
        }
      }
    }
    ++cluster;
  }
  return label;
}

namespace {

// Truth position of a track at time t: interpolated along its samples (clamped at the ends).
std::optional<Eigen::Vector3d> TrackPositionAt(
    const std::vector<std::pair<double, Eigen::Vector3d>>& track, double t) {
  if (track.empty()) return std::nullopt;
  if (t <= track.front().first) return track.front().second;
  if (t >= track.back().first) return track.back().second;
  auto it = std::lower_bound(track.begin(), track.end(), t,
                             [](const auto& s, double time) { return s.first < time; });
  const auto& b = *it;
  const auto& a = *std::prev(it);
  const double f = (b.first > a.first) ? (t - a.first) / (b.first - a.first) : 0.0;
  return a.second + f * (b.second - a.second);
}

}  // namespace

ObjectMetrics EvaluateObjects(const std::vector<TruthObject>* truth,
                              const std::vector<TruthTrackSample>* tracks,
                              const std::vector<EstimatedObject>* estimates,
                              const std::vector<ObjectObservation>* observations,
                              const std::vector<TruthPose>& truth_poses, const LocalFrame& frame,
                              const ObjectMetricsOptions& options) {
  ObjectMetrics m;
  std::unordered_map<std::string, size_t> truth_index;
  std::vector<Eigen::Vector3d> truth_enu;
  std::map<std::string, std::vector<std::pair<double, Eigen::Vector3d>>> track_by_id;
  if (tracks) {
    for (const TruthTrackSample& s : *tracks) {
      track_by_id[s.track_id].emplace_back(s.t, frame.ToEnu(s.position));
    }
    for (auto& [id, samples] : track_by_id) {
      std::sort(samples.begin(), samples.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
    }
  }
  if (truth) {
    m.truth_objects = truth->size();
    for (size_t i = 0; i < truth->size(); ++i) {
      truth_index.emplace((*truth)[i].track_id, i);
      truth_enu.push_back(frame.ToEnu((*truth)[i].position));
      if (!(*truth)[i].moving) ++m.truth_static;
    }
  }

  // Objects: match by track id, else the nearest unmatched truth object of the same class.
  if (truth && estimates) {
    std::vector<bool> taken(truth->size(), false);
    for (const EstimatedObject& e : *estimates) {
      if (auto it = truth_index.find(e.track_id); it != truth_index.end()) taken[it->second] = true;
    }
    std::vector<double> static_h, static_v, all_h;
    for (const EstimatedObject& e : *estimates) {
      ObjectErrorRow row;
      row.track_id = e.track_id;
      row.class_name = e.class_name;
      row.sigma_m = e.sigma_m;
      row.observation_count = e.observation_count;
      row.estimated_enu = frame.ToEnu(e.position);
      std::optional<size_t> match;
      if (auto it = truth_index.find(e.track_id); it != truth_index.end()) {
        match = it->second;
        row.matched_by = "track_id";
      } else {
        double best = options.nearest_gate_m;
        for (size_t i = 0; i < truth->size(); ++i) {
          if (taken[i] || (!e.class_name.empty() && !(*truth)[i].class_name.empty() &&
                           e.class_name != (*truth)[i].class_name)) {
            continue;
          }
          const double d = (truth_enu[i] - row.estimated_enu).head<2>().norm();
          if (d <= best) {
            best = d;
            match = i;
          }
        }
        if (match) {
          taken[*match] = true;
          row.matched_by = "nearest";
        }
      }
      if (!match) {
        row.matched_by = "none";
        ++m.unmatched_estimates;
        m.rows.push_back(row);
        continue;
      }
      const TruthObject& t = (*truth)[*match];
      row.truth_track_id = t.track_id;
      row.moving = t.moving;
      row.true_enu = truth_enu[*match];
      if (t.moving) {  // nearest point of the true track (the estimate has no time)
        auto track = track_by_id.find(t.track_id);
        if (track != track_by_id.end()) {
          double best = std::numeric_limits<double>::infinity();
          for (const auto& [time, p] : track->second) {
            const double d = (p - row.estimated_enu).head<2>().norm();
            if (d < best) {
              best = d;
              row.true_enu = p;
            }
          }
        }
      }
      const Eigen::Vector3d d = row.estimated_enu - row.true_enu;
      row.horizontal_m = d.head<2>().norm();
      row.vertical_m = d.z();
      all_h.push_back(row.horizontal_m);
      if (!t.moving) {
        static_h.push_back(row.horizontal_m);
        static_v.push_back(std::abs(row.vertical_m));
      }
      m.rows.push_back(row);
    }
    m.matched_truth = static_cast<size_t>(std::count(taken.begin(), taken.end(), true));
    m.static_horizontal_m = ComputeStats(static_h);
    m.static_vertical_abs_m = ComputeStats(static_v);
    m.all_horizontal_m = ComputeStats(all_h);
    if (m.unmatched_estimates > 0) {
      m.notes.push_back(absl::StrFormat("%d estimated objects match no true object (false tracks)",
                                        m.unmatched_estimates));
    }
  }

  if (observations) {
    // Per-frame error: truth at the frame's time (static position or interpolated track).
    std::unordered_map<int64_t, double> time_by_seq;
    for (const TruthPose& p : truth_poses) time_by_seq.emplace(p.seq, p.t);
    std::vector<double> per_frame;
    std::map<std::string, std::vector<Eigen::Vector2d>> by_track;
    for (const ObjectObservation& o : *observations) {
      const Eigen::Vector3d p = frame.ToEnu(o.position);
      by_track[o.track_id].push_back(p.head<2>());
      if (!truth) continue;
      auto it = truth_index.find(o.track_id);
      if (it == truth_index.end()) continue;
      std::optional<Eigen::Vector3d> true_p = truth_enu[it->second];
      if ((*truth)[it->second].moving) {
        auto track = track_by_id.find(o.track_id);
        auto time = time_by_seq.find(o.seq);
        true_p = (track != track_by_id.end() && time != time_by_seq.end())
                     ? TrackPositionAt(track->second, time->second)
                     : std::nullopt;
      }
      if (true_p) per_frame.push_back((p - *true_p).head<2>().norm());
    }
    m.observation_horizontal_m = ComputeStats(per_frame);
    // Seed 001 precision: tracks seen more than once, largest DBSCAN cluster, mean centre.
    std::vector<double> all_distances;
    for (const auto& [id, points] : by_track) {
      if (points.size() < 2) continue;
      const int min_samples = std::min<int>(options.dbscan_min_samples, points.size());
      const std::vector<int> labels = Dbscan(points, options.dbscan_eps_m, min_samples);
      std::map<int, size_t> sizes;
      for (int l : labels)
        if (l >= 0) ++sizes[l];
      if (sizes.empty()) continue;
      const int largest = std::max_element(sizes.begin(), sizes.end(), [](auto& a, auto& b) {
                            return a.second < b.second;
                          })->first;
      ObjectSpreadRow row;
      row.track_id = id;
      row.observations = points.size();
      for (size_t i = 0; i < points.size(); ++i) {
        if (labels[i] == largest) {
          row.centre_en += points[i];
          ++row.in_cluster;
        }
      }
      row.centre_en /= static_cast<double>(row.in_cluster);
      std::vector<double> distances;
      for (size_t i = 0; i < points.size(); ++i) {
        if (labels[i] == largest) distances.push_back((points[i] - row.centre_en).norm());
      }
      all_distances.insert(all_distances.end(), distances.begin(), distances.end());
      row.distance_m = ComputeStats(distances);
      m.spread.push_back(row);
    }
    m.spread_all_m = ComputeStats(all_distances);
  }
  return m;
}

Json ObjectMetricsToJson(const ObjectMetrics& m, bool have_truth, bool have_estimates,
                         bool have_observations) {
  Json j = Json::object();
  const std::string missing = !have_estimates ? "no objects.csv in results"
                              : !have_truth   ? "no objects_truth.csv in the flight"
                                              : "no matched static objects";
  j["truth_objects"] = m.truth_objects;
  j["matched_truth_objects"] = m.matched_truth;
  j["unmatched_estimates"] = m.unmatched_estimates;
  j["static_horizontal_m"] = StatsToJson(m.static_horizontal_m, "m", missing);
  j["static_vertical_abs_m"] = StatsToJson(m.static_vertical_abs_m, "m", missing);
  j["all_horizontal_m"] = StatsToJson(m.all_horizontal_m, "m", missing);
  Json rows = Json::array();
  for (const ObjectErrorRow& r : m.rows) {
    Json o = Json::object();
    o["track_id"] = r.track_id;
    o["class_name"] = r.class_name;
    o["matched_by"] = r.matched_by;
    o["truth_track_id"] = r.truth_track_id;
    o["moving"] = r.moving;
    o["horizontal_m"] = r.matched_by == "none" ? Json() : Json(r.horizontal_m);
    o["vertical_m"] = r.matched_by == "none" ? Json() : Json(r.vertical_m);
    o["sigma_m"] = r.sigma_m ? Json(*r.sigma_m) : Json();
    o["observation_count"] = r.observation_count ? Json(*r.observation_count) : Json();
    rows.push_back(std::move(o));
  }
  j["objects"] = std::move(rows);
  const std::string no_obs = have_observations ? "no observation of a true object"
                                               : "no object_observations.csv in results";
  j["per_frame_horizontal_m"] = StatsToJson(m.observation_horizontal_m, "m", no_obs);
  Json spread = Json::object();
  spread["method"] =
      "seed 001: DBSCAN eps 4.48 m, largest cluster, distance to its mean "
      "(no PCA rescaling)";
  spread["all_m"] =
      StatsToJson(m.spread_all_m, "m", have_observations ? "no track seen twice" : no_obs);
  Json tracks = Json::array();
  for (const ObjectSpreadRow& r : m.spread) {
    Json t = Json::object();
    t["track_id"] = r.track_id;
    t["observations"] = r.observations;
    t["in_cluster"] = r.in_cluster;
    t["mean_m"] = r.distance_m.mean;
    t["std_m"] = r.distance_m.std;
    tracks.push_back(std::move(t));
  }
  spread["tracks"] = std::move(tracks);
  j["spread"] = std::move(spread);
  Json notes = Json::array();
  for (const auto& n : m.notes) notes.push_back(n);
  j["notes"] = std::move(notes);
  return j;
}

}  // namespace geoloc::eval
