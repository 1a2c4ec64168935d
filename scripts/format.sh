#!/usr/bin/env bash
# Formats the tracked C++ files (git ls-files *.h *.cc) with clang-format-14 and the repo's
# .clang-format. --check changes nothing and exits 1 when any file would change (listing them),
# 0 when all are formatted. Extra arguments restrict the run to those paths.
set -euo pipefail
cd "$(dirname "$0")/.."

check=0
if [[ "${1:-}" == "--check" ]]; then
  check=1
  shift
fi
formatter=""
for candidate in clang-format-14 clang-format; do
  if command -v "$candidate" >/dev/null 2>&1; then
    formatter="$candidate"
    break
  fi
done
if [[ -z "$formatter" ]]; then
  echo "format.sh: clang-format-14 not found (apt-get install clang-format-14)" >&2
  exit 2
fi

mapfile -t files < <(git ls-files -- "${@:-.}" | grep -E '\.(h|cc)$' || true)
if [[ ${#files[@]} -eq 0 ]]; then
  echo "format.sh: no tracked C++ files" >&2
  exit 0
fi
if [[ $check -eq 0 ]]; then
  "$formatter" -i --style=file "${files[@]}"
  exit 0
fi
status=0
for f in "${files[@]}"; do
  if ! "$formatter" --style=file "$f" | cmp -s - "$f"; then
    echo "needs formatting: $f"
    status=1
  fi
done
exit $status
