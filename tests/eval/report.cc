// metrics.json, report.md and the stdout summary.
#include "tests/eval/report.h"

#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace geoloc::eval {
namespace {

Json Unavailable(const std::string& reason) {
  Json j = Json::object();
  j["available"] = false;
  j["note"] = "n/a (" + reason + ")";
  return j;
}

std::string NotePrefix(const std::string& reason) { return "n/a (" + reason + ")"; }

// Value with `digits` decimals, or "n/a (reason)" for an empty sample.
std::string Cell(const ErrorStats& s, double ErrorStats::*field, int digits, double factor = 1) {
  if (s.count == 0) return "n/a";
  return absl::StrFormat("%.*f", digits, s.*field * factor);
}

std::string Pct(double fraction) { return absl::StrFormat("%.1f %%", 100.0 * fraction); }

std::string FileList(const std::string& dir) { return dir.empty() ? "(none)" : "`" + dir + "`"; }

std::string ObjectsReason(const EvalResult& r) {
  if (!r.inputs.objects && !r.inputs.observations) return "no objects.csv in results";
  if (!r.inputs.truth_objects) return "no objects_truth.csv in the flight";
  return "no matched static objects";
}

std::string MarkersReason(const EvalResult& r) {
  if (!r.inputs.markers) return "no markers.csv in results";
  if (!r.inputs.truth_markers) return "no marker truth (world markers.csv)";
  return "no estimated marker matches a true marker";
}

}  // namespace

Json BuildMetricsJson(const EvalResult& r) {
  const EvalInputs& in = r.inputs;
  Json j = Json::object();
  j["format"] = "geoloc-eval metrics v1";
  Json inputs = Json::object();
  inputs["truth_dir"] = in.truth_dir;
  inputs["results_dir"] = in.results_dir;
  inputs["world_dir"] = in.world_dir;
  Json origin = Json::object();
  origin["latitude_deg"] = in.origin.latitude_deg;
  origin["longitude_deg"] = in.origin.longitude_deg;
  origin["height_m"] = in.origin.height_m;
  origin["source"] = in.origin_source;
  inputs["enu_origin"] = std::move(origin);
  inputs["truth_frames"] = in.truth_poses.size();
  j["inputs"] = std::move(inputs);

  Json trajectory = Json::object();
  trajectory["fused"] = r.fused ? TrajectoryMetricsToJson(*r.fused) : Unavailable("no poses.csv");
  trajectory["live"] = r.live ? TrajectoryMetricsToJson(*r.live) : Unavailable("no poses_live.csv");
  j["trajectory"] = std::move(trajectory);
  if (r.true_scale) {
    Json s = Json::object();
    s["global_m_per_vo_unit"] = r.true_scale->global_scale;
    s["displacements_used"] = r.true_scale->pairs_used;
    s["frames_with_local_scale"] = r.true_scale->local_scale_by_seq.size();
    j["true_vo_scale"] = std::move(s);
  } else {
    j["true_vo_scale"] = Unavailable(r.true_scale_note);
  }
  j["objects"] = r.objects
                     ? ObjectMetricsToJson(*r.objects, in.truth_objects.has_value(),
                                           in.objects.has_value(), in.observations.has_value())
                     : Unavailable(ObjectsReason(r));
  j["markers"] = r.markers ? MarkerMetricsToJson(*r.markers) : Unavailable(MarkersReason(r));
  j["place_recognition"] = r.place_recognition ? PlaceRecognitionMetricsToJson(*r.place_recognition)
                                               : Unavailable("no place_recognition.csv in results");
  Json latency =
      StatsToJson(r.latency_ms, "ms", "no latency_ms values in poses_live.csv or poses.csv");
  latency["source"] = r.latency_source;
  j["latency_ms"] = std::move(latency);
  if (in.summary) j["client_summary"] = *in.summary;
  Json notes = Json::array();
  for (const auto& n : in.notes) notes.push_back(n);
  j["notes"] = std::move(notes);
  return j;
}

namespace {

void KeyframeTable(const EvalResult& r, std::string& md) {
  const TrajectoryMetrics* cols[2] = {r.fused ? &*r.fused : nullptr, r.live ? &*r.live : nullptr};
  absl::StrAppend(
      &md, "## Keyframes\n\n| | fused (poses.csv) | live (poses_live.csv) |\n|---|---|---|\n");
  auto row = [&](const std::string& name, auto value) {
    absl::StrAppend(&md, "| ", name, " |");
    for (const TrajectoryMetrics* m : cols)
      absl::StrAppend(&md, " ", m ? value(*m) : std::string("n/a (file absent)"), " |");
    absl::StrAppend(&md, "\n");
  };
  row("keyframes", [](const TrajectoryMetrics& m) { return absl::StrCat(m.num_rows); });
  for (const char* status : {"LOCALIZED", "PREDICTED", "NOT_INITIALIZED"}) {
    row(status, [&](const TrajectoryMetrics& m) {
      auto it = m.status_counts.find(status);
      const size_t n = it == m.status_counts.end() ? 0 : it->second;
      return absl::StrFormat("%d (%s)", n, m.num_rows ? Pct(double(n) / m.num_rows) : "n/a");
    });
  }
  row("fraction localized", [](const TrajectoryMetrics& m) {
    return m.num_rows ? Pct(m.fraction_localized) : "n/a (no rows)";
  });
  row("with a position", [](const TrajectoryMetrics& m) {
    return m.num_rows ? Pct(m.fraction_with_position) : "n/a (no rows)";
  });
  row("scored against truth",
      [](const TrajectoryMetrics& m) { return absl::StrCat(m.records.size()); });
  absl::StrAppend(
      &md, "\nGround truth has ", r.inputs.truth_poses.size(),
      " frames; NOT_INITIALIZED keyframes count in the fractions but carry no error.\n\n");
}

void ErrorTables(const EvalResult& r, std::string& md) {
  struct Row {
    std::string traj, subset;
    const ErrorGroup* g;
  };
  std::vector<Row> rows;
  for (const TrajectoryMetrics* m : {r.fused ? &*r.fused : nullptr, r.live ? &*r.live : nullptr}) {
    if (!m) continue;
    rows.push_back({m->label, "all", &m->all});
    rows.push_back({m->label, "LOCALIZED", &m->localized});
    rows.push_back({m->label, "PREDICTED", &m->predicted});
  }
  absl::StrAppend(&md, "## Position error (m, ENU of the world origin)\n\n");
  if (rows.empty()) {
    absl::StrAppend(&md, "n/a (no poses.csv or poses_live.csv)\n\n");
    return;
  }
  absl::StrAppend(&md,
                  "| trajectory | subset | n | horiz. RMSE | median | p95 | max | vert. RMSE | "
                  "median | p95 | max | vert. bias |\n"
                  "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& x : rows) {
    const ErrorGroup& g = *x.g;
    absl::StrAppend(
        &md,
        absl::StrFormat(
            "| %s | %s | %d | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", x.traj, x.subset,
            g.horizontal_m.count, Cell(g.horizontal_m, &ErrorStats::rmse, 2),
            Cell(g.horizontal_m, &ErrorStats::median, 2), Cell(g.horizontal_m, &ErrorStats::p95, 2),
            Cell(g.horizontal_m, &ErrorStats::max, 2), Cell(g.vertical_abs_m, &ErrorStats::rmse, 2),
            Cell(g.vertical_abs_m, &ErrorStats::median, 2),
            Cell(g.vertical_abs_m, &ErrorStats::p95, 2),
            Cell(g.vertical_abs_m, &ErrorStats::max, 2),
            Cell(g.vertical_signed_m, &ErrorStats::mean, 2)));
  }
  absl::StrAppend(&md,
                  "\n## Heading error (deg, camera optical axis projected on the horizontal)\n\n"
                  "| trajectory | subset | n | RMSE | median | max |\n|---|---|---|---|---|---|\n");
  for (const Row& x : rows) {
    const ErrorStats& h = x.g->heading_abs_deg;
    absl::StrAppend(&md,
                    absl::StrFormat("| %s | %s | %d | %s | %s | %s |\n", x.traj, x.subset, h.count,
                                    Cell(h, &ErrorStats::rmse, 2), Cell(h, &ErrorStats::median, 2),
                                    Cell(h, &ErrorStats::max, 2)));
  }
  absl::StrAppend(&md, "\n## Scale error (%, metric_scale vs true metres per VO unit)\n\n");
  if (r.true_scale) {
    absl::StrAppend(
        &md, absl::StrFormat("True scale from vo.csv vs ground truth: %.6g m/VO unit overall "
                             "(least squares over %d consecutive displacements; compared per "
                             "keyframe with a +-10-frame local fit).\n\n",
                             r.true_scale->global_scale, r.true_scale->pairs_used));
  } else {
    absl::StrAppend(&md, NotePrefix(r.true_scale_note), "\n\n");
  }
  absl::StrAppend(
      &md,
      "| trajectory | subset | n | RMSE | median | max | bias |\n|---|---|---|---|---|---|---|\n");
  for (const Row& x : rows) {
    const ErrorStats& s = x.g->scale_abs_pct;
    absl::StrAppend(
        &md, absl::StrFormat("| %s | %s | %d | %s | %s | %s | %s |\n", x.traj, x.subset, s.count,
                             Cell(s, &ErrorStats::rmse, 2), Cell(s, &ErrorStats::median, 2),
                             Cell(s, &ErrorStats::max, 2),
                             Cell(x.g->scale_signed_pct, &ErrorStats::mean, 2)));
  }
  absl::StrAppend(&md, "\n");
}

void ObjectSection(const EvalResult& r, std::string& md) {
  absl::StrAppend(&md, "## Objects\n\n");
  if (!r.objects) {
    absl::StrAppend(&md, NotePrefix(ObjectsReason(r)), "\n\n");
    return;
  }
  const ObjectMetrics& o = *r.objects;
  const ErrorStats& s = o.static_horizontal_m;
  absl::StrAppend(
      &md,
      absl::StrFormat("Static objects, horizontal error: %s (n = %d of %d static true objects)\n\n",
                      s.count ? absl::StrFormat("**%.2f +- %.2f m**, p95 %.2f m, max %.2f m",
                                                s.mean, s.std, s.p95, s.max)
                              : NotePrefix(ObjectsReason(r)),
                      s.count, o.truth_static));
  if (o.static_vertical_abs_m.count) {
    absl::StrAppend(&md,
                    absl::StrFormat("Static objects, vertical |error|: %.2f +- %.2f m.\n\n",
                                    o.static_vertical_abs_m.mean, o.static_vertical_abs_m.std));
  }
  if (!o.rows.empty()) {
    absl::StrAppend(&md,
                    "| track | class | matched by | moving | horiz. error (m) | vert. error (m) | "
                    "sigma (m) | observations |\n"
                    "|---|---|---|---|---|---|---|---|\n");
    for (const ObjectErrorRow& x : o.rows) {
      const bool m = x.matched_by != "none";
      absl::StrAppend(
          &md,
          absl::StrFormat("| %s | %s | %s | %s | %s | %s | %s | %s |\n", x.track_id, x.class_name,
                          x.matched_by, x.moving ? "yes (nearest track point)" : "no",
                          m ? absl::StrFormat("%.2f", x.horizontal_m) : "n/a",
                          m ? absl::StrFormat("%+.2f", x.vertical_m) : "n/a",
                          x.sigma_m ? absl::StrFormat("%.2f", *x.sigma_m) : "",
                          x.observation_count ? absl::StrCat(*x.observation_count) : ""));
    }
    absl::StrAppend(&md, "\n");
  }
  const ErrorStats& f = o.observation_horizontal_m;
  absl::StrAppend(
      &md, "Per-frame estimates vs truth at that frame: ",
      f.count
          ? absl::StrFormat("%.2f +- %.2f m, p95 %.2f m (n = %d)", f.mean, f.std, f.p95, f.count)
          : NotePrefix(r.inputs.observations ? "no observation of a true object"
                                             : "no object_observations.csv"),
      "\n\nSpread about each object's own cluster centre (seed 001 Table 1: DBSCAN eps 4.48 m, "
      "largest cluster; no PCA rescaling): ",
      o.spread_all_m.count ? absl::StrFormat("**%.2f +- %.2f m** over %d estimates of %d tracks",
                                             o.spread_all_m.mean, o.spread_all_m.std,
                                             o.spread_all_m.count, o.spread.size())
                           : NotePrefix(r.inputs.observations ? "no track seen twice"
                                                              : "no object_observations.csv"),
      "\n\n");
}

void MarkerSection(const EvalResult& r, std::string& md) {
  absl::StrAppend(&md, "## Markers (seed 002 Table 4 layout, cm)\n\n");
  if (!r.markers || r.markers->rows.empty()) {
    absl::StrAppend(&md, NotePrefix(MarkersReason(r)), "\n\n");
    return;
  }
  const MarkerMetrics& m = *r.markers;
  absl::StrAppend(
      &md,
      "| Target marker | X Error | Y Error | Z Error | Distance Error |\n|---|---|---|---|---|\n");
  const ErrorStats* cols[4] = {&m.x_abs_m, &m.y_abs_m, &m.z_abs_m, &m.distance_abs_m};
  for (auto [name, field] :
       {std::pair{"Average", &ErrorStats::mean}, std::pair{"Std. Deviation", &ErrorStats::std},
        std::pair{"RMSE", &ErrorStats::rmse}}) {
    absl::StrAppend(&md, "| ", name, " |");
    for (const ErrorStats* c : cols)
      absl::StrAppend(&md, " ", c->count ? Cell(*c, field, 1, 100) + " cm" : "n/a", " |");
    absl::StrAppend(&md, "\n");
  }
  absl::StrAppend(&md, absl::StrFormat("| RMSE xy | %.1f cm | | | |\n\n", 100 * m.rmse_xy_m));
  absl::StrAppend(
      &md,
      absl::StrFormat(
          "%d of %d true markers estimated; X = east, Y = north, Z = up; distance error relative "
          "to origin marker %d.\n\n",
          m.rows.size(), m.truth_markers, m.origin_marker_id.value_or(-1)));
}

void PlaceRecognitionAndLatency(const EvalResult& r, std::string& md) {
  absl::StrAppend(&md, "## Place recognition (seed 000)\n\n");
  if (const auto& p = r.place_recognition) {
    absl::StrAppend(
        &md, absl::StrFormat(
                 "| queries | answered | correct | precision | recall | recall @ 100 %% precision "
                 "| average precision |\n"
                 "|---|---|---|---|---|---|---|\n| %d | %d | %d | %s | %s | %s | %.3f |\n\n",
                 p->queries, p->answered, p->correct, p->answered ? Pct(p->precision_all) : "n/a",
                 Pct(p->recall_all), Pct(p->recall_at_full_precision), p->average_precision));
  } else {
    absl::StrAppend(&md, NotePrefix("no place_recognition.csv in results"), "\n\n");
  }
  absl::StrAppend(&md, "## Latency (ms, client-measured)\n\n");
  const ErrorStats& l = r.latency_ms;
  if (l.count) {
    absl::StrAppend(
        &md,
        absl::StrFormat("| source | n | mean | median | p95 | max |\n|---|---|---|---|---|---|\n"
                        "| %s | %d | %.1f | %.1f | %.1f | %.1f |\n\n",
                        r.latency_source, l.count, l.mean, l.median, l.p95, l.max));
  } else {
    absl::StrAppend(&md, NotePrefix("no latency_ms values"), "\n\n");
  }
}

}  // namespace

std::string BuildReportMarkdown(const EvalResult& r) {
  const EvalInputs& in = r.inputs;
  std::string md = "# geoloc evaluation\n\n";
  absl::StrAppend(
      &md, "- ground truth: ", FileList(in.truth_dir), "\n- results: ", FileList(in.results_dir),
      "\n- world: ", FileList(in.world_dir),
      absl::StrFormat(
          "\n- ENU origin: latitude %.7f deg, longitude %.7f deg, height %.2f m (%s)\n\n",
          in.origin.latitude_deg, in.origin.longitude_deg, in.origin.height_m, in.origin_source));
  KeyframeTable(r, md);
  ErrorTables(r, md);
  ObjectSection(r, md);
  MarkerSection(r, md);
  PlaceRecognitionAndLatency(r, md);
  const bool plots = std::any_of(r.written.begin(), r.written.end(), [](const std::string& f) {
    return std::filesystem::path(f).filename() == "trajectory.png";
  });
  absl::StrAppend(&md, "## Figures\n\n",
                  plots ? "![trajectory](trajectory.png)\n\n"
                          "![error over distance](error_over_distance.png)\n\n"
                        : "n/a (plots not written, --no-plots)\n\n",
                  "GeoJSON of truth and estimates: `eval.geojson`.\n\n## Notes\n\n");
  std::vector<std::string> notes = in.notes;
  for (const TrajectoryMetrics* m : {r.fused ? &*r.fused : nullptr, r.live ? &*r.live : nullptr}) {
    if (m) notes.insert(notes.end(), m->notes.begin(), m->notes.end());
  }
  if (r.objects) notes.insert(notes.end(), r.objects->notes.begin(), r.objects->notes.end());
  if (notes.empty()) absl::StrAppend(&md, "- none\n");
  for (const auto& n : notes) absl::StrAppend(&md, "- ", n, "\n");
  absl::StrAppend(&md,
                  "\nStatistics: percentiles interpolate linearly; std is the population std.\n");
  return md;
}

std::string BuildSummaryText(const EvalResult& r) {
  std::string s =
      absl::StrCat("geoloc-eval: ", r.inputs.results_dir, " vs ", r.inputs.truth_dir, "\n");
  auto trajectory = [&](const std::optional<TrajectoryMetrics>& m, const std::string& name) {
    if (!m) {
      absl::StrAppend(&s, absl::StrFormat("  %-6s n/a (no %s)\n", name,
                                          name == "fused" ? "poses.csv" : "poses_live.csv"));
      return;
    }
    auto count = [&](const char* st) {
      auto it = m->status_counts.find(st);
      return it == m->status_counts.end() ? size_t{0} : it->second;
    };
    absl::StrAppend(
        &s, absl::StrFormat(
                "  %-6s %d keyframes: LOCALIZED %d (%s), PREDICTED %d, NOT_INITIALIZED %d\n", name,
                m->num_rows, count("LOCALIZED"), m->num_rows ? Pct(m->fraction_localized) : "n/a",
                count("PREDICTED"), count("NOT_INITIALIZED")));
    const ErrorStats& h = m->all.horizontal_m;
    if (h.count) {
      absl::StrAppend(
          &s, absl::StrFormat("         horizontal error RMSE %.2f m, median %.2f, p95 %.2f, max "
                              "%.2f (n=%d); vertical RMSE %.2f m\n",
                              h.rmse, h.median, h.p95, h.max, h.count, m->all.vertical_abs_m.rmse));
    } else {
      absl::StrAppend(&s, "         horizontal error n/a (no keyframe with a position)\n");
    }
    const ErrorStats& hd = m->all.heading_abs_deg;
    const ErrorStats& sc = m->all.scale_abs_pct;
    absl::StrAppend(&s, "         heading error ",
                    hd.count ? absl::StrFormat("RMSE %.2f deg", hd.rmse) : "n/a", ", scale error ",
                    sc.count ? absl::StrFormat("RMSE %.2f %%", sc.rmse) : "n/a", "\n");
  };
  trajectory(r.fused, "fused");
  trajectory(r.live, "live");
  if (r.objects && r.objects->static_horizontal_m.count) {
    const ErrorStats& o = r.objects->static_horizontal_m;
    absl::StrAppend(
        &s, absl::StrFormat("  objects: %.2f +- %.2f m, p95 %.2f m over %d static objects", o.mean,
                            o.std, o.p95, o.count));
    if (r.objects->spread_all_m.count)
      absl::StrAppend(&s, absl::StrFormat("; spread %.2f +- %.2f m", r.objects->spread_all_m.mean,
                                          r.objects->spread_all_m.std));
    absl::StrAppend(&s, "\n");
  } else {
    absl::StrAppend(&s, "  objects: n/a (", ObjectsReason(r), ")\n");
  }
  if (r.markers && !r.markers->rows.empty()) {
    absl::StrAppend(
        &s, absl::StrFormat(
                "  markers: RMSE x %.1f cm, y %.1f cm, z %.1f cm, xy %.1f cm (%d markers)\n",
                100 * r.markers->x_abs_m.rmse, 100 * r.markers->y_abs_m.rmse,
                100 * r.markers->z_abs_m.rmse, 100 * r.markers->rmse_xy_m, r.markers->rows.size()));
  } else {
    absl::StrAppend(&s, "  markers: n/a (", MarkersReason(r), ")\n");
  }
  if (r.place_recognition) {
    absl::StrAppend(
        &s,
        absl::StrFormat(
            "  place recognition: recall@100%%precision %s, precision %s, recall %s (%d queries)\n",
            Pct(r.place_recognition->recall_at_full_precision),
            Pct(r.place_recognition->precision_all), Pct(r.place_recognition->recall_all),
            r.place_recognition->queries));
  }
  if (r.latency_ms.count) {
    absl::StrAppend(&s, absl::StrFormat("  latency: median %.1f ms, p95 %.1f ms, max %.1f ms\n",
                                        r.latency_ms.median, r.latency_ms.p95, r.latency_ms.max));
  } else {
    absl::StrAppend(&s, "  latency: n/a (no latency_ms values)\n");
  }
  if (!r.written.empty()) {
    std::vector<std::string> names;
    for (const auto& f : r.written) names.push_back(std::filesystem::path(f).filename().string());
    absl::StrAppend(&s, "  wrote ", r.out_dir, "/{", absl::StrJoin(names, ", "), "}\n");
  }
  return s;
}

}  // namespace geoloc::eval
