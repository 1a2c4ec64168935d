// Test support: runs a SyntheticFlight through SessionFusion the way the server would
// (AddKeyframe, fixes delivered late, RefreshPose for the answer, Optimize inline or on a
// background thread) and scores the live (causal: the first answer per keyframe, what a drone
// navigates on) and final (after the last Optimize) trajectories against ground truth, with the
// consistency of the live covariances (NEES, 95 % coverage).
#pragma once

#include <string>
#include <vector>

#include "engine/fusion/fusion_options.h"
#include "engine/fusion/session_fusion.h"
#include "tests/testing/synthetic_flight.h"

namespace geoloc::fusion_testing {

struct RunOptions {
  int optimize_every = 10;     // keyframes between Optimize() calls (0: only at the end)
  bool shuffle_fixes = false;  // deliver all fixes in a random order at the end instead
  // Optimize() on a background thread whenever NeedsOptimize(), keyframes fed as fast as
  // possible (the server's fast replay); optimize_every is then unused.
  bool background_optimize = false;
};

struct RunResult {
  std::vector<FusedPose> streaming;  // AddKeyframe's answer per keyframe
  // RefreshPose after the keyframe's step delivered its fixes: the server's KeyframePose.
  std::vector<FusedPose> live;
  std::vector<FusedPose> final;      // PoseOf after the last Optimize
  std::vector<double> add_keyframe_ms;
  std::vector<double> optimize_ms;
  FusionStats stats;
};

RunResult RunFlight(const SyntheticFlight& flight, const FusionOptions& options,
                    const RunOptions& run = {});

struct ErrorStats {
  int count = 0;  // keyframes with a pose (not NOT_INITIALIZED)
  int not_initialized = 0;
  int localized = 0;
  double rmse_m = 0, max_m = 0;
  double vertical_rmse_m = 0;   // up component alone
  double heading_rmse_deg = 0;  // rotation error about ENU up
  double scale_error_median_pct = 0, scale_error_p90_pct = 0;
};

// Consistency of the position covariances over keyframes [first, last) (last < 0: all).
struct ConsistencyStats {
  int count = 0;
  double nees_mean = 0;      // mean of e^T P^-1 e (3 dof: ideal 3)
  double coverage_95 = 0;    // share inside the 95 % ellipsoid (chi2_3 <= 7.815)
  double coverage_95_2d = 0; // share inside the horizontal 95 % ellipse (chi2_2 <= 5.991)
};
ConsistencyStats ComputeConsistency(const SyntheticFlight& flight,
                                    const std::vector<FusedPose>& poses, int first = 0,
                                    int last = -1);

// Errors over keyframes [first, last) (last < 0: all).
ErrorStats ComputeErrors(const SyntheticFlight& flight, const std::vector<FusedPose>& poses,
                         int first = 0, int last = -1);

double PositionError(const SyntheticFlight& flight, const FusedPose& pose, int k);
double HeadingErrorDeg(const SyntheticFlight& flight, const FusedPose& pose, int k);

// Percentile (0..100) of a copy of `values`; 0 for none.
double Percentile(std::vector<double> values, double pct);

// "method rmse max heading scale" row for printing.
std::string FormatRow(const std::string& name, const ErrorStats& stats);

}  // namespace geoloc::fusion_testing
