// MatchDescriptors (common/image/feature_matcher.h). The mutual check only needs the reverse
// nearest neighbour of the train rows that survived the ratio test, so it costs a brute-force
// pass over at most |query| train rows instead of a second full match.
#include "common/image/feature_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <unordered_map>

#include <opencv2/core/hal/hal.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

#include "absl/strings/str_cat.h"

namespace geoloc {
namespace {

// cvflann draws its split dimensions from std::rand(); building under one lock with a fixed
// seed makes the forest a function of (data, seed).
std::mutex& FlannSeedMutex() {
  static std::mutex* mutex = new std::mutex;
  return *mutex;
}

// Descriptor distance of two rows (L2 for CV_32F, Hamming for CV_8U).
float RowDistance(const cv::Mat& a, int i, const cv::Mat& b, int j) {
  if (a.type() == CV_8U) {
    return static_cast<float>(cv::hal::normHamming(a.ptr<uchar>(i), b.ptr<uchar>(j), a.cols));
  }
  return std::sqrt(cv::hal::normL2Sqr_(a.ptr<float>(i), b.ptr<float>(j), a.cols));  // SIMD
}

// Points bucketed into square cells of `cell` for radius queries.
class Buckets {
 public:
  Buckets(const std::vector<cv::Point2f>& points, double cell) : points_(points), cell_(cell) {
    for (size_t i = 0; i < points.size(); ++i)
      cells_[Key(points[i])].push_back(static_cast<int>(i));
  }
  template <typename F>
  void ForEachWithin(const cv::Point2f& p, double radius, F&& f) const {
    const int64_t cx = static_cast<int64_t>(std::floor(p.x / cell_));
    const int64_t cy = static_cast<int64_t>(std::floor(p.y / cell_));
    const double r2 = radius * radius;
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        auto it = cells_.find(Pack(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (int i : it->second) {
          const double ex = points_[i].x - p.x, ey = points_[i].y - p.y;
          if (ex * ex + ey * ey <= r2) f(i);
        }
      }
    }
  }

 private:
  static int64_t Pack(int64_t x, int64_t y) { return (x << 32) ^ (y & 0xffffffff); }
  int64_t Key(const cv::Point2f& p) const {
    return Pack(static_cast<int64_t>(std::floor(p.x / cell_)),
                static_cast<int64_t>(std::floor(p.y / cell_)));
  }
  const std::vector<cv::Point2f>& points_;
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace

absl::StatusOr<std::vector<cv::DMatch>> MatchDescriptorsGuided(
    const cv::Mat& query, const std::vector<cv::Point2f>& query_xy, const cv::Mat& train,
    const std::vector<cv::Point2f>& train_xy, double radius, const MatchOptions& options) {
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  if (!(radius > 0)) return absl::InvalidArgumentError("guided matching radius must be > 0");
  if (static_cast<int>(query_xy.size()) != query.rows ||
      static_cast<int>(train_xy.size()) != train.rows) {
    return absl::InvalidArgumentError("guided matching: positions and descriptors differ");
  }
  std::vector<cv::DMatch> result;
  if (query.rows == 0 || train.rows == 0) return result;
  if (query.type() != train.type() || query.cols != train.cols ||
      (query.type() != CV_32F && query.type() != CV_8U)) {
    return absl::InvalidArgumentError("guided matching: descriptor sets differ");
  }
  // A radius covering most of the train points' extent guides nothing: match globally (FLANN),
  // then keep the matches within the radius (the same answer up to the candidates' ratio).
  {
    float x0 = train_xy[0].x, x1 = x0, y0 = train_xy[0].y, y1 = y0;
    for (const cv::Point2f& p : train_xy) {
      x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
    }
    if (M_PI * radius * radius >= 0.5 * std::max(1e-6, double(x1 - x0) * (y1 - y0)) &&
        train.rows >= options.flann_min_train) {
      absl::StatusOr<std::vector<cv::DMatch>> global = MatchDescriptors(query, train, options);
      if (!global.ok()) return global.status();
      const double r2 = radius * radius;
      for (const cv::DMatch& m : *global) {
        const cv::Point2f d = train_xy[m.trainIdx] - query_xy[m.queryIdx];
        if (d.dot(d) <= r2) result.push_back(m);
      }
      return result;
    }
  }
  const Buckets train_buckets(train_xy, radius);
  const Buckets query_buckets(query_xy, radius);
  const float inf = std::numeric_limits<float>::infinity();
  for (int q = 0; q < query.rows; ++q) {
    float best = inf, second = inf;
    int best_t = -1;
    train_buckets.ForEachWithin(query_xy[q], radius, [&](int t) {
      const float d = RowDistance(query, q, train, t);
      if (d < best) {
        second = best;
        best = d;
        best_t = t;
      } else if (d < second) {
        second = d;
      }
    });
    if (best_t < 0) continue;
    if (second < inf && options.ratio < 1 && !(best < options.ratio * second)) continue;
    if (options.mutual) {
      bool nearest = true;
      query_buckets.ForEachWithin(train_xy[best_t], radius, [&](int other) {
        if (other != q && RowDistance(query, other, train, best_t) < best) nearest = false;
      });
      if (!nearest) continue;
    }
    result.emplace_back(q, best_t, best);
  }
  return result;
}

absl::StatusOr<TranslationVote> VoteTranslation(const cv::Mat& query,
                                                const std::vector<cv::Point2f>& query_xy,
                                                const cv::Mat& train,
                                                const std::vector<cv::Point2f>& train_xy,
                                                double radius, int k, double cell,
                                                const MatchOptions& options) {
  if (!(radius > 0) || !(cell > 0) || k < 1) {
    return absl::InvalidArgumentError("voting needs radius > 0, cell > 0, k >= 1");
  }
  if (static_cast<int>(query_xy.size()) != query.rows ||
      static_cast<int>(train_xy.size()) != train.rows || query.type() != train.type() ||
      query.cols != train.cols) {
    return absl::InvalidArgumentError("voting: positions and descriptors differ");
  }
  TranslationVote vote;
  if (query.rows == 0 || train.rows == 0) return vote;
  std::vector<std::vector<cv::DMatch>> knn;
  try {
    const int kk = std::min(k, train.rows);
    if (query.type() == CV_32F && train.rows >= options.flann_min_train) {
      std::lock_guard<std::mutex> lock(FlannSeedMutex());
      cvflann::seed_random(options.seed);
      cv::FlannBasedMatcher flann(cv::makePtr<cv::flann::KDTreeIndexParams>(options.flann_trees),
                                  cv::makePtr<cv::flann::SearchParams>(options.flann_checks));
      flann.knnMatch(query, train, knn, kk);
    } else {
      cv::BFMatcher(query.type() == CV_8U ? cv::NORM_HAMMING : cv::NORM_L2)
          .knnMatch(query, train, knn, kk);
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("voting: matching failed: ", e.what()));
  }
  const int n = static_cast<int>(std::ceil(radius / cell));
  const int side = 2 * n + 1;
  std::vector<int> histogram(static_cast<size_t>(side) * side, 0);
  const double r2 = radius * radius;
  for (const std::vector<cv::DMatch>& candidates : knn) {
    for (const cv::DMatch& m : candidates) {
      const cv::Point2f d = train_xy[m.trainIdx] - query_xy[m.queryIdx];
      if (d.dot(d) > r2) continue;
      const int x = static_cast<int>(std::lround(d.x / cell)) + n;
      const int y = static_cast<int>(std::lround(d.y / cell)) + n;
      if (x >= 0 && y >= 0 && x < side && y < side) ++histogram[static_cast<size_t>(y) * side + x];
    }
  }
  auto window = [&](int x, int y) {
    int sum = 0;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int xx = x + dx, yy = y + dy;
        if (xx >= 0 && yy >= 0 && xx < side && yy < side) {
          sum += histogram[static_cast<size_t>(yy) * side + xx];
        }
      }
    }
    return sum;
  };
  int best_x = n, best_y = n;
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      const int v = window(x, y);
      if (v > vote.votes) {
        vote.votes = v;
        best_x = x;
        best_y = y;
      }
    }
  }
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      if (std::abs(x - best_x) >= 3 || std::abs(y - best_y) >= 3) {
        vote.runner_up_votes = std::max(vote.runner_up_votes, window(x, y));
      }
    }
  }
  // Refine: vote-weighted mean offset over the peak window.
  double sx = 0, sy = 0, sw = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int xx = best_x + dx, yy = best_y + dy;
      if (xx < 0 || yy < 0 || xx >= side || yy >= side) continue;
      const double w = histogram[static_cast<size_t>(yy) * side + xx];
      sx += w * (xx - n) * cell;
      sy += w * (yy - n) * cell;
      sw += w;
    }
  }
  vote.offset = sw > 0 ? cv::Point2f(static_cast<float>(sx / sw), static_cast<float>(sy / sw))
                       : cv::Point2f(0, 0);
  return vote;
}

absl::Status MatchOptions::Validate() const {
  if (!(ratio > 0 && ratio <= 1)) return absl::InvalidArgumentError("ratio must be in (0, 1]");
  if (flann_min_train < 0) return absl::InvalidArgumentError("flann_min_train must be >= 0");
  if (flann_trees < 1 || flann_checks < 1) {
    return absl::InvalidArgumentError("flann_trees and flann_checks must be >= 1");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<cv::DMatch>> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                                         const MatchOptions& options) {
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  std::vector<cv::DMatch> result;
  if (query.rows == 0 || train.rows == 0) return result;
  if (query.type() != train.type() || query.cols != train.cols ||
      (query.type() != CV_32F && query.type() != CV_8U)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "descriptor sets differ or have an unsupported type (query ", query.cols, " cols type ",
        query.type(), ", train ", train.cols, " cols type ", train.type(), ")"));
  }
  const bool binary = query.type() == CV_8U;
  try {
    std::vector<std::vector<cv::DMatch>> knn;
    if (!binary && train.rows >= options.flann_min_train) {
      cv::Ptr<cv::FlannBasedMatcher> flann;
      {
        std::lock_guard<std::mutex> lock(FlannSeedMutex());
        cvflann::seed_random(options.seed);
        flann = cv::makePtr<cv::FlannBasedMatcher>(
            cv::makePtr<cv::flann::KDTreeIndexParams>(options.flann_trees),
            cv::makePtr<cv::flann::SearchParams>(options.flann_checks));
        flann->add(train);
        flann->train();
      }
      flann->knnMatch(query, knn, 2);
    } else {
      cv::BFMatcher matcher(binary ? cv::NORM_HAMMING : cv::NORM_L2);
      matcher.knnMatch(query, train, knn, 2);
    }
    std::vector<cv::DMatch> ratio_kept;
    for (const std::vector<cv::DMatch>& pair : knn) {
      if (pair.empty()) continue;
      if (pair.size() >= 2 && options.ratio < 1 &&
          !(pair[0].distance < options.ratio * pair[1].distance)) {
        continue;
      }
      ratio_kept.push_back(pair[0]);
    }
    if (!options.mutual || ratio_kept.empty()) return ratio_kept;
    // Reverse nearest neighbour of every distinct train row that was matched.
    std::unordered_map<int, int> row_of_train;
    std::vector<int> trains;
    for (const cv::DMatch& m : ratio_kept) {
      if (row_of_train.emplace(m.trainIdx, static_cast<int>(trains.size())).second) {
        trains.push_back(m.trainIdx);
      }
    }
    cv::Mat subset(static_cast<int>(trains.size()), train.cols, train.type());
    for (size_t i = 0; i < trains.size(); ++i) train.row(trains[i]).copyTo(subset.row(int(i)));
    cv::BFMatcher reverse(binary ? cv::NORM_HAMMING : cv::NORM_L2);
    std::vector<cv::DMatch> back;
    reverse.match(subset, query, back);
    for (const cv::DMatch& m : ratio_kept) {
      if (back[row_of_train[m.trainIdx]].trainIdx == m.queryIdx) result.push_back(m);
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("descriptor matching failed: ", e.what()));
  }
  return result;
}

}  // namespace geoloc
