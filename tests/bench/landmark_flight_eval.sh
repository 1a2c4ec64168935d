#!/usr/bin/env bash
# Issue 12 / seed 003 experiment (b) on the simulator: a world, its `landmarks` flight (nadir,
# 30 m AGL, > 5 km, look-alike roundabouts), then geoloc-landmark-eval with one roundabout left
# out of the map as a decoy. Prints false positives over the km flown with no map landmark in
# view, recall with a map landmark fully in view, and the camera error per fix.
#   tests/bench/landmark_flight_eval.sh [WORKDIR] [extra geoloc-sim flight options...]
# Env: BIN (default build/bin), WORLD_SEED (0), DECOYS (roundabout_3).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${BIN:-build/bin}
WORK=${1:-/tmp/geoloc_landmark_eval}
shift || true
mkdir -p "$WORK"
if [[ ! -f "$WORK/world/world.json" ]]; then
  "$BIN/geoloc-sim" world --seed "${WORLD_SEED:-0}" --out "$WORK/world" --streetview-spacing-m 0
fi
rm -rf "$WORK/flight"
"$BIN/geoloc-sim" flight --world "$WORK/world" --profile landmarks --out "$WORK/flight" \
  --supersample 1 "$@"
"$BIN/geoloc-landmark-eval" --world "$WORK/world" --flight "$WORK/flight" \
  --decoys "${DECOYS:-roundabout_3}" --csv "$WORK/landmark_eval.csv"
