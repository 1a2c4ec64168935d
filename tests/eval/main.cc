// geoloc-eval: scores a geoloc-client results directory against a simulator flight's ground
// truth. Usage: geoloc-eval --truth FLIGHTDIR --results RESULTSDIR [--out OUTDIR] [--world WDIR]
// Exit codes: 0 success, 1 failure (e.g. a missing input file), 2 usage error.
#include <iostream>
#include <string>
#include <vector>

#include "common/util/cli.h"
#include "tests/eval/evaluator.h"
#include "tests/eval/report.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "geoloc-eval";
  CLI::App app{"Scores a geoloc-client results directory against a geoloc-sim flight's ground "
               "truth; writes metrics.json, report.md, trajectory.png, error_over_distance.png "
               "and eval.geojson.",
               kProgram};
  geoloc::eval::EvalOptions options;
  bool no_plots = false;
  app.add_option("--truth", options.truth_dir,
                 "Simulator flight directory (groundtruth.csv, objects_truth.csv, vo.csv, "
                 "flight.json)")
      ->required();
  app.add_option("--results", options.results_dir,
                 "geoloc-client results directory (poses.csv, poses_live.csv, objects.csv, ...)")
      ->required();
  app.add_option("--out", options.out_dir, "Output directory (default RESULTSDIR/eval)");
  app.add_option("--world", options.world_dir, "World directory (default: flight.json \"world\")");
  app.add_flag("--no-plots", no_plots, "Skip the PNG figures");
  geoloc::cli::AddVersionFlags(app);
  if (std::optional<int> code = geoloc::cli::Parse(
          app, std::vector<std::string>(argv + 1, argv + argc), std::cout, std::cerr)) {
    return *code;
  }
  options.write_plots = !no_plots;
  if (absl::Status valid = options.Validate(); !valid.ok()) {
    return geoloc::cli::UsageError(std::cerr, kProgram, valid.message());
  }
  auto result = geoloc::eval::RunEvaluation(options);
  if (!result.ok()) return geoloc::cli::Fail(std::cerr, kProgram, result.status());
  std::cout << geoloc::eval::BuildSummaryText(*result);
  return 0;
}
