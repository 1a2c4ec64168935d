// Trajectory metrics: per-keyframe errors, status fractions, true VO scale.
#include "tests/eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "absl/strings/str_format.h"

namespace geoloc::eval {

std::map<int64_t, double> DistanceFlownBySeq(const std::vector<TruthPose>& truth,
                                             const LocalFrame& frame) {
  std::map<int64_t, double> distance;
  double total = 0;
  Eigen::Vector3d previous = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < truth.size(); ++i) {
    const Eigen::Vector3d p = frame.ToEnu(truth[i].position);
    if (i > 0) total += (p - previous).norm();
    previous = p;
    distance[truth[i].seq] = total;
  }
  return distance;
}

std::optional<TrueScaleModel> ComputeTrueScale(const std::vector<TruthPose>& truth,
                                               const std::vector<VoSample>& vo,
                                               const LocalFrame& frame, int window_frames,
                                               std::string* note) {
  std::vector<VoSample> sorted = vo;
  std::sort(sorted.begin(), sorted.end(),
            [](const VoSample& a, const VoSample& b) { return a.t < b.t; });
  // Truth frames with a VO pose at the same time (5 ms tolerance).
  struct Matched {
    int64_t seq;
    Eigen::Vector3d enu;
    Eigen::Vector3d vo;
    int segment;
  };
  std::vector<Matched> matched;
  for (const TruthPose& pose : truth) {
    auto it = std::lower_bound(sorted.begin(), sorted.end(), pose.t,
                               [](const VoSample& s, double t) { return s.t < t; });
    const VoSample* best = nullptr;
    for (auto c : {it, it == sorted.begin() ? it : std::prev(it)}) {
      if (c == sorted.end()) continue;
      if (std::abs(c->t - pose.t) <= 5e-3 &&
          (best == nullptr || std::abs(c->t - pose.t) < std::abs(best->t - pose.t))) {
        best = &*c;
      }
    }
    if (best)
      matched.push_back({pose.seq, frame.ToEnu(pose.position), best->position, best->segment});
  }
  // Consecutive displacement pairs within one segment; hovering pairs carry no scale.
  struct Pair {
    size_t index;
    int segment;
    double gt;
    double vo;
  };
  std::vector<Pair> pairs;
  for (size_t i = 0; i + 1 < matched.size(); ++i) {
    if (matched[i].segment != matched[i + 1].segment) continue;
    const double gt = (matched[i + 1].enu - matched[i].enu).norm();
    const double v = (matched[i + 1].vo - matched[i].vo).norm();
    if (gt < 0.05 || v <= 1e-12) continue;
    pairs.push_back({i, matched[i].segment, gt, v});
  }
  // Reject pairs whose ratio is more than 2x off their segment's median (VO glitches, resets
  // that kept the segment id).
  std::map<int, std::vector<double>> ratios;
  for (const Pair& p : pairs) ratios[p.segment].push_back(p.gt / p.vo);
  std::map<int, double> median;
  for (auto& [segment, r] : ratios) {
    std::sort(r.begin(), r.end());
    median[segment] = PercentileOfSorted(r, 50);
  }
  std::vector<Pair> kept;
  for (const Pair& p : pairs) {
    const double r = p.gt / p.vo;
    if (r > 0.5 * median[p.segment] && r < 2.0 * median[p.segment]) kept.push_back(p);
  }
  if (kept.size() < 2) {
    if (note) {
      *note = absl::StrFormat("vo.csv matched %d ground-truth frames, %d usable displacements",
                              matched.size(), kept.size());
    }
    return std::nullopt;
  }
  TrueScaleModel model;
  double num = 0, den = 0;
  for (const Pair& p : kept) {
    num += p.gt * p.vo;
    den += p.vo * p.vo;
  }
  model.global_scale = num / den;
  model.pairs_used = kept.size();
  for (size_t i = 0; i < matched.size(); ++i) {
    double n = 0, d = 0;
    int count = 0;
    for (const Pair& p : kept) {
      if (p.segment != matched[i].segment) continue;
      if (std::abs(static_cast<double>(p.index) - static_cast<double>(i)) > window_frames) continue;
      n += p.gt * p.vo;
      d += p.vo * p.vo;
      ++count;
    }
    if (count >= 2) model.local_scale_by_seq[matched[i].seq] = n / d;
  }
  return model;
}

namespace {

ErrorGroup SummariseGroup(const std::vector<const PoseErrorRecord*>& records) {
  std::vector<double> h, v_abs, v, heading, scale_abs, scale;
  for (const PoseErrorRecord* r : records) {
    h.push_back(r->horizontal_m);
    v_abs.push_back(std::abs(r->vertical_m));
    v.push_back(r->vertical_m);
    if (r->heading_error_deg) heading.push_back(std::abs(*r->heading_error_deg));
    if (r->scale_error_pct) {
      scale_abs.push_back(std::abs(*r->scale_error_pct));
      scale.push_back(*r->scale_error_pct);
    }
  }
  ErrorGroup g;
  g.horizontal_m = ComputeStats(h);
  g.vertical_abs_m = ComputeStats(v_abs);
  g.vertical_signed_m = ComputeStats(v);
  g.heading_abs_deg = ComputeStats(heading);
  g.scale_abs_pct = ComputeStats(scale_abs);
  g.scale_signed_pct = ComputeStats(scale);
  return g;
}

}  // namespace

TrajectoryMetrics EvaluateTrajectory(const std::string& label, const std::vector<TruthPose>& truth,
                                     const std::vector<EstimatedPose>& estimates,
                                     const LocalFrame& frame, const TrueScaleModel* true_scale) {
  TrajectoryMetrics m;
  m.label = label;
  m.num_rows = estimates.size();
  m.num_truth_frames = truth.size();
  std::unordered_map<int64_t, const TruthPose*> truth_by_seq;
  for (const TruthPose& p : truth) truth_by_seq.emplace(p.seq, &p);
  const std::map<int64_t, double> distance = DistanceFlownBySeq(truth, frame);

  size_t localized = 0, with_position = 0, scale_without_truth = 0;
  for (const EstimatedPose& e : estimates) {
    ++m.status_counts[e.status_name.empty() ? "(empty)" : e.status_name];
    if (e.status == PoseStatus::kLocalized) ++localized;
    if (!e.position) continue;
    ++with_position;
    auto it = truth_by_seq.find(e.seq);
    if (it == truth_by_seq.end()) {
      ++m.num_without_truth;
      continue;
    }
    const TruthPose& t = *it->second;
    PoseErrorRecord r;
    r.seq = e.seq;
    r.status = e.status;
    r.distance_flown_m = distance.at(t.seq);
    r.true_enu = frame.ToEnu(t.position);
    r.estimated_enu = frame.ToEnu(*e.position);
    const Eigen::Vector3d d = r.estimated_enu - r.true_enu;
    r.horizontal_m = d.head<2>().norm();
    r.vertical_m = d.z();
    if (e.enu_from_cam) {
      bool image_up = false;
      const double true_heading = CameraHeadingDeg(t.enu_from_cam, &image_up);
      if (image_up) ++m.heading_image_up_count;
      r.heading_error_deg =
          WrapDegrees(CameraHeadingDegWithAxis(*e.enu_from_cam, image_up) - true_heading);
    }
    if (e.metric_scale && true_scale) {
      auto s = true_scale->local_scale_by_seq.find(e.seq);
      if (s != true_scale->local_scale_by_seq.end()) {
        r.scale_error_pct = 100.0 * (*e.metric_scale / s->second - 1.0);
      } else {
        ++scale_without_truth;
      }
    }
    m.records.push_back(r);
  }
  if (m.num_rows > 0) {
    m.fraction_localized = static_cast<double>(localized) / static_cast<double>(m.num_rows);
    m.fraction_with_position = static_cast<double>(with_position) / static_cast<double>(m.num_rows);
  }
  std::vector<const PoseErrorRecord*> all, loc, pred;
  for (const PoseErrorRecord& r : m.records) {
    all.push_back(&r);
    if (r.status == PoseStatus::kLocalized) loc.push_back(&r);
    if (r.status == PoseStatus::kPredicted) pred.push_back(&r);
  }
  m.all = SummariseGroup(all);
  m.localized = SummariseGroup(loc);
  m.predicted = SummariseGroup(pred);
  if (m.num_without_truth > 0) {
    m.notes.push_back(absl::StrFormat("%d %s rows have no ground-truth seq (not scored)",
                                      m.num_without_truth, label));
  }
  if (m.heading_image_up_count > 0) {
    m.notes.push_back(
        absl::StrFormat("%s: %d near-nadir keyframes: heading scored on the image-up axis", label,
                        m.heading_image_up_count));
  }
  if (scale_without_truth > 0) {
    m.notes.push_back(absl::StrFormat("%s: %d rows with metric_scale lack a local true scale",
                                      label, scale_without_truth));
  }
  return m;
}

ErrorStats LatencyStats(const std::vector<EstimatedPose>& poses) {
  std::vector<double> latency;
  for (const EstimatedPose& p : poses) {
    if (p.latency_ms && *p.latency_ms >= 0) latency.push_back(*p.latency_ms);
  }
  return ComputeStats(latency);
}

namespace {

Json GroupToJson(const ErrorGroup& g, const std::string& why_empty, bool has_scale_data,
                 const std::string& scale_reason) {
  Json j = Json::object();
  j["horizontal_m"] = StatsToJson(g.horizontal_m, "m", why_empty);
  j["vertical_abs_m"] = StatsToJson(g.vertical_abs_m, "m", why_empty);
  j["vertical_bias_m"] = g.vertical_signed_m.count ? Json(g.vertical_signed_m.mean) : Json();
  j["heading_abs_deg"] = StatsToJson(
      g.heading_abs_deg, "deg", g.horizontal_m.count ? "no orientation in results" : why_empty);
  j["scale_abs_pct"] = StatsToJson(g.scale_abs_pct, "%", has_scale_data ? why_empty : scale_reason);
  j["scale_bias_pct"] = g.scale_signed_pct.count ? Json(g.scale_signed_pct.mean) : Json();
  return j;
}

}  // namespace

Json TrajectoryMetricsToJson(const TrajectoryMetrics& m) {
  Json j = Json::object();
  j["rows"] = m.num_rows;
  j["truth_frames"] = m.num_truth_frames;
  j["rows_without_truth"] = m.num_without_truth;
  Json counts = Json::object();
  for (const auto& [name, count] : m.status_counts) {
    Json c = Json::object();
    c["count"] = count;
    c["fraction"] = m.num_rows ? static_cast<double>(count) / m.num_rows : 0.0;
    counts[name] = std::move(c);
  }
  j["status"] = std::move(counts);
  j["fraction_localized"] = m.num_rows ? Json(m.fraction_localized) : Json();
  j["fraction_with_position"] = m.num_rows ? Json(m.fraction_with_position) : Json();
  const bool scale = m.all.scale_abs_pct.count > 0;
  const std::string scale_reason = "no metric_scale in results or no true VO scale";
  j["all"] = GroupToJson(m.all, "no scored keyframes", scale, scale_reason);
  j["LOCALIZED"] = GroupToJson(m.localized, "no LOCALIZED keyframes", scale, scale_reason);
  j["PREDICTED"] = GroupToJson(m.predicted, "no PREDICTED keyframes", scale, scale_reason);
  j["heading_image_up_keyframes"] = m.heading_image_up_count;
  Json notes = Json::array();
  for (const auto& n : m.notes) notes.push_back(n);
  j["notes"] = std::move(notes);
  return j;
}

}  // namespace geoloc::eval
