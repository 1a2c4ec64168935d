// Place-recognition scoring as in seed 000: precision and recall over a score threshold and
// the recall at 100 % precision. One query per seq (its best-scoring candidate); recall's
// denominator is the number of queries (seqs) in place_recognition.csv; a row with an
// empty reference is a query that got no answer.
#pragma once

#include <vector>

#include "tests/eval/eval_inputs.h"
#include "tests/eval/json_io.h"

namespace geoloc::eval {

struct PrPoint {
  double threshold = 0;  // accept queries whose best score >= threshold
  double precision = 0;
  double recall = 0;
};

struct PlaceRecognitionMetrics {
  size_t queries = 0, answered = 0, correct = 0;  // answered: non-empty reference
  double precision_all = 0, recall_all = 0;       // accepting every answered query
  double recall_at_full_precision = 0;            // 0 when the top-scoring answer is wrong
  double threshold_at_full_precision = 0;         // lowest threshold keeping precision 1
  double average_precision = 0;                   // area under the PR curve (step, VOC style)
  std::vector<PrPoint> curve;                     // one point per distinct score, descending
};

PlaceRecognitionMetrics EvaluatePlaceRecognition(const std::vector<PlaceRecognitionRow>& rows);

Json PlaceRecognitionMetricsToJson(const PlaceRecognitionMetrics& m);

}  // namespace geoloc::eval
