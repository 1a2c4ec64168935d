// Text outputs of an evaluation: metrics.json (machine-readable, every metric with its
// count, "n/a (reason)" notes where data is missing), report.md (Markdown tables, seed 002
// Table 4 layout for markers) and the short stdout summary the demo prints.
#pragma once

#include <string>

#include "tests/eval/evaluator.h"
#include "tests/eval/json_io.h"

namespace geoloc::eval {

Json BuildMetricsJson(const EvalResult& result);
std::string BuildReportMarkdown(const EvalResult& result);
std::string BuildSummaryText(const EvalResult& result);

}  // namespace geoloc::eval
