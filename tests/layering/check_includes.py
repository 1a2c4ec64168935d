#!/usr/bin/env python3
"""Layering check: every #include "..." in the tree must point down (or sideways where allowed).

Run by CTest (layering/includes, label unit) as
    check_includes.py SOURCE_DIR
and exits 1 naming file, line and the forbidden edge of each violation. `--self-test` checks the
checker on a small generated tree with known good and bad edges (layering/self_test).

LAYERS below is the single source of the rule (ARCHITECTURE.md describes it in words). A file
belongs to the layer whose folder is the longest prefix of its path; an include "x/y/z.h" points
to the layer whose folder is the longest prefix of "x/y/z.h" (generated protobuf headers
"geoloc/v1/..." belong to proto). An include whose first folder is not one of the tree's is an
external library and is checked against the layer's FORBIDDEN_EXTERNAL prefixes instead.
Test code (*_test.cc, *_test_util.h, *_test.h and everything under tests/testing) may include
any layer, since tests drive a layer through the ones above it; it must still name real files.
"""

import argparse
import os
import re
import sys
import tempfile

# layer -> the layers its non-test files may include (besides itself). Listed bottom to top;
# siblings do not see each other unless listed.
COMMON = ["common/util", "common/geo", "common/geometry", "common/image", "common/map"]
ENGINE_BASE = COMMON + ["engine/core"]
BELOW_SERVER = ["proto"] + ENGINE_BASE + ["db", "engine/fusion", "engine/localization"]
LAYERS = {
    "proto": [],
    "common/util": [],
    "common/geo": ["common/util"],
    "common/geometry": ["common/util"],
    "common/image": ["common/util", "common/geo", "common/geometry"],
    "common/map": ["common/util", "common/geo", "common/geometry", "common/image"],
    # db and engine both sit on common/ and never include each other.
    "db": COMMON,
    "engine/core": COMMON,
    "engine/fusion": ENGINE_BASE,  # fusion and localization are independent engines
    "engine/localization": ENGINE_BASE,
    "server": BELOW_SERVER,
    # The client library is thin: wire protocol and common/util only.
    "client": ["proto", "common/util"],
    "tools": BELOW_SERVER + ["server", "client", "tests"],
    "tests": BELOW_SERVER + ["server", "client", "tools"],
}

# External headers a layer must not use at all (prefix of the include path), with the reason.
_NO_GRPC = [("grpcpp/", "gRPC lives in server/ and client/ only"),
            ("grpc/", "gRPC lives in server/ and client/ only"),
            ("grpc++/", "gRPC lives in server/ and client/ only")]
_NO_SQLITE = [("sqlite3.h", "SQLite lives in db/ only")]
_THIN_CLIENT = [(p, "the client library is gRPC + protobuf only")
                for p in ("opencv2/", "opencv/", "ceres/", "gdal", "ogr_", "cpl_", "proj.h",
                          "GeographicLib/")]
FORBIDDEN_EXTERNAL = {
    **{layer: _NO_GRPC + _NO_SQLITE for layer in COMMON + ["engine/core", "engine/fusion",
                                                           "engine/localization"]},
    "db": _NO_GRPC,
    "server": _NO_SQLITE,
    "client": _NO_SQLITE + _THIN_CLIENT,
}

# Folders that hold test code only, and test file names anywhere.
TEST_FOLDERS = ["tests/testing"]
TEST_FILE = re.compile(r"(_test\.(cc|cpp|h)|_test_util\.(h|cc))$")
GENERATED = {"geoloc/v1/": "proto"}  # generated protobuf headers -> owning layer
SOURCE_EXT = (".h", ".hh", ".hpp", ".cc", ".cpp", ".cxx", ".inc")
SKIP_DIRS = {".git", "build", "out", "third_party", "node_modules"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^">]+)[">]')
# Top folders that hold no layered C++ (a source anywhere else must be in LAYERS).
UNLAYERED = {"scripts", "docs", "deploy", "cmake"}
TOP_FOLDERS = sorted({layer.split("/")[0] for layer in LAYERS})


def layer_of(path):
    """Longest LAYERS folder that prefixes `path` ("a/b/c.h"), or None."""
    best = None
    for layer in LAYERS:
        if path == layer or path.startswith(layer + "/"):
            if best is None or len(layer) > len(best):
                best = layer
    return best


def is_test_code(path):
    return TEST_FILE.search(path) is not None or any(
        path.startswith(folder + "/") for folder in TEST_FOLDERS)


def source_files(root):
    for dirpath, dirnames, filenames in os.walk(root):
        rel_dir = os.path.relpath(dirpath, root)
        # Skip build trees wherever they are (a CMakeCache.txt marks one) and hidden folders.
        dirnames[:] = sorted(d for d in dirnames
                             if d not in SKIP_DIRS and not d.startswith(".")
                             and not os.path.exists(os.path.join(dirpath, d, "CMakeCache.txt")))
        for name in sorted(filenames):
            if name.endswith(SOURCE_EXT):
                yield os.path.normpath(os.path.join(rel_dir, name)).replace(os.sep, "/")


def generated_exists(root, include):
    """geoloc/v1/x.pb.h or x.grpc.pb.h exists when proto/geoloc/v1/x.proto does."""
    base = os.path.basename(include)
    stem = re.sub(r"(\.grpc)?\.pb\.h$", "", base)
    if stem == base:
        return False
    return os.path.exists(os.path.join(root, "proto", os.path.dirname(include), stem + ".proto"))


def check_tree(root):
    """Returns (violations, files checked, internal includes checked)."""
    violations = []
    files = 0
    edges = 0
    for path in source_files(root):
        layer = layer_of(path)
        top = path.split("/")[0]
        if layer is None:
            if top not in UNLAYERED:
                # A source in a folder the table does not know: say where it belongs.
                violations.append(f"{path}:1: folder is not in the layer table of "
                                  f"tests/layering/check_includes.py (add it to LAYERS)")
            continue  # e.g. scripts/, docs/: not part of the layered tree
        files += 1
        test_code = is_test_code(path)
        with open(os.path.join(root, path), encoding="utf-8", errors="replace") as f:
            lines = f.readlines()
        for number, line in enumerate(lines, start=1):
            m = INCLUDE.match(line)
            if not m:
                continue
            quoted, include = m.group(1) == '"', m.group(2)
            target = next((owner for prefix, owner in GENERATED.items()
                           if include.startswith(prefix)), None) if quoted else None
            if quoted and "/" not in include and os.path.isfile(
                    os.path.join(root, os.path.dirname(path), include)):
                violations.append(f'{path}:{number}: "{include}" is relative to its folder; '
                                  f"includes are repo-relative")
                continue
            if target is not None:
                exists = generated_exists(root, include)
            elif quoted and include.split("/")[0] in TOP_FOLDERS and "/" in include:
                target = layer_of(include)
                exists = os.path.isfile(os.path.join(root, include))
            else:
                for prefix, why in FORBIDDEN_EXTERNAL.get(layer, []):
                    if include.startswith(prefix) and not test_code:
                        violations.append(f'{path}:{number}: {layer} -> "{include}" is '
                                          f"forbidden: {why}")
                continue
            edges += 1
            if not exists:
                violations.append(f'{path}:{number}: "{include}" names no file in the tree '
                                  f"(includes are repo-relative)")
                continue
            if target is None:
                violations.append(f'{path}:{number}: "{include}" is in no layer of the table')
                continue
            if target == layer or test_code or target in LAYERS[layer]:
                continue
            allowed = ", ".join(LAYERS[layer]) or "nothing but itself"
            violations.append(f'{path}:{number}: forbidden edge {layer} -> {target} '
                              f'(#include "{include}"); {layer} may include {allowed}')
    return violations, files, edges


def self_test():
    """Runs check_tree on a generated tree and compares with the violations it must find."""
    files = {
        "proto/geoloc/v1/common.proto": "",
        "common/util/status.h": "",
        "common/geo/geodetic.h": '#include "common/util/status.h"\n',
        "common/geometry/rigid3.h": '#include "common/geo/geodetic.h"\n',  # sibling: bad
        "common/image/features.h": ('#include <opencv2/core.hpp>\n'
                                    '#include "common/geo/geodetic.h"\n'),
        "db/store.h": '#include "engine/fusion/graph.h"\n#include "common/image/features.h"\n',
        "engine/fusion/graph.h": ('#include "engine/localization/reg.h"\n'
                                  '#include <grpcpp/grpcpp.h>\n#include "geoloc/v1/common.pb.h"\n'),
        "engine/fusion/graph_test.cc": '#include "server/server.h"\n#include "db/store.h"\n',
        "engine/localization/reg.h": ('  #  include "common/map/missing.h"\n'
                                      '// #include "db/store.h"\n'),
        "server/server.h": ('#include "db/store.h"\n#include "engine/fusion/graph.h"\n'
                            '#include "geoloc/v1/common.grpc.pb.h"\n'
                            '#include "geoloc/v1/none.pb.h"\n'),
        "client/client.h": ('#include "geoloc/v1/common.pb.h"\n#include "common/util/status.h"\n'
                            '#include "common/geo/geodetic.h"\n#include <ceres/ceres.h>\n'
                            '#include "absl/status/status.h"\n'),
        "client/fake_server_test_util.h": '#include "server/server.h"\n',
        "tests/testing/helper.h": '#include "server/server.h"\n',
        "tests/sim/world.h": '#include "client/client.h"\n#include "server/server.h"\n',
        "newdir/thing.cc": "",
        "server/local.cc": '#include "server.h"\n',
        "scripts/tool.cc": '#include "server/server.h"\n',  # unlayered folder: not checked
        "build/generated.h": '#include "server/server.h"\n',
    }
    expected = {
        "common/geometry/rigid3.h:1: forbidden edge common/geometry -> common/geo",
        "db/store.h:1: forbidden edge db -> engine/fusion",
        "engine/fusion/graph.h:1: forbidden edge engine/fusion -> engine/localization",
        "engine/fusion/graph.h:2: engine/fusion -> \"grpcpp/grpcpp.h\" is forbidden",
        "engine/fusion/graph.h:3: forbidden edge engine/fusion -> proto",
        "engine/localization/reg.h:1: \"common/map/missing.h\" names no file",
        "server/server.h:4: \"geoloc/v1/none.pb.h\" names no file",
        "client/client.h:3: forbidden edge client -> common/geo",
        "client/client.h:4: client -> \"ceres/ceres.h\" is forbidden",
        "newdir/thing.cc:1: folder is not in the layer table",
        "server/local.cc:1: \"server.h\" is relative to its folder",
    }
    with tempfile.TemporaryDirectory() as root:
        for path, text in files.items():
            os.makedirs(os.path.join(root, os.path.dirname(path)), exist_ok=True)
            with open(os.path.join(root, path), "w") as f:
                f.write(text)
        open(os.path.join(root, "build", "CMakeCache.txt"), "w").close()
        found, _, edges = check_tree(root)
    missing = [e for e in sorted(expected) if not any(v.startswith(e) for v in found)]
    extra = [v for v in found if not any(v.startswith(e) for e in expected)]
    for e in missing:
        print(f"self-test: expected violation not reported: {e}")
    for v in extra:
        print(f"self-test: unexpected violation: {v}")
    # 21 internal includes in the generated tree (the commented one does not count).
    if edges != 21:
        print(f"self-test: checked {edges} internal includes, expected 21")
        return 1
    if missing or extra:
        return 1
    print(f"self-test: {len(found)} violations found as expected over {edges} includes")
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?",
                        default=os.path.join(os.path.dirname(__file__), "..", ".."),
                        help="source tree root (default: two folders above this script)")
    parser.add_argument("--self-test", action="store_true", help="check the checker")
    parser.add_argument("--min-files", type=int, default=50,
                        help="fail when fewer layered sources are found (wrong root)")
    args = parser.parse_args()
    if args.self_test:
        return self_test()
    root = os.path.abspath(args.root)
    if not os.path.isdir(root):
        print(f"error: source root {root} is not a folder", file=sys.stderr)
        return 2
    violations, files, edges = check_tree(root)
    if files < args.min_files:
        print(f"error: only {files} layered source files under {root} (expected >= "
              f"{args.min_files}): wrong root?", file=sys.stderr)
        return 2
    for v in violations:
        print(v)
    print(f"checked {edges} internal includes in {files} files under {root}: "
          f"{len(violations)} violation(s)")
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main())
