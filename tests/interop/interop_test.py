#!/usr/bin/python3
"""Wire-contract tests: the Python and Node clients against the real geoloc-server, with the C++
client (geoloc-client) as the reference (issue 16 item 3).

usage: interop_test.py --bin BIN --probe PROBE --python-path P --source SRC --data DATA MODE
  fixture     simulated world (200 m), 12-keyframe 320x240 survey flight, map with its ortho
              tiles and DEM, into DATA (geoloc-sim, geoloc-map)
  python_fly  one server; the flight flown by geoloc-client and by clients/python/examples/fly.py
              (own drone ids, own sessions): every seq acked and persisted for both, and per seq
              the same status, fix source, fix count, reason, position and orientation, live and
              after trajectory corrections; map_info and localize_frame against the C++ answers
  node_fly    the same with clients/node/fly.js (npm ci into the build tree; Skipped when npm
              or the registry is not there)
  error_path  a flight with a non-JPEG keyframe: the same Error (seq, code, message) and exit 1
              from both clients, the other keyframes persisted; a keyframe before SessionStart
              and a 0x0 camera: the same gRPC status code and message from Python as from C++
Exit 0 pass, 1 fail, 77 skipped (a missing tool, said why).

Determinism, measured (12 sessions of this flight on one server, windows 1, 4 and 8, machine
loaded): the live KeyframePoses (first answer per keyframe) are bit-identical (ortho RANSAC,
USAC and the KD-trees are seeded; fusion's live answers never use the background solve), once
load shedding is off (admission.max_queue_wait_ms = 0 and admission.pose_deadline_ms = 0: a
keyframe that waited over 1 s for a worker, or planned past the pose deadline at enqueue, is
answered fusion-only, which is machine load, not input). So live poses are held to
the C++ client's printing precision only: poses.csv has latitude / longitude and quaternions
to 1e-9 (deg), heights to 1e-4 m, metric scale to 9 significant digits, covariances to 6;
Python and Node hold full doubles and must agree exactly. The corrected (final) poses are not
deterministic: the reactor runs a full solve on the pool whenever fusion has one due, and its
"everything known now" part (SessionFusion::Optimize) solves over the keyframes that have
arrived by then, so whether seqs 9-11 get a TrajectoryUpdate from a 10-fix solve before
SessionEnd depends on thread timing (2 of 12 sessions got one, 0.37 m / 6 cm from the
uncorrected pose), and a solve warm-started from an earlier one converges a little elsewhere
(equal fix_count, 1.5e-9 deg / 0.13 mm apart). Final poses are held to equal status and fix
source and to 3 sigma of the two estimates' combined uncertainty; how many are within
1e-6 deg / 1 mm is printed.
"""
import argparse
import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from pose_compare import FRAMES, check, compare_with_cpp, failures

SKIP = 77
def skip(why):
    print("SKIPPED: " + why, flush=True)
    sys.exit(SKIP)


def run(argv, timeout=120, env=None, cwd=None):
    """(exit code, stdout, stderr); a program still running after `timeout` s is killed and
    reported as exit 124, with what it had printed."""
    try:
        p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env,
                           cwd=cwd)
    except subprocess.TimeoutExpired as e:
        out = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        err = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
        return 124, out, err + "\n%s: still running after %d s, killed" % (
            os.path.basename(argv[0]) if len(argv) < 2 else " ".join(
                os.path.basename(a) for a in argv[:2]), timeout)
    return p.returncode, p.stdout, p.stderr


def must(argv, what, **kw):
    rc, out, err = run(argv, **kw)
    if rc != 0:
        print("FAIL: %s: exit %d\n%s\n%s" % (what, rc, out, err))
        sys.exit(1)
    return out


class Server:
    """A real geoloc-server on 127.0.0.1 with a port the OS picked."""

    def __init__(self, bin_dir, map_path, work):
        self.port_file = os.path.join(work, "server.port")
        self.log_path = os.path.join(work, "server.log")
        self.log = open(self.log_path, "w")
        server = os.path.join(bin_dir, "geoloc-server")
        argv = [server, "--map", map_path, "--listen", "127.0.0.1:0", "--port-file",
                self.port_file]
        # Load shedding answers a keyframe fusion-only when it waited over a second for a worker
        # (max_queue_wait_ms) or when its lateness plus the expected engine time passes the pose
        # deadline (pose_deadline_ms, planned at enqueue): on this shared 2-core machine both are
        # machine load, not input, and would make the same flight get different poses (CI saw
        # seq 2 planned fusion-only for the C++ client only). The contract is about the wire, so
        # both are off.
        server_help = run([server, "--help"])[1]
        if "--admission-max-queue-wait-ms" in server_help:
            argv += ["--admission-max-queue-wait-ms", "0"]
        if "--admission-pose-deadline-ms" in server_help:
            argv += ["--admission-pose-deadline-ms", "0"]
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=self.log)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if os.path.exists(self.port_file) and open(self.port_file).read().strip():
                break
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        else:
            self.proc.kill()
        if self.proc.poll() is not None or not os.path.exists(self.port_file):
            self.log.close()
            print(open(self.log_path).read())
            print("FAIL: geoloc-server did not start")
            sys.exit(1)
        self.address = "127.0.0.1:" + open(self.port_file).read().strip()

    def stop(self):
        check(self.proc.poll() is None, "geoloc-server still running before shutdown (it died: "
              "see %s)" % self.log_path)
        self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        self.log.close()
        check(rc == 0, "geoloc-server exit %s after SIGTERM (0 expected)" % rc)


# ------------------------------------------------------------------ the C++ reference


def cpp_fly(args, flight, server, drone_id, out):
    rc, stdout, stderr = run([os.path.join(args.bin, "geoloc-client"), "fly", flight,
                              "--server", server, "--drone-id", drone_id, "--out", out,
                              "--timeout-s", "60"])
    if not os.path.exists(os.path.join(out, "summary.json")):
        print("FAIL: geoloc-client fly wrote no results (exit %d):\n%s%s" % (rc, stdout, stderr))
        sys.exit(1)
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    rows = {}
    for name in ("poses_live.csv", "poses.csv"):
        with open(os.path.join(out, name), newline="") as f:
            rows[name] = {int(r["seq"]): r for r in csv.DictReader(f)}
    with open(os.path.join(out, "objects.csv"), newline="") as f:
        summary["objects"] = sum(1 for _ in csv.DictReader(f))  # latest estimate per track
    return rc, stdout + stderr, summary, rows["poses_live.csv"], rows["poses.csv"]


def python_env(args):
    env = dict(os.environ)
    env["PYTHONPATH"] = args.python_path
    return env


def python_fly(args, flight, server, drone_id, out_json, extra=()):
    return run([sys.executable, os.path.join(args.source, "clients/python/examples/fly.py"),
                flight, "--server", server, "--drone-id", drone_id, "--json", out_json,
                "--timeout-s", "60"] + list(extra), env=python_env(args))


def node_fly(args, node, node_modules, flight, server, drone_id, out_json):
    env = dict(os.environ)
    env["NODE_PATH"] = node_modules
    return run([node, os.path.join(args.source, "clients/node/fly.js"), flight, "--server",
                server, "--drone-id", drone_id, "--json", out_json, "--timeout-s", "60"], env=env)


def load(path):
    if not os.path.exists(path):
        print("FAIL: %s was not written" % path)
        sys.exit(1)
    with open(path) as f:
        return json.load(f)


# ------------------------------------------------------------------ modes


def mode_fixture(args):
    b = args.bin
    shutil.rmtree(args.data, ignore_errors=True)
    os.makedirs(args.data)
    world, flight = os.path.join(args.data, "world"), os.path.join(args.data, "flight")
    must([os.path.join(b, "geoloc-sim"), "world", "--seed", "5", "--size-m", "200",
          "--streetview-spacing-m", "0", "--out", world], "geoloc-sim world")
    must([os.path.join(b, "geoloc-sim"), "flight", "--world", world, "--profile", "survey",
          "--frames", str(FRAMES), "--seed", "5", "--width", "320", "--height", "240",
          "--out", flight], "geoloc-sim flight")
    origin = load(os.path.join(world, "world.json"))["origin"]
    map_path = os.path.join(args.data, "map.sqlite")
    must([os.path.join(b, "geoloc-map"), "init", map_path, "--origin", "%r,%r,%r" % (
        origin["latitude_deg"], origin["longitude_deg"], origin["height_m"])], "geoloc-map init")
    ortho = sorted(os.path.join(world, "ortho", n) for n in os.listdir(os.path.join(world, "ortho")))
    must([os.path.join(b, "geoloc-map"), "import-ortho", map_path] + ortho, "import-ortho")
    must([os.path.join(b, "geoloc-map"), "import-dem", map_path, os.path.join(world, "dem.tif")],
         "import-dem")
    # The pristine map is copied per test: each test's sessions go to its own copy.
    check(len(os.listdir(os.path.join(flight, "frames"))) == FRAMES, "flight has %d frames"
          % FRAMES)
    print("fixture: %s (%d keyframes, map %s)" % (args.data, FRAMES, map_path))


def fixture_paths(args, work):
    flight = os.path.join(args.data, "flight")
    pristine = os.path.join(args.data, "map.sqlite")
    if not os.path.exists(pristine):
        print("FAIL: no fixture in %s (run ctest -R interop/ so interop/fixture runs first)"
              % args.data)
        sys.exit(1)
    map_path = os.path.join(work, "map.sqlite")
    shutil.copyfile(pristine, map_path)
    return flight, map_path


def mode_python_fly(args, work):
    flight, map_path = fixture_paths(args, work)
    server = Server(args.bin, map_path, work)
    try:
        cpp = cpp_fly(args, flight, server.address, "interop-cpp", os.path.join(work, "cpp"))
        out_json = os.path.join(work, "python.json")
        rc, out, err = python_fly(args, flight, server.address, "interop-python", out_json)
        check(rc == 0, "fly.py exit %d:\n%s\n%s" % (rc, out, err))
        pose_lines = [l for l in out.splitlines() if l.startswith("seq ")]
        check(len(pose_lines) == FRAMES, "fly.py printed %d pose lines, %d expected:\n%s"
              % (len(pose_lines), FRAMES, out))
        compare_with_cpp("python", cpp, load(out_json))
        python_unary(args, server.address, flight, map_path)
        python_window(args, server.address, flight, out_json)
    finally:
        server.stop()


def python_unary(args, address, flight, map_path):
    """map_info and localize_frame through the Python API against geoloc-map / geoloc-client."""
    sys.path[:0] = args.python_path.split(":")
    import geoloc_client
    info_cpp = json.loads(must([os.path.join(args.bin, "geoloc-map"), "info", map_path, "--json"],
                               "geoloc-map info"))
    flight_dir = geoloc_client.read_flight_directory(flight)
    frame = flight_dir.frames[2]
    g = frame.keyframe.gnss
    prior = "%r,%r,%r,%r" % (g.position.latitude_deg, g.position.longitude_deg,
                             g.position.height_m, g.horizontal_sigma_m)
    loc_cpp = json.loads(must([os.path.join(args.bin, "geoloc-client"), "localize",
                               frame.image_path, "--camera", os.path.join(flight, "camera.yaml"),
                               "--server", address, "--prior", prior, "--json"],
                              "geoloc-client localize"))
    with geoloc_client.connect(address) as client:
        info = client.map_info()
        check(info.map_id == info_cpp["map_id"], "map_info map_id %s, geoloc-map info %s"
              % (info.map_id, info_cpp["map_id"]))
        check(info.ortho_tiles == info_cpp["counts"]["ortho_tiles"] and info.ortho_tiles > 0,
              "map_info %d ortho tiles, geoloc-map info %d" % (info.ortho_tiles,
                                                               info_cpp["counts"]["ortho_tiles"]))
        check(abs(info.enu_origin.latitude_deg - info_cpp["origin"]["latitude_deg"]) < 1e-12,
              "map_info origin %s" % info.enu_origin)
        gp = geoloc_client.localization_pb2.GnssPrior()
        gp.CopyFrom(g)
        gp.vertical_sigma_m = g.horizontal_sigma_m  # geoloc-client --prior: one sigma for both
        with open(frame.image_path, "rb") as f:
            response = client.localize_frame(f.read(), flight_dir.camera, prior=gp)
    pose = geoloc_client.pose_to_dict(response.pose)
    check(pose["status"] == loc_cpp["status"], "localize_frame %s, C++ %s"
          % (pose["status"], loc_cpp["status"]))
    check(response.inliers == loc_cpp["inliers"], "localize_frame %d inliers, C++ %d"
          % (response.inliers, loc_cpp["inliers"]))
    if loc_cpp["status"] == "LOCALIZED" and "latitude_deg" in pose:
        p = loc_cpp["position"]
        # Both are full doubles (nlohmann-json prints round-trip digits): exact.
        check((pose["latitude_deg"], pose["longitude_deg"], pose["height_m"]) ==
              (p["latitude_deg"], p["longitude_deg"], p["height_m"]),
              "localize_frame position %r, C++ %r" % (pose, p))
    print("python map_info / localize_frame: %s, %d inliers, as C++" % (pose["status"],
                                                                       response.inliers))


def python_window(args, address, flight, reference_json):
    """The API's ack window: never more than `window` keyframes unacked, and the live poses
    bit-identical to fly.py's session with the default window 8."""
    import geoloc_client
    with geoloc_client.connect(address) as client:
        r = client.fly(flight, "interop-python-window", window=2)
    check(r.ok and r.all_persisted() and r.keyframes_sent == FRAMES,
          "window 2: %s %s, %d sent, persisted %s" % (r.code, r.details, r.keyframes_sent,
                                                       r.acks))
    check(1 <= r.max_unacked <= 2, "window 2: %d keyframes were unacked at once" % r.max_unacked)
    live = {str(s): geoloc_client.pose_to_dict(p) for s, p in r.live_poses.items()}
    check(live == load(reference_json)["live_poses"],
          "window 2: live poses differ from the window-8 session's")
    print("python window 2: at most %d unacked, live poses identical to window 8" % r.max_unacked)


def node_modules_dir(args):
    """npm ci of clients/node into the build tree (once per package-lock.json); skips when npm
    or the registry is not there."""
    node = os.environ.get("GEOLOC_NODE") or shutil.which("node")
    npm = os.environ.get("GEOLOC_NPM") or shutil.which("npm")
    if not node or not os.path.exists(node) or "NOTFOUND" in node:
        skip("node not found (Debian package nodejs, listed in scripts/debian-packages.txt)")
    if not npm or not os.path.exists(npm) or "NOTFOUND" in npm:
        skip("npm not found (Debian package npm, or the npm that comes with NodeSource's nodejs)")
    prefix = os.environ.get("GEOLOC_NODE_PREFIX") or os.path.join(args.data, "..", "node")
    src = os.path.join(args.source, "clients", "node")
    with open(os.path.join(src, "package-lock.json"), "rb") as f:
        lock_hash = hashlib.sha256(f.read()).hexdigest()
    stamp = os.path.join(prefix, "installed.sha256")
    modules = os.path.join(prefix, "node_modules")
    if os.path.exists(stamp) and open(stamp).read() == lock_hash and os.path.isdir(modules):
        return node, modules
    os.makedirs(prefix, exist_ok=True)
    for name in ("package.json", "package-lock.json"):
        shutil.copyfile(os.path.join(src, name), os.path.join(prefix, name))
    rc, out, err = run([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"], cwd=prefix,
                       timeout=240)
    if rc != 0:
        text = out + err
        if any(s in text for s in ("ENOTFOUND", "EAI_AGAIN", "ECONNREFUSED", "ETIMEDOUT",
                                   "ECONNRESET", "network", "proxy")):
            skip("npm ci could not reach the registry:\n" + text[-2000:])
        print("FAIL: npm ci in %s: exit %d\n%s" % (prefix, rc, text))
        sys.exit(1)
    with open(stamp, "w") as f:
        f.write(lock_hash)
    return node, modules


def mode_node_fly(args, work):
    node, modules = node_modules_dir(args)
    flight, map_path = fixture_paths(args, work)
    server = Server(args.bin, map_path, work)
    try:
        cpp = cpp_fly(args, flight, server.address, "interop-cpp", os.path.join(work, "cpp"))
        out_json = os.path.join(work, "node.json")
        rc, out, err = node_fly(args, node, modules, flight, server.address, "interop-node",
                                out_json)
        check(rc == 0, "fly.js exit %d:\n%s\n%s" % (rc, out, err))
        compare_with_cpp("node", cpp, load(out_json))
        # A second session from Python on the same server: Node and Python hold full doubles,
        # so their poses must be bit-identical (the server is deterministic, see the docstring).
        py_json = os.path.join(work, "python.json")
        rc, out, err = python_fly(args, flight, server.address, "interop-python", py_json,
                                  ["--quiet"])
        if check(rc == 0, "fly.py exit %d:\n%s\n%s" % (rc, out, err)):
            a, b = load(out_json), load(py_json)
            check(a["live_poses"] == b["live_poses"], "node and python live poses differ")
            check([p["status"] for p in a["poses"].values()] ==
                  [p["status"] for p in b["poses"].values()],
                  "node and python final statuses differ")
            same = sum(1 for s in a["poses"] if a["poses"][s] == b["poses"].get(s))
            print("node vs python: live poses bit-identical (%d seqs); final poses identical for "
                  "%d of %d" % (len(a["live_poses"]), same, len(a["poses"])))
    finally:
        server.stop()


def mode_error_path(args, work):
    flight, map_path = fixture_paths(args, work)
    # A copy of the flight whose 3rd frame is not a JPEG: the server answers an Error for that
    # seq, does not persist it, and goes on with the session.
    bad = os.path.join(work, "bad_flight")
    shutil.copytree(flight, bad)
    frames = sorted(os.listdir(os.path.join(bad, "frames")))
    with open(os.path.join(bad, "frames", frames[2]), "wb") as f:
        f.write(b"this is not a JPEG image" * 8)
    server = Server(args.bin, map_path, work)
    try:
        rc_cpp, log, summary, _, final = cpp_fly(args, bad, server.address, "interop-cpp-bad",
                                                 os.path.join(work, "cpp"))
        out_json = os.path.join(work, "python.json")
        rc_py, out, err = python_fly(args, bad, server.address, "interop-python-bad", out_json)
        py = load(out_json)
        check(rc_cpp == 1 and rc_py == 1, "exit codes C++ %d, Python %d: 1 expected (a keyframe "
              "not persisted)" % (rc_cpp, rc_py))
        check(len(summary["errors"]) == 1 and len(py["errors"]) == 1,
              "errors: C++ %s, Python %s (one expected)" % (summary["errors"], py["errors"]))
        if py["errors"]:
            e = py["errors"][0]
            as_cpp = "seq %d: %s: %s" % (e["seq"], e["code"], e["message"])
            check(e["seq"] == 3 and e["code"] == "INVALID_ARGUMENT",
                  "Python error %s: seq 3 INVALID_ARGUMENT expected" % e)
            check(summary["errors"][:1] == [as_cpp], "Python error %r, C++ %r"
                  % (as_cpp, summary["errors"]))
            print("non-JPEG keyframe: both got %r" % as_cpp)
        persisted_cpp = sorted(int(r["seq"]) for r in final.values() if r["persisted"] == "1")
        persisted_py = sorted(int(s) for s, p in py["acks"].items() if p)
        others = [s for s in range(1, FRAMES + 1) if s != 3]
        check(persisted_cpp == others and persisted_py == others,
              "persisted: C++ %s, Python %s, expected every seq but 3" % (persisted_cpp,
                                                                          persisted_py))
        check(summary["final_status"]["code"] == "OK" and py["final_status"]["code"] == "OK",
              "the session must go on after a bad keyframe: C++ %s, Python %s"
              % (summary["final_status"], py["final_status"]))
        stream_fatal(args, server.address)
    finally:
        server.stop()


def stream_fatal(args, address):
    """Violations that end the stream: the same gRPC status code and message from Python."""
    sys.path[:0] = args.python_path.split(":")
    import grpc
    import geoloc_client
    pb = geoloc_client.localization_pb2
    with geoloc_client.connect(address) as client:
        kf = pb.Keyframe(seq=1, timestamp_s=0.0, jpeg=b"not a jpeg")
        kf.vo_from_cam.rotation.w = 1.0
        try:
            for _ in client.localization.Fly(iter([pb.FlightMessage(keyframe=kf)]), timeout=30):
                pass
            got = {"keyframe-before-start": ("OK", "")}
        except grpc.RpcError as e:
            got = {"keyframe-before-start": (e.code().name, e.details())}
        start = pb.SessionStart(drone_id="python-probe")
        start.camera.fx_px, start.camera.fy_px = 500, 500
        r = client.fly_keyframes(start, [])
        got["bad-camera"] = (r.code.name, r.details)
    for case, (code, message) in got.items():
        out = must([args.probe, case, "--server", address], "interop_probe " + case)
        cpp_code, _, cpp_message = out.rstrip("\n").partition("\t")
        check(cpp_code != "OK", "C++ %s: the server accepted it" % case)
        check(code == cpp_code, "%s: Python %s, C++ %s" % (case, code, cpp_code))
        # The message prefix up to the first ':' (or all of it) is the contract; the whole
        # message is equal today as well.
        check(message.split(":")[0] == cpp_message.split(":")[0] and message == cpp_message,
              "%s: Python message %r, C++ %r" % (case, message, cpp_message))
        print("%s: Python and C++ both %s %r" % (case, code, message))


def main():
    parser = argparse.ArgumentParser()
    for flag in ("--bin", "--probe", "--python-path", "--source", "--data"):
        parser.add_argument(flag, required=True)
    parser.add_argument("mode", choices=["fixture", "python_fly", "node_fly", "error_path"])
    args = parser.parse_args()
    for tool in ("geoloc-server", "geoloc-client", "geoloc-map", "geoloc-sim"):
        if not os.path.exists(os.path.join(args.bin, tool)):
            print("FAIL: %s not built (cmake --build build --target interop_deps)" % tool)
            return 1
    if args.mode == "fixture":
        mode_fixture(args)
    else:
        try:
            import grpc  # noqa: F401
            import google.protobuf  # noqa: F401
            import yaml  # noqa: F401
        except ImportError as e:
            skip("%s lacks %s (Debian python3-grpcio, python3-protobuf, python3-yaml; "
                 "scripts/debian-packages.txt)" % (sys.executable, e.name))
        work = tempfile.mkdtemp(prefix="geoloc_interop_%s_" % args.mode)
        {"python_fly": mode_python_fly, "node_fly": mode_node_fly,
         "error_path": mode_error_path}[args.mode](args, work)
        if not failures:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print("work files kept in " + work)
    if failures:
        print("%d failures" % len(failures))
        return 1
    print("PASS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
