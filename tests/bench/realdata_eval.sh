#!/usr/bin/env bash
# Real-data evaluation of the ortho engine against the plain SIFT baseline (issue 9), on the
# real sets in ../shared/data (GEOLOC_DATA_DIR overrides). Each pair: orthorectify reference
# frame(s) onto their DEM/DSM into a fresh map, then `geoloc-photos localize` registers the
# query frames with the engine and the baseline in the same command, scored against the query
# frames' known poses, plus wrong-place trials (prior shifted by a seeded 50-500 m, or by a
# footprint-scaled shift for the 4 km NGI frames).
#   tests/bench/realdata_eval.sh [OUT_DIR]     (default build/realdata)
# GEOLOC_EVAL_SET="ortho.refine_points=true ..." passes engine options (--set) to every pair.
# Exit 77 (skipped) when the data is absent; prints one summary line per pair and method.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${GEOLOC_BIN_DIR:-$here/build/bin}"
data="${GEOLOC_DATA_DIR:-$here/../shared/data}"
out="${1:-$here/build/realdata}"
ortho_data="$data/orthority_aerial_testdata"
if [[ ! -d "$ortho_data/ngi" || ! -d "$ortho_data/odm" ]]; then
  echo "SKIPPED: real data not found under $data (set GEOLOC_DATA_DIR)" >&2
  exit 77
fi
photos="$bin/geoloc-photos"
[[ -x "$photos" ]] || { echo "missing $photos (build the geoloc-photos target)" >&2; exit 1; }
rm -rf "$out"
mkdir -p "$out"
ngi="$ortho_data/ngi"
odm="$ortho_data/odm"
ngi_args=(--cameras "$ngi/config.yaml" --poses "$ortho_data/io/ngi_xyz_opk.csv" --vertical egm96)
# ODM: SfM poses and DSM share OpenSfM's altitude frame (reference altitude 0); taken as is.
odm_args=(--cameras "$odm/opensfm/reconstruction.json" --poses "$odm/opensfm/reconstruction.json")

run_pair() {  # name map wrong_min wrong_max query...
  local name="$1" map="$2" wmin="$3" wmax="$4"
  shift 4
  local args=("${ngi_args[@]}")
  [[ "$name" == odm* ]] && args=("${odm_args[@]}")
  for kv in ${GEOLOC_EVAL_SET:-}; do args+=(--set "$kv"); done
  "$photos" localize --map "$map" --photos "$@" "${args[@]}" --wrong-place 5 \
    --wrong-shift-m "$wmin,$wmax" --seed 9 --out "$out/$name" >"$out/$name.json" \
    2>"$out/$name.log"
  python3 - "$name" "$out/$name/summary.json" <<'PY'
import json, sys
name, path = sys.argv[1], sys.argv[2]
s = json.load(open(path))
for m in ("engine", "baseline"):
    d = s[m]
    f = lambda v: "-" if v is None else f"{v:.2f}"
    print(f"{name:12s} {m:8s} registered {d['registered']}/{d['photos']} within2 {d['within_2m']} "
          f"within5 {d['within_5m']} centre {f(d['median_centre_error_m'])} m camera "
          f"{f(d['median_camera_h_error_m'])} m sigma {f(d['median_sigma_h_m'])} m "
          f"{f(d['median_ms'])} ms wrong-place accepted {d['wrong_place_accepted']}/"
          f"{d['wrong_place_trials']} false {d['false_acceptances']}")
    for photo, p in d["per_photo"].items():
        print(f"    {photo}: {'OK' if p['registered'] else 'no'} centre {f(p['centre_error_m'])} m "
              f"camera {f(p['camera_h_error_m'])} m ({p['status']}: {p['reason']})")
PY
}

# NGI same strip: ortho of 0184 (5 m), query 0182.
"$photos" orthorectify "$ngi/3324c_2015_1004_05_0184_RGB.tif" "${ngi_args[@]}" --dem "$ngi/dem.tif" \
  --gsd 5 --out "$out/ngi_0184.tif" --map "$out/ngi_same.sqlite" --import-dem >"$out/ortho.log"
run_pair ngi_same "$out/ngi_same.sqlite" 1500 3000 "$ngi/3324c_2015_1004_05_0182_RGB.tif"
# NGI cross strip: ortho of 0182 + 0184, queries 0251 and 0253 (the other strip).
"$photos" orthorectify "$ngi/3324c_2015_1004_05_0182_RGB.tif" "$ngi/3324c_2015_1004_05_0184_RGB.tif" \
  "${ngi_args[@]}" --dem "$ngi/dem.tif" --gsd 5 --out "$out/" --map "$out/ngi_cross.sqlite" \
  --import-dem >>"$out/ortho.log"
run_pair ngi_cross "$out/ngi_cross.sqlite" 1500 3000 "$ngi/3324c_2015_1004_06_0251_RGB.tif" \
  "$ngi/3324c_2015_1004_06_0253_RGB.tif"
# ODM oblique: ortho of 0018 + 0136 on the 0.8 m DSM (at 0.2 m), queries 0140 and 0142.
"$photos" orthorectify "$odm/images/100_0005_0018.tif" "$odm/images/100_0005_0136.tif" \
  "${odm_args[@]}" --dem "$odm/odm_dem/dsm.tif" --gsd 0.2 --out "$out/" --map "$out/odm.sqlite" \
  --import-dem >>"$out/ortho.log"
run_pair odm "$out/odm.sqlite" 50 500 "$odm/images/100_0005_0140.tif" \
  "$odm/images/100_0005_0142.tif"
