// geoloc-eval: scores a geoloc-client results directory against a simulator flight's ground
// truth. Usage: geoloc-eval --truth FLIGHTDIR --results RESULTSDIR [--out OUTDIR] [--world WDIR]
#include <cstdio>
#include <iostream>
#include <string>

#include "tests/eval/evaluator.h"
#include "tests/eval/report.h"

namespace {

constexpr char kUsage[] =
    "usage: geoloc-eval --truth FLIGHTDIR --results RESULTSDIR [--out OUTDIR] [--world WDIR] "
    "[--no-plots]\n"
    "  --truth    simulator flight directory (groundtruth.csv, objects_truth.csv, vo.csv, "
    "flight.json)\n"
    "  --results  geoloc-client results directory (poses.csv, poses_live.csv, objects.csv, ...)\n"
    "  --out      output directory (default RESULTSDIR/eval)\n"
    "  --world    world directory (default: flight.json \"world\")\n"
    "  --no-plots skip the PNG figures\n"
    "writes metrics.json, report.md, trajectory.png, error_over_distance.png, eval.geojson\n";

}  // namespace

int main(int argc, char** argv) {
  geoloc::eval::EvalOptions options;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    std::string value;
    const size_t eq = arg.find('=');
    if (arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    }
    auto take = [&](std::string& into) {
      if (eq != std::string::npos) {
        into = value;
        return true;
      }
      if (i + 1 >= argc) return false;
      into = argv[++i];
      return true;
    };
    bool ok = true;
    if (arg == "--help" || arg == "-h") {
      std::cout << kUsage;
      return 0;
    } else if (arg == "--truth") {
      ok = take(options.truth_dir);
    } else if (arg == "--results") {
      ok = take(options.results_dir);
    } else if (arg == "--out") {
      ok = take(options.out_dir);
    } else if (arg == "--world") {
      ok = take(options.world_dir);
    } else if (arg == "--no-plots") {
      options.write_plots = false;
    } else {
      std::cerr << "geoloc-eval: unknown argument '" << arg << "'\n" << kUsage;
      return 2;
    }
    if (!ok) {
      std::cerr << "geoloc-eval: " << arg << " needs a value\n" << kUsage;
      return 2;
    }
  }
  if (auto valid = options.Validate(); !valid.ok()) {
    std::cerr << "geoloc-eval: " << valid.message() << "\n" << kUsage;
    return 2;
  }
  auto result = geoloc::eval::RunEvaluation(options);
  if (!result.ok()) {
    std::cerr << "geoloc-eval: " << result.status().message() << "\n";
    return 1;
  }
  std::cout << geoloc::eval::BuildSummaryText(*result);
  return 0;
}
