// Seed 000 section 4.2 ("absolute scale estimation mechanism"), implemented as written:
// pairs (d_s, d_g) of distances between two fixes in VO units and in metres, the maximum-
// likelihood scale lambda* of equation (3) (d_s ~ lambda d_g) recomputed per new pair, and the
// scale-chosen / scale-reset rule over windows of three consecutive estimates with r_in, r_out.
#pragma once

#include <vector>

#include "engine/fusion/fusion_options.h"

namespace geoloc {

// Equation (3): lambda* = (h_ss - h_gg + sqrt((h_ss - h_gg)^2 + 4 h_sg^2)) /
// (2 sigma_s^-1 sigma_g h_sg), with h_ss = sigma_g^2 sum d_s^2, h_gg = sigma_s^2 sum d_g^2,
// h_sg = sigma_s sigma_g sum d_s d_g. Returns 0 when sum d_s d_g <= 0 (no estimate).
double MaximumLikelihoodScale(double sum_ss, double sum_gg, double sum_sg, double sigma_s,
                              double sigma_g);

// Equation (2): the negative log-likelihood (up to a constant) of scale `lambda` and true
// distances `mu` (one per pair) for pairs (d_s[i], d_g[i]).
double PaperNegativeLogLikelihood(const std::vector<double>& d_s, const std::vector<double>& d_g,
                                  const std::vector<double>& mu, double lambda, double sigma_s,
                                  double sigma_g);

// The scale-chosen / scale-reset state machine of section 4.2. Scales are lambda = VO units
// per metre (d_s ~ lambda d_g). Thread-compatible.
class PaperScaleEstimator {
 public:
  enum class Event { kNone, kChosen, kReset };

  explicit PaperScaleEstimator(const PaperScaleOptions& options);

  // Adds one pair and returns what the rule decided: kChosen when sigma/mean of the last three
  // estimates drops to <= r_in while searching (the newest estimate becomes the absolute
  // scale), kReset when it reaches >= r_out while a scale is chosen (the pairs are dropped and
  // estimation restarts with the next pair; the chosen scale stays until a new one is chosen).
  // Pairs with d_s <= 0 or d_g <= 0 are ignored (kNone).
  Event AddPair(double d_s, double d_g);

  // Starts over (new VO segment): no pairs, no history, no chosen scale.
  void Clear();

  bool has_chosen_scale() const { return chosen_scale_ > 0; }
  bool searching() const { return searching_; }
  double chosen_scale() const { return chosen_scale_; }  // 0 before the first choice
  double current_estimate() const { return current_; }   // eq. (3) over pairs since reset
  double last_ratio() const { return last_ratio_; }      // sigma/mean of the last three
  int pairs_since_reset() const { return num_pairs_; }

 private:
  PaperScaleOptions options_;
  double sum_ss_ = 0, sum_gg_ = 0, sum_sg_ = 0;
  int num_pairs_ = 0;
  std::vector<double> history_;  // estimates since the last reset (only the last three matter)
  bool searching_ = true;
  double chosen_scale_ = 0;
  double current_ = 0;
  double last_ratio_ = -1;
};

}  // namespace geoloc
