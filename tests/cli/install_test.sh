#!/usr/bin/env bash
# `cmake --install` of the build tree into a temporary prefix, then an outside CMake project
# (install_consumer/) configured against that prefix alone: find_package(geoloc_client) must
# work, the consumer must build and run. Also checks the installed programs answer --version
# and that deploy/geoloc-server.service starts the binary where the install puts it.
# usage: install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1
source=$2
work=$(mktemp -d /tmp/geoloc_install_test.XXXXXX)
trap 'rm -rf "$work"' EXIT
prefix=$work/prefix

cmake --install "$build" --prefix "$prefix" >"$work/install.log"
for program in geoloc-server geoloc-client geoloc-map; do
  test -x "$prefix/bin/$program" || { echo "FAIL: $program not installed"; exit 1; }
  "$prefix/bin/$program" --version | grep -q "^$program [0-9]" ||
    { echo "FAIL: installed $program --version"; exit 1; }
done
for f in lib/libgeoloc_client.a lib/libgeoloc_proto.a include/client/geoloc_client.h \
         include/geoloc/v1/localization.pb.h lib/cmake/geoloc_client/geoloc_clientConfig.cmake; do
  test -f "$prefix/$f" || { echo "FAIL: $f not installed"; exit 1; }
done
# The unit runs the binary from the default prefix (/usr/local): same relative path.
grep -q '^ExecStart=/usr/local/bin/geoloc-server ' "$source/deploy/geoloc-server.service" ||
  { echo "FAIL: deploy/geoloc-server.service ExecStart is not /usr/local/bin/geoloc-server"; exit 1; }

cmake -S "$source/tests/cli/install_consumer" -B "$work/consumer" -G Ninja \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$work/configure.log" 2>&1 ||
  { cat "$work/configure.log"; echo "FAIL: consumer configure"; exit 1; }
cmake --build "$work/consumer" -j1 >"$work/build.log" 2>&1 ||
  { cat "$work/build.log"; echo "FAIL: consumer build"; exit 1; }
"$work/consumer/consumer"
echo "install test passed"
