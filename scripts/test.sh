#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs every test with CTest.
# Extra arguments go to ctest (e.g. scripts/test.sh -R geo/ or -L unit).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/build.sh"
cd "$root/build"
ctest --output-on-failure -j "$(nproc)" --timeout 900 "$@"
