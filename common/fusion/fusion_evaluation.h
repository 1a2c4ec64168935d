// Test support: runs a SyntheticFlight through SessionFusion the way the server would
// (AddKeyframe, fixes delivered late, Optimize every few keyframes) and scores the streaming
// (causal) and final (after the last Optimize) trajectories against ground truth.
#pragma once

#include <string>
#include <vector>

#include "common/fusion/fusion_options.h"
#include "common/fusion/session_fusion.h"
#include "common/fusion/synthetic_flight.h"

namespace geoloc::fusion_testing {

struct RunOptions {
  int optimize_every = 10;     // keyframes between Optimize() calls (0: only at the end)
  bool shuffle_fixes = false;  // deliver all fixes in a random order at the end instead
};

struct RunResult {
  std::vector<FusedPose> streaming;  // AddKeyframe's answer per keyframe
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
  double heading_rmse_deg = 0;  // rotation error about ENU up
  double scale_error_median_pct = 0, scale_error_p90_pct = 0;
};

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
