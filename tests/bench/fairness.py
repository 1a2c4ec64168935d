#!/usr/bin/python3
"""Fairness under load (issue 15 goals: "a flat-out session beside an honest one: the honest
one's p99 stays under 2x its solo figure"; "under the flood cases an honest drone keeps p99
pose latency <= 2x its unloaded figure").

One honest drone flies a simulated flight at 1 Hz (real 320x240 keyframes over a map with its
ortho tiles, so every pose runs the ortho registration) through geoloc-load, against a fresh
geoloc-server per case (2 workers, defaults otherwise, except admission.max_streams_per_peer 0:
every client here is 127.0.0.1), alone and beside:
  flat1     one session sending flat out (geoloc-load --rate-hz 0, window 8)
  flat50    50 such sessions
  unary     LocalizeFrame flood: 32 Python threads calling back to back
  idle      60 Fly streams that say nothing: 30 headers-only (reopened when the start timeout
            closes them) and 30 sessions silent after SessionStart
The attackers start 3 s before the honest drone and run until it is done. Per case: the honest
drone's pose latency p50 / p99 (send to first KeyframePose, its first WARMUP keyframes left out:
cold tile cache), the ratio of p99 to the solo p99, the share of its poses answered degraded
(engines skipped), and what the attackers got. Solo runs first and last (machine noise).

usage: fairness.py --bin BIN --build BUILD --source SRC --flight DIR --map MAP [--work DIR]
                   [--duration-s 45] [--warmup 5] [--cases solo,flat1,flat50,unary,idle,solo]
                   [--json FILE] [--server-arg=--FLAG=VALUE ...] [--server-bin PATH]
--server-bin runs another geoloc-server binary (e.g. a copy of the previous build, for a
before / after comparison on the same machine minutes apart).
Besides pose latency the honest drone's ack latency (stage 1: validate, persist) and pose - ack
(stage 2: waiting for its turn, fusion, engines) are reported, and the server's own stage
timings (GetServerStats: every session's, at the end of the case).
The flight and map: e.g. the interop fixture (build/tests/interop/data/{flight,map.sqlite},
made by ctest -R interop/fixture). Timings depend on what else the machine runs.
"""
import argparse
import csv
import importlib.util
import json
import os
import shutil
import statistics
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import hostile_inputs as hi  # noqa: E402


def percentile(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    k = max(0, min(len(v) - 1, int(round(q / 100.0 * len(v) + 0.5)) - 1))
    return v[k]


def load_run(args, server, out, drones, rate_hz, duration_s, prefix, extra=()):
    argv = [os.path.join(args.bin, "geoloc-load"), args.flight, "--server", server.address,
            "--server-pid", str(server.pid), "--drones", str(drones), "--rate-hz", str(rate_hz),
            "--duration-s", str(duration_s), "--ramp-up-s", "0", "--drone-id-prefix", prefix,
            "--drain-timeout-s", "30", "--out", out, "--no-plot"] + list(extra)
    return subprocess.Popen(argv, stdout=open(out + ".log", "w"), stderr=subprocess.STDOUT)


def honest_figures(out, warmup):
    rows = list(csv.DictReader(open(os.path.join(out, "keyframes.csv"))))
    rows = [r for r in rows if int(r["seq"]) > warmup]
    lat = [float(r["pose_ms"]) for r in rows if r["pose_ms"] not in ("", "nan")]

    def number(r, key):
        try:
            v = float(r[key])
        except (KeyError, ValueError):
            return None
        return v if v >= 0 else None
    ack = [number(r, "ack_ms") for r in rows]
    ack = [a for a in ack if a is not None]
    stage2 = [number(r, "pose_ms") - number(r, "ack_ms") for r in rows
              if number(r, "pose_ms") is not None and number(r, "ack_ms") is not None]
    degraded = sum(1 for r in rows if "server overloaded" in r.get("pose_reason", ""))
    localized = sum(1 for r in rows if r.get("pose_status") == "LOCALIZED")
    summary = json.load(open(os.path.join(out, "summary.json")))
    return {"n": len(lat), "p50_ms": percentile(lat, 50), "p99_ms": percentile(lat, 99),
            "max_ms": max(lat) if lat else float("nan"), "degraded": degraded,
            "ack_p50_ms": percentile(ack, 50), "ack_p99_ms": percentile(ack, 99),
            "after_ack_p50_ms": percentile(stage2, 50), "after_ack_p99_ms": percentile(stage2, 99),
            "localized": localized, "keyframes": len(rows),
            "lost": summary.get("totals", {}).get("keyframes_lost"),
            "accept_ms": summary.get("session_accept_ms", {}).get("p50")}


class UnaryFlood:
    def __init__(self, pb, stub, flight, threads=32):
        self.stop = threading.Event()
        self.codes = {}
        self.lock = threading.Lock()
        frames = flight.frames
        requests = []
        for f in frames:
            kf = f.load()
            r = pb.LocalizeFrameRequest(camera=flight.camera, jpeg=kf.jpeg)
            r.prior.CopyFrom(kf.gnss)
            requests.append(r)
        self.threads = [threading.Thread(target=self._run, args=(stub, requests, i), daemon=True)
                        for i in range(threads)]

    def _run(self, stub, requests, i):
        import grpc
        n = i
        while not self.stop.is_set():
            try:
                stub.LocalizeFrame(requests[n % len(requests)], timeout=30)
                code = "OK"
            except grpc.RpcError as e:
                code = e.code().name
            n += 1
            with self.lock:
                self.codes[code] = self.codes.get(code, 0) + 1

    def start(self):
        for t in self.threads:
            t.start()

    def finish(self):
        self.stop.set()
        for t in self.threads:
            t.join(35)
        return dict(self.codes)


class IdleStreams:
    """`headers` streams that never send (reopened when closed) + `sessions` silent sessions."""

    def __init__(self, pb, cpb, stub, headers=30, sessions=30):
        self.pb, self.cpb, self.stub = pb, cpb, stub
        self.stop = threading.Event()
        self.closed = {}
        self.n_headers, self.n_sessions = headers, sessions
        self.threads = []
        self.lock = threading.Lock()

    def _keep(self, kind, i):
        while not self.stop.is_set():
            s = hi.FlyStream(self.stub, timeout=600)
            if kind == "session":
                cam = self.cpb.CameraIntrinsics(width_px=320, height_px=240, fx_px=300, fy_px=300,
                                                cx_px=160, cy_px=120)
                s.send(self.pb.FlightMessage(start=self.pb.SessionStart(
                    drone_id="idle-%d" % i, camera=cam)))
            while not self.stop.is_set() and s.code is None:
                s.wait(lambda: s.code is not None, 0.5)
            if s.code is not None:
                with self.lock:
                    key = "%s %s" % (kind, s.code.name)
                    self.closed[key] = self.closed.get(key, 0) + 1
            s.cancel()
            s.close()

    def start(self):
        for i in range(self.n_headers):
            self.threads.append(threading.Thread(target=self._keep, args=("headers", i), daemon=True))
        for i in range(self.n_sessions):
            self.threads.append(threading.Thread(target=self._keep, args=("session", i), daemon=True))
        for t in self.threads:
            t.start()
            time.sleep(0.01)

    def finish(self):
        self.stop.set()
        for t in self.threads:
            t.join(5)
        return dict(self.closed)


def server_stages(mpb, mpbg, channel):
    """The server's stage timings (all sessions) and counters, from GetServerStats."""
    try:
        st = mpbg.MapServiceStub(channel).GetServerStats(mpb.GetServerStatsRequest(), timeout=10)
    except Exception as e:  # noqa: BLE001 (a stats failure must not lose the case's figures)
        return {"error": str(e)}
    keep = ("queue_wait", "validate", "store", "fusion", "engines", "keyframe_total",
            "localize_frame")
    out = {t.stage: {"n": t.count, "p50": round(t.p50_ms), "p99": round(t.p99_ms)}
           for t in st.stages if t.stage in keep}
    out["degraded"] = st.keyframes_degraded
    out["processed"] = st.keyframes_processed
    return out


def run_case(args, case, work, modules):
    pb, pbg, cpb, flight_dir, mpb, mpbg = modules
    import grpc
    case_dir = os.path.join(work, case)
    shutil.rmtree(case_dir, ignore_errors=True)
    os.makedirs(case_dir)
    map_path = os.path.join(case_dir, "map.sqlite")
    shutil.copyfile(args.map, map_path)
    server_dir = args.bin
    if args.server_bin:
        # hi.Server runs BIN/geoloc-server: a folder holding a link to the chosen binary.
        server_dir = os.path.join(case_dir, "server-bin")
        os.makedirs(server_dir, exist_ok=True)
        os.symlink(os.path.abspath(args.server_bin), os.path.join(server_dir, "geoloc-server"))
    server = hi.Server(server_dir, map_path, case_dir, ["--threads", "2",
                                                      "--admission-max-streams-per-peer", "0"] +
                       list(args.server_arg))
    attack, attack_proc, attacker = None, None, {}
    try:
        channel = grpc.insecure_channel(server.address, options=[
            ("grpc.max_send_message_length", 64 << 20), ("grpc.max_receive_message_length", 64 << 20)])
        grpc.channel_ready_future(channel).result(timeout=10)
        stub = pbg.LocalizationStub(channel)
        total_s = args.duration_s + 8
        if case in ("flat1", "flat50"):
            attack_proc = load_run(args, server, os.path.join(case_dir, "attacker"),
                                   1 if case == "flat1" else 50, 0, total_s, "flat",
                                   ["--max-unacked", "8"])
        elif case == "unary":
            attack = UnaryFlood(pb, stub, flight_dir)
            attack.start()
        elif case == "idle":
            attack = IdleStreams(pb, cpb, stub)
            attack.start()
        if case != "solo":
            time.sleep(3)
        cpu0, t0 = hi.cpu_ms(server.pid), time.monotonic()
        honest_out = os.path.join(case_dir, "honest")
        honest = load_run(args, server, honest_out, 1, 1, args.duration_s, "honest")
        honest.wait()
        cpu = (hi.cpu_ms(server.pid) - cpu0) / (time.monotonic() - t0) / 10.0
        if attack is not None:
            attacker = attack.finish()
        if attack_proc is not None:
            attack_proc.wait()
            s = json.load(open(os.path.join(case_dir, "attacker", "summary.json")))
            per = [d.get("acked", 0) for d in s.get("drones", [])] if isinstance(
                s.get("drones"), list) else []
            attacker = {"acked": s["totals"].get("keyframes_acked"),
                        "sent": s["totals"].get("keyframes_sent"),
                        "lost": s["totals"].get("keyframes_lost"),
                        "engines_skipped": s["totals"].get("poses_engines_skipped"),
                        "sessions_with_acks": sum(1 for a in per if a), "sessions": len(per),
                        "errors_by_code": s.get("errors_by_code")}
        fig = honest_figures(honest_out, args.warmup)
        fig["server_cpu_percent"] = cpu
        fig["server_stages"] = server_stages(mpb, mpbg, channel)
        fig["attacker"] = attacker
        channel.close()
        return fig
    finally:
        if attack is not None:
            attack.stop.set()
        if attack_proc is not None and attack_proc.poll() is None:
            attack_proc.kill()
        server.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--build", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--flight", required=True)
    ap.add_argument("--map", required=True)
    ap.add_argument("--work", default="/tmp/geoloc-fairness")
    ap.add_argument("--duration-s", type=float, default=45)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--cases", default="solo,flat1,flat50,unary,idle,solo")
    ap.add_argument("--json", default="")
    ap.add_argument("--server-bin", default="",
                    help="geoloc-server binary to run instead of BIN/geoloc-server")
    ap.add_argument("--server-arg", action="append", default=[],
                    help="extra geoloc-server flag, repeatable (--server-arg=--threads=4)")
    args = ap.parse_args()
    if importlib.util.find_spec("grpc") is None:
        print("SKIPPED: python3-grpcio missing (run with Debian's /usr/bin/python3)")
        return 77
    hi.python_path(args.build, args.source)
    from geoloc.v1 import localization_pb2 as pb, localization_pb2_grpc as pbg, common_pb2 as cpb
    from geoloc.v1 import map_pb2 as mpb, map_pb2_grpc as mpbg
    import geoloc_client
    flight_dir = geoloc_client.read_flight_directory(args.flight)
    os.makedirs(args.work, exist_ok=True)
    results = []
    for i, case in enumerate(args.cases.split(",")):
        print("== %s (%s)" % (case, time.strftime("%H:%M:%S")), flush=True)
        fig = run_case(args, case, os.path.join(args.work, "%d" % i),
                       (pb, pbg, cpb, flight_dir, mpb, mpbg))
        fig["case"] = case
        results.append(fig)
        print(json.dumps(fig), flush=True)
    solos = [r["p99_ms"] for r in results if r["case"] == "solo"]
    solo_p99 = statistics.mean(solos) if solos else float("nan")
    print("\nsolo p99 %.0f ms (mean of %d solo runs: %s)" % (
        solo_p99, len(solos), ", ".join("%.0f" % s for s in solos)))
    print("| case | honest pose p50 ms | p99 ms | p99 / solo p99 | ack p50 / p99 ms | "
          "pose - ack p50 / p99 ms | degraded | LOCALIZED | server CPU % | attackers |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        r["ratio_to_solo"] = r["p99_ms"] / solo_p99 if solo_p99 else float("nan")
        print("| %s | %.0f | %.0f | %.2f | %.0f / %.0f | %.0f / %.0f | %d/%d | %d/%d | %.0f | %s |" % (
            r["case"], r["p50_ms"], r["p99_ms"], r["ratio_to_solo"], r["ack_p50_ms"],
            r["ack_p99_ms"], r["after_ack_p50_ms"], r["after_ack_p99_ms"], r["degraded"],
            r["keyframes"],
            r["localized"], r["keyframes"], r["server_cpu_percent"],
            json.dumps(r["attacker"]).replace("|", "/") if r["attacker"] else "-"))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"solo_p99_ms": solo_p99, "cases": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
