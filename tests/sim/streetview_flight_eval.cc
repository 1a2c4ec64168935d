// geoloc-streetview-eval: seed 000's place-recognition evaluation on a geoloc-sim flight (issue
// 11): every keyframe of the flight against the map's street views (geoloc-map
// import-streetview of the world's streetview.csv) with the server's recognizer options, scored
// against the scene geometry of the regenerated world.
//   geoloc-streetview-eval --world WDIR --flight FDIR --map MAP.sqlite --out DIR
//     [--prior-sigma-m 0 (0: no prior, the global search)] [--overlap 0.1] [--frames N]
//     [--seed 1] [--no-attitude]
// Ground truth: the keyframe's facade points (rays through a 20 x 15 pixel grid hitting a
// building wall; --all-surfaces: any surface) seen by a street view (inside its image, nearer than 80 m, not occluded: the ray from
// the street view hits the point first); overlap = that fraction. A street view is a correct
// answer when its overlap >= --overlap; a keyframe has a possible match when some street view
// does. The answer of a keyframe is the recognizer's top candidate (score: its verified inliers),
// whether or not it reaches min_inliers. Writes DIR/place_recognition.csv (the keyframes with a
// possible match: geoloc-eval's input, recall over the possible matches as seed 000 counts it),
// DIR/place_recognition_all.csv (every keyframe, with its overlaps), DIR/confusion.png (keyframe
// x street view: the ground-truth overlap in blue beside the answers in red, as seed 000's
// Fig. 3) and DIR/metrics.json. Attitude: the true camera rotation (the views from the attitude
// are chosen from it) unless --no-attitude.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "common/util/cli.h"
#include "db/sqlite_database.h"
#include "engine/localization/streetview/streetview_engine.h"
#include "tests/bench/flight_files.h"
#include "tests/eval/place_recognition_metrics.h"
#include "tests/sim/scene.h"
#include "tests/sim/world.h"
#include "tests/sim/world_writer.h"

namespace geoloc {
namespace {

constexpr char kProgram[] = "geoloc-streetview-eval";

struct View {
  int64_t id = 0;
  std::string name;
  Eigen::Vector3d centre;
  Eigen::Matrix3d enu_from_cam;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

struct Keyframe {
  int64_t seq = 0;
  Eigen::Vector3d centre;
  Eigen::Quaterniond enu_from_cam;
};

int Main(int argc, char** argv) {
  CLI::App app{"Place recognition of a geoloc-sim flight's keyframes among the map's street views.",
               kProgram};
  std::string world_dir, flight_dir, map_path, out_dir;
  double prior_sigma = 0, overlap_threshold = 0.1;
  int max_frames = 1 << 30, seed = 1;
  bool no_attitude = false, all_surfaces = false, no_early_exit = false;
  int candidates = 0, knn = 0, min_inliers = 0;
  double fine_ratio = 0, vote_ratio = 0;
  bool fine_search = false, split_votes = false;
  app.add_option("--world", world_dir, "geoloc-sim world directory WDIR")->required();
  app.add_option("--flight", flight_dir, "geoloc-sim flight directory FDIR")->required();
  app.add_option("--map", map_path, "Map with the world's street views imported")->required();
  app.add_option("--out", out_dir, "Output directory")->required();
  app.add_option("--prior-sigma-m", prior_sigma,
                 "Horizontal prior error, 1 sigma; 0 = no prior (global search, the default)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--overlap", overlap_threshold,
                 "Shared fraction of the keyframe's scene points for a correct street view")
      ->check(CLI::Range(0.001, 1.0));
  app.add_option("--frames", max_frames, "Keyframes to score (default all)")
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "Seed of the prior errors")->check(CLI::NonNegativeNumber);
  app.add_flag("--no-attitude", no_attitude, "No attitude prior (all of seed 000's views)");
  app.add_flag("--all-surfaces", all_surfaces,
               "Ground truth over every scene point (road, roofs), not only building facades");
  app.add_option("--candidates", candidates,
                 "Top-c candidates verified (0 = the server's default); for diagnosis")
      ->check(CLI::Range(0, 200));
  app.add_flag("--no-early-exit", no_early_exit,
               "Verify every candidate (their inliers are reported; the answer is the same)");
  app.add_option("--knn", knn, "Neighbours per query feature in the voting (0 = default)")
      ->check(CLI::Range(0, 50));
  app.add_option("--vote-ratio", vote_ratio, "Voting ratio (0 = default)")->check(CLI::Range(0.0, 1.0));
  app.add_option("--fine-ratio", fine_ratio, "Fine-matching ratio test (0 = default)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--min-inliers", min_inliers, "Recognizer min_inliers (0 = default)")
      ->check(CLI::Range(0, 1000));
  app.add_flag("--fine-search", fine_search,
               "Fine matches by a search in each candidate's own index (not from the votes)");
  app.add_flag("--split-votes", split_votes,
               "Each query feature splits one vote among the images it votes for");
  cli::AddVersionFlags(app);
  if (std::optional<int> code =
          cli::Parse(app, std::vector<std::string>(argv + 1, argv + argc), std::cout, std::cerr)) {
    return *code;
  }
  absl::StatusOr<sim::WorldOptions> wo = sim::ReadWorldOptions(world_dir);
  if (!wo.ok()) return cli::Fail(std::cerr, kProgram, wo.status());
  absl::StatusOr<sim::World> world = sim::GenerateWorld(*wo);
  if (!world.ok()) return cli::Fail(std::cerr, kProgram, world.status());
  const sim::Scene scene(*world, sim::GroundStyle{}, wo->gsd_m, 100, /*texture=*/false);
  CameraModel camera;
  if (!bench::ReadCamera(flight_dir + "/camera.yaml", &camera)) {
    return cli::Fail(std::cerr, kProgram, "cannot read " + flight_dir + "/camera.yaml");
  }
  std::vector<Keyframe> keyframes;
  for (const auto& r : bench::ReadCsv(flight_dir + "/groundtruth.csv")) {
    if (r.size() < 12) continue;
    Keyframe k;
    k.seq = static_cast<int64_t>(bench::D(r[1]));
    k.centre = Eigen::Vector3d(bench::D(r[5]), bench::D(r[6]), bench::D(r[7]));
    k.enu_from_cam =
        Eigen::Quaterniond(bench::D(r[8]), bench::D(r[9]), bench::D(r[10]), bench::D(r[11]))
            .normalized();
    keyframes.push_back(k);
    if (static_cast<int>(keyframes.size()) >= max_frames) break;
  }
  if (keyframes.empty()) return cli::Fail(std::cerr, kProgram, "no keyframes in groundtruth.csv");
  absl::StatusOr<std::unique_ptr<SqliteDatabase>> db = SqliteDatabase::Open(map_path, {});
  if (!db.ok()) return cli::Fail(std::cerr, kProgram, db.status());
  absl::StatusOr<MapMeta> meta = (*db)->GetMapMeta();
  if (!meta.ok()) return cli::Fail(std::cerr, kProgram, meta.status());
  const LocalFrame frame(
      {meta->origin_latitude_deg, meta->origin_longitude_deg, meta->origin_height_m});
  // The street views in the map's ENU axes (as StreetViewEngine reads them).
  absl::StatusOr<std::vector<ReferenceFootprint>> rows =
      (*db)->QueryFootprints({-1e7, -1e7, 1e7, 1e7}, ReferenceKind::kStreetView, 10000000);
  if (!rows.ok()) return cli::Fail(std::cerr, kProgram, rows.status());
  std::vector<View> views;
  for (const ReferenceFootprint& f : *rows) {
    absl::StatusOr<StreetViewRecord> sv = (*db)->GetStreetView(f.id);
    if (!sv.ok()) return cli::Fail(std::cerr, kProgram, sv.status());
    View v;
    v.id = sv->id;
    v.name = sv->name;
    const GeodeticPoint g{sv->latitude_deg, sv->longitude_deg, sv->height_m};
    v.centre = frame.ToEnu(g);
    v.enu_from_cam = frame.ThisEnuFromEnuAt(g) *
                     Eigen::Quaterniond(sv->enu_from_cam_q[0], sv->enu_from_cam_q[1],
                                        sv->enu_from_cam_q[2], sv->enu_from_cam_q[3])
                         .normalized()
                         .toRotationMatrix();
    v.fx = sv->fx_px;
    v.fy = sv->fy_px;
    v.cx = sv->cx_px;
    v.cy = sv->cy_px;
    v.width = sv->width_px;
    v.height = sv->height_px;
    views.push_back(v);
  }
  std::sort(views.begin(), views.end(), [](const View& a, const View& b) { return a.id < b.id; });
  if (views.empty()) return cli::Fail(std::cerr, kProgram, "the map has no street views");
  std::map<int64_t, size_t> view_index;
  for (size_t j = 0; j < views.size(); ++j) view_index[views[j].id] = j;
  // Ground truth overlaps.
  std::vector<std::vector<float>> overlap(keyframes.size(), std::vector<float>(views.size(), 0));
  for (size_t i = 0; i < keyframes.size(); ++i) {
    const Keyframe& k = keyframes[i];
    std::vector<Eigen::Vector3d> points;
    for (int a = 0; a < 15; ++a) {
      for (int b = 0; b < 20; ++b) {
        const cv::Point2d u = camera.Undistort(
            cv::Point2d((b + 0.5) * camera.width / 20.0, (a + 0.5) * camera.height / 15.0));
        const Eigen::Vector3d ray((u.x - camera.K(0, 2)) / camera.K(0, 0),
                                  (u.y - camera.K(1, 2)) / camera.K(1, 1), 1.0);
        const sim::RayHit hit =
            scene.CastRay(k.centre, (k.enu_from_cam * ray).normalized(), 300);
        if (hit.kind == sim::HitKind::kSky) continue;
        // Facade points only by default: the street views' content (a keyframe seeing only the
        // road from above shares no facade with them).
        if (!all_surfaces && !(hit.kind == sim::HitKind::kBuilding && hit.face >= 0 && hit.face <= 3))
          continue;
        points.push_back(hit.point);
      }
    }
    if (points.size() < 6) continue;  // (almost) no facade in view: no possible match
    for (size_t j = 0; j < views.size(); ++j) {
      const View& v = views[j];
      if ((v.centre - k.centre).head<2>().norm() > 150) continue;
      int seen = 0;
      for (const Eigen::Vector3d& p : points) {
        const Eigen::Vector3d c = v.enu_from_cam.transpose() * (p - v.centre);
        if (c.z() < 0.5 || c.norm() > 80) continue;
        const double x = v.fx * c.x() / c.z() + v.cx, y = v.fy * c.y() / c.z() + v.cy;
        if (x < -0.5 || y < -0.5 || x >= v.width - 0.5 || y >= v.height - 0.5) continue;
        const double dist = (p - v.centre).norm();
        const sim::RayHit hit = scene.CastRay(v.centre, (p - v.centre) / dist, dist + 1);
        if (hit.kind == sim::HitKind::kSky || std::abs(hit.t - dist) > std::max(0.1, 0.005 * dist))
          continue;
        ++seen;
      }
      overlap[i][j] = static_cast<float>(seen) / points.size();
    }
  }
  // Recognition with the server's options.
  StreetViewEngineOptions engine_options;
  if (candidates > 0) engine_options.recognizer.candidates = candidates;
  if (no_early_exit) engine_options.recognizer.early_exit = false;
  if (knn > 0) engine_options.recognizer.knn = knn;
  if (vote_ratio > 0) engine_options.recognizer.vote_ratio = vote_ratio;
  if (fine_ratio > 0) engine_options.recognizer.fine_match.ratio = fine_ratio;
  if (min_inliers > 0) engine_options.recognizer.min_inliers = min_inliers;
  if (fine_search) engine_options.recognizer.fine_match_from_votes = false;
  if (split_votes) engine_options.recognizer.split_votes = true;
  StoreStreetViewSource source(db->get(), frame, engine_options.max_street_views);
  absl::StatusOr<std::unique_ptr<streetview::PlaceRecognizer>> recognizer =
      streetview::PlaceRecognizer::CreateFromSource(&source, engine_options.recognizer);
  if (!recognizer.ok()) return cli::Fail(std::cerr, kProgram, recognizer.status());
  std::mt19937_64 rng(static_cast<uint64_t>(seed));
  std::normal_distribution<double> gauss(0, 1);
  struct Answer {
    int view = -1;  // index into views
    int inliers = 0;
    bool found = false;
    double ms = 0;
    int votes = 0;
    // Diagnosis: the correct candidates among the top-c (overlap >= --overlap).
    int correct_rank = -1;    // rank by votes (0 = most votes) of the first correct candidate
    int correct_votes = 0, correct_matches = 0, correct_inliers = 0;  // of that candidate
    int best_correct_inliers = 0;  // most inliers of any correct candidate
    int query_features = 0;
  };
  std::vector<Answer> answers(keyframes.size());
  std::vector<double> latencies;
  for (size_t i = 0; i < keyframes.size(); ++i) {
    const Keyframe& k = keyframes[i];
    const std::string path = absl::StrFormat("%s/frames/%06d.jpg", flight_dir, k.seq);
    const cv::Mat grey = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (grey.empty()) return cli::Fail(std::cerr, kProgram, "cannot read " + path);
    std::optional<streetview::PlacePrior> prior;
    if (prior_sigma > 0) {
      prior = streetview::PlacePrior{
          cv::Point2d(k.centre.x() + prior_sigma * gauss(rng), k.centre.y() + prior_sigma * gauss(rng)),
          engine_options.search_sigma_factor * prior_sigma + engine_options.reach_m};
    }
    std::optional<cv::Matx33d> attitude;
    if (!no_attitude) {
      const Eigen::Matrix3d R = k.enu_from_cam.toRotationMatrix();
      cv::Matx33d m;
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) m(r, c) = R(r, c);
      }
      attitude = m;
    }
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<streetview::PlaceRecognition> rec =
        (*recognizer)->Recognize(grey, camera.K, prior, 0, attitude);
    if (!rec.ok()) return cli::Fail(std::cerr, kProgram, rec.status());
    answers[i].ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (i > 0) latencies.push_back(answers[i].ms);  // the first builds the index
    answers[i].query_features = rec->query_features;
    {
      std::vector<const streetview::PlaceCandidate*> by_votes;
      for (const auto& c : rec->candidates) by_votes.push_back(&c);
      std::stable_sort(by_votes.begin(), by_votes.end(),
                       [](const auto* a, const auto* b) { return a->votes > b->votes; });
      for (size_t r = 0; r < by_votes.size(); ++r) {
        const auto it = view_index.find(by_votes[r]->id);
        if (it == view_index.end() || overlap[i][it->second] < overlap_threshold) continue;
        answers[i].best_correct_inliers = std::max(answers[i].best_correct_inliers, by_votes[r]->inliers);
        if (answers[i].correct_rank >= 0) continue;
        answers[i].correct_rank = static_cast<int>(r);
        answers[i].correct_votes = by_votes[r]->votes;
        answers[i].correct_matches = by_votes[r]->matches;
        answers[i].correct_inliers = by_votes[r]->inliers;
      }
      if (!rec->candidates.empty()) answers[i].votes = rec->candidates.front().votes;
    }
    if (!rec->candidates.empty() && rec->candidates.front().inliers > 0) {
      answers[i].view = static_cast<int>(view_index.at(rec->candidates.front().id));
      answers[i].inliers = rec->candidates.front().inliers;
      answers[i].found = rec->found;
    }
    if ((i + 1) % 25 == 0 || i + 1 == keyframes.size()) {
      std::fprintf(stderr, "%zu / %zu keyframes\n", i + 1, keyframes.size());
    }
  }
  // Rows and metrics.
  std::filesystem::create_directories(out_dir);
  std::ofstream possible_csv(out_dir + "/place_recognition.csv");
  std::ofstream all_csv(out_dir + "/place_recognition_all.csv");
  possible_csv << "seq,reference,score,correct\n";
  all_csv << "seq,reference,score,correct,found,possible,best_overlap,answer_overlap,best_view,ms,"
             "answer_votes,answer_dist_m,best_view_dist_m,correct_rank,correct_votes,"
             "correct_matches,correct_inliers,best_correct_inliers,query_features\n";
  std::vector<eval::PlaceRecognitionRow> possible_rows, all_rows;
  int possible = 0, found_correct = 0, found_wrong = 0;
  for (size_t i = 0; i < keyframes.size(); ++i) {
    const Answer& a = answers[i];
    const auto best = std::max_element(overlap[i].begin(), overlap[i].end());
    const bool has_match = *best >= overlap_threshold;
    const double answer_overlap = a.view >= 0 ? overlap[i][a.view] : 0.0;
    eval::PlaceRecognitionRow row;
    row.seq = keyframes[i].seq;
    row.reference = a.view >= 0 ? views[a.view].name : "";
    row.score = a.inliers;
    row.correct = a.view >= 0 && answer_overlap >= overlap_threshold;
    if (a.found) (row.correct ? found_correct : found_wrong)++;
    all_rows.push_back(row);
    if (has_match) {
      ++possible;
      possible_rows.push_back(row);
      possible_csv << absl::StrFormat("%d,%s,%d,%d\n", row.seq, row.reference, a.inliers,
                                      row.correct ? 1 : 0);
    }
    const View& best_view = views[best - overlap[i].begin()];
    const double answer_dist =
        a.view >= 0 ? (views[a.view].centre - keyframes[i].centre).head<2>().norm() : -1.0;
    all_csv << absl::StrFormat("%d,%s,%d,%d,%d,%d,%.3f,%.3f,%s,%.1f,%d,%.1f,%.1f,%d,%d,%d,%d,%d,%d\n",
                               row.seq, row.reference, a.inliers, row.correct ? 1 : 0,
                               a.found ? 1 : 0, has_match ? 1 : 0, *best, answer_overlap,
                               best_view.name, a.ms, a.votes, answer_dist,
                               (best_view.centre - keyframes[i].centre).head<2>().norm(),
                               a.correct_rank, a.correct_votes, a.correct_matches,
                               a.correct_inliers, a.best_correct_inliers, a.query_features);
  }
  // Diagnosis over the keyframes with a possible match: is a correct street view among the
  // top-c of the voting, does it get verified inliers, does it reach min_inliers?
  int in_top_c = 0, top_voted_correct = 0, correct_with_inliers = 0, correct_at_min = 0;
  for (size_t i = 0; i < keyframes.size(); ++i) {
    if (*std::max_element(overlap[i].begin(), overlap[i].end()) < overlap_threshold) continue;
    const Answer& a = answers[i];
    in_top_c += a.correct_rank >= 0;
    top_voted_correct += a.correct_rank == 0;
    correct_with_inliers += a.best_correct_inliers > 0;
    correct_at_min += a.best_correct_inliers >= engine_options.recognizer.min_inliers;
  }
  std::printf(
      "diagnosis (keyframes with a possible match): a correct view in the top-%d of the voting "
      "%d, the most-voted view correct %d, a correct candidate with >= 1 verified inlier %d, "
      "with >= min_inliers %d\n",
      engine_options.recognizer.candidates, in_top_c, top_voted_correct, correct_with_inliers,
      correct_at_min);
  const eval::PlaceRecognitionMetrics m = eval::EvaluatePlaceRecognition(possible_rows);
  const eval::PlaceRecognitionMetrics m_all = eval::EvaluatePlaceRecognition(all_rows);
  // Over the possible matches, the answers of keyframes without one counted as false positives.
  const double recall_fp_counted =
      possible > 0 ? m_all.recall_at_full_precision * all_rows.size() / possible : 0;
  std::sort(latencies.begin(), latencies.end());
  const double median_ms = latencies.empty() ? 0 : latencies[latencies.size() / 2];
  std::printf(
      "keyframes %zu, with a possible match (overlap >= %.2f) %d; street views %zu\n"
      "over the possible matches: recall at 100%% precision %.3f (threshold %.0f inliers), "
      "average precision %.3f, precision %.3f / recall %.3f accepting every answer\n"
      "the answers of the keyframes without a possible match counted as false positives: "
      "recall at 100%% precision %.3f (threshold %.0f inliers)\n"
      "at the recognizer's min_inliers (%d): %d correct, %d wrong\n"
      "latency per keyframe (after the first, which builds the index): median %.0f ms\n",
      keyframes.size(), overlap_threshold, possible, views.size(), m.recall_at_full_precision,
      m.threshold_at_full_precision, m.average_precision, m.precision_all, m.recall_all,
      recall_fp_counted, m_all.threshold_at_full_precision, engine_options.recognizer.min_inliers,
      found_correct, found_wrong, median_ms);
  {
    eval::Json j = {{"keyframes", keyframes.size()},
                    {"possible", possible},
                    {"street_views", views.size()},
                    {"overlap_threshold", overlap_threshold},
                    {"prior_sigma_m", prior_sigma},
                    {"attitude", !no_attitude},
                    {"possible_matches", eval::PlaceRecognitionMetricsToJson(m)},
                    {"recall_at_full_precision_false_positives_counted", recall_fp_counted},
                    {"threshold_false_positives_counted", m_all.threshold_at_full_precision},
                    {"found_correct", found_correct},
                    {"found_wrong", found_wrong},
                    {"median_latency_ms", median_ms},
                    {"candidates", engine_options.recognizer.candidates},
                    {"diagnosis",
                     {{"correct_in_top_c", in_top_c},
                      {"most_voted_correct", top_voted_correct},
                      {"correct_candidate_with_inliers", correct_with_inliers},
                      {"correct_candidate_at_min_inliers", correct_at_min}}}};
    std::ofstream(out_dir + "/metrics.json") << j.dump(2) << "\n";
  }
  // Confusion picture: rows = keyframes, columns = street views.
  const int cell = 3, gap = 20, top = 30;
  const int w = static_cast<int>(views.size()) * cell, h = static_cast<int>(keyframes.size()) * cell;
  cv::Mat img(h + top, 2 * w + gap, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < keyframes.size(); ++i) {
    for (size_t j = 0; j < views.size(); ++j) {
      const double o = std::min(1.0, overlap[i][j] / 0.5);
      if (o <= 0) continue;
      const cv::Rect r(static_cast<int>(j) * cell, top + static_cast<int>(i) * cell, cell, cell);
      img(r).setTo(cv::Scalar(255, 255 * (1 - o), 255 * (1 - o)));  // blue
      if (overlap[i][j] >= overlap_threshold) {
        img(r + cv::Point(w + gap, 0)).setTo(cv::Scalar(225, 225, 225));  // truth, grey
      }
    }
    const Answer& a = answers[i];
    if (a.view < 0) continue;
    const bool accepted = a.inliers >= m_all.threshold_at_full_precision && m_all.recall_at_full_precision > 0;
    const cv::Rect r(w + gap + a.view * cell, top + static_cast<int>(i) * cell, cell, cell);
    img(r).setTo(accepted ? cv::Scalar(0, 0, 220) : cv::Scalar(170, 170, 255));  // red / pink
  }
  cv::putText(img, "ground truth", cv::Point(2, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  cv::putText(img, "answers (red: accepted at 100% precision)", cv::Point(w + gap + 2, 20),
              cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  if (!cv::imwrite(out_dir + "/confusion.png", img)) {
    return cli::Fail(std::cerr, kProgram, "cannot write " + out_dir + "/confusion.png");
  }
  return 0;
}

}  // namespace
}  // namespace geoloc

int main(int argc, char** argv) { return geoloc::Main(argc, argv); }
