#!/usr/bin/env bash
# Installs missing dependencies, configures (CMakePresets "default": Ninja, build/) and builds
# with every core. Shared by scripts/demo.sh and scripts/test.sh.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
cd "$root"
if [ ! -f build/build.ninja ]; then
  cmake --preset default >/dev/null
fi
cmake --build build -j "$(nproc)"
