#!/usr/bin/env bash
# The README's test command: installs what is missing, builds, runs every test with CTest.
# Without arguments it leaves out the fuzz label (the clang-14 sanitizer build of the libFuzzer
# targets and 10 s of fuzzing each, about 3 min on 2 cores): CI (.ci/run) runs those as its fuzz
# stage, 180 s per target, right after this. Extra arguments go to ctest as they are and replace
# that default (e.g. scripts/test.sh -R geo/, scripts/test.sh -L unit, scripts/test.sh -L fuzz).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/build.sh"
cd "$root/build"
if [[ $# -eq 0 ]]; then
  set -- -LE fuzz
fi
ctest --output-on-failure -j "$(nproc)" --timeout 900 "$@"
