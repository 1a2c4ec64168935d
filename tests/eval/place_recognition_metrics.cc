// Precision/recall sweep and recall at 100 % precision.
#include "tests/eval/place_recognition_metrics.h"

#include <algorithm>
#include <map>

namespace geoloc::eval {

PlaceRecognitionMetrics EvaluatePlaceRecognition(const std::vector<PlaceRecognitionRow>& rows) {
  PlaceRecognitionMetrics m;
  std::map<int64_t, PlaceRecognitionRow> best;  // per query seq
  for (const PlaceRecognitionRow& r : rows) {
    auto it = best.find(r.seq);
    if (it == best.end() || r.score > it->second.score) best[r.seq] = r;
  }
  // A query whose reference is empty got no answer: it counts in recall's denominator only.
  std::vector<PlaceRecognitionRow> queries;
  for (const auto& [seq, r] : best) {
    if (!r.reference.empty()) queries.push_back(r);
  }
  std::stable_sort(queries.begin(), queries.end(),
                   [](const auto& a, const auto& b) { return a.score > b.score; });
  m.queries = best.size();
  m.answered = queries.size();
  if (queries.empty()) return m;
  const double n = static_cast<double>(m.queries);
  size_t tp = 0;
  bool full_precision = true;
  double previous_recall = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    if (queries[i].correct) ++tp;
    // Ties: only evaluate after the last query sharing this score.
    if (i + 1 < queries.size() && queries[i + 1].score == queries[i].score) continue;
    PrPoint p{queries[i].score, static_cast<double>(tp) / static_cast<double>(i + 1),
              static_cast<double>(tp) / n};
    m.average_precision += (p.recall - previous_recall) * p.precision;
    previous_recall = p.recall;
    if (full_precision && p.precision == 1.0) {
      m.recall_at_full_precision = p.recall;
      m.threshold_at_full_precision = p.threshold;
    } else {
      full_precision = false;
    }
    m.curve.push_back(p);
  }
  m.correct = tp;
  m.precision_all = static_cast<double>(tp) / static_cast<double>(m.answered);
  m.recall_all = static_cast<double>(tp) / n;
  return m;
}

Json PlaceRecognitionMetricsToJson(const PlaceRecognitionMetrics& m) {
  Json j = Json::object();
  j["queries"] = m.queries;
  j["answered"] = m.answered;
  j["correct"] = m.correct;
  j["precision_all"] = m.precision_all;
  j["recall_all"] = m.recall_all;
  j["recall_at_100_precision"] = m.recall_at_full_precision;
  j["threshold_at_100_precision"] =
      m.recall_at_full_precision > 0 ? Json(m.threshold_at_full_precision) : Json();
  j["average_precision"] = m.average_precision;
  Json curve = Json::array();
  for (const PrPoint& p : m.curve) {
    Json c = Json::array();
    c.push_back(p.threshold);
    c.push_back(p.precision);
    c.push_back(p.recall);
    curve.push_back(std::move(c));
  }
  j["curve_threshold_precision_recall"] = std::move(curve);
  return j;
}

}  // namespace geoloc::eval
