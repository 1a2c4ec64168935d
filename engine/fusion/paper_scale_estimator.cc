// Equation (3) and the scale-chosen / scale-reset rule of seed 000 section 4.2.
#include "engine/fusion/paper_scale_estimator.h"

#include <cmath>

namespace geoloc {

double MaximumLikelihoodScale(double sum_ss, double sum_gg, double sum_sg, double sigma_s,
                              double sigma_g) {
  if (!(sum_sg > 0)) return 0;
  const double h_ss = sigma_g * sigma_g * sum_ss;
  const double h_gg = sigma_s * sigma_s * sum_gg;
  const double h_sg = sigma_s * sigma_g * sum_sg;
  const double diff = h_ss - h_gg;
  return (diff + std::sqrt(diff * diff + 4 * h_sg * h_sg)) / (2 * sigma_g / sigma_s * h_sg);
}

double PaperNegativeLogLikelihood(const std::vector<double>& d_s, const std::vector<double>& d_g,
                                  const std::vector<double>& mu, double lambda, double sigma_s,
                                  double sigma_g) {
  double total = 0;
  for (size_t i = 0; i < d_s.size(); ++i) {
    const double es = d_s[i] - lambda * mu[i];
    const double eg = d_g[i] - mu[i];
    total += es * es / (sigma_s * sigma_s) + eg * eg / (sigma_g * sigma_g);
  }
  return 0.5 * total;
}

PaperScaleEstimator::PaperScaleEstimator(const PaperScaleOptions& options) : options_(options) {}

void PaperScaleEstimator::Clear() {
  sum_ss_ = sum_gg_ = sum_sg_ = 0;
  num_pairs_ = 0;
  history_.clear();
  searching_ = true;
  chosen_scale_ = 0;
  current_ = 0;
  last_ratio_ = -1;
}

PaperScaleEstimator::Event PaperScaleEstimator::AddPair(double d_s, double d_g) {
  if (!(d_s > 0) || !(d_g > 0) || !std::isfinite(d_s) || !std::isfinite(d_g)) {
    return Event::kNone;
  }
  sum_ss_ += d_s * d_s;
  sum_gg_ += d_g * d_g;
  sum_sg_ += d_s * d_g;
  ++num_pairs_;
  current_ =
      MaximumLikelihoodScale(sum_ss_, sum_gg_, sum_sg_, options_.sigma_s, options_.sigma_g_m);
  history_.push_back(current_);
  if (history_.size() < 3) return Event::kNone;
  // Mean and (population) standard deviation of {lambda_{i-2}, lambda_{i-1}, lambda_i}.
  const size_t n = history_.size();
  const double a = history_[n - 3], b = history_[n - 2], c = history_[n - 1];
  const double mean = (a + b + c) / 3;
  const double var =
      ((a - mean) * (a - mean) + (b - mean) * (b - mean) + (c - mean) * (c - mean)) / 3;
  last_ratio_ = std::sqrt(var) / mean;
  if (searching_) {
    if (last_ratio_ <= options_.r_in) {
      chosen_scale_ = current_;
      searching_ = false;
      return Event::kChosen;
    }
    return Event::kNone;
  }
  if (last_ratio_ >= options_.r_out) {
    // Scale-reset: the scale changed; restart the estimation from the next pair.
    sum_ss_ = sum_gg_ = sum_sg_ = 0;
    num_pairs_ = 0;
    history_.clear();
    searching_ = true;
    return Event::kReset;
  }
  return Event::kNone;
}

}  // namespace geoloc
