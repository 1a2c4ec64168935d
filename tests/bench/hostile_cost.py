#!/usr/bin/python3
"""What refusing a hostile input costs the server (issue 15 goal: "every case answered with a
clear status in under 100 ms of server CPU, or served").

Starts the real geoloc-server on loopback (an empty map, bearer tokens on, 2 workers, start
timeout 2 s, idle timeout 3 s, 32 streams per peer), then for each case of the issue's list
builds the input first, and then, with the server otherwise idle, sends it and records the gRPC
status (or the in-stream Error) with its message, and the server's CPU time for the case: the
change of utime + stime in /proc/PID/stat from before sending until the server is quiet again,
less the idle rate measured at start-up times the case's wall time. Each case runs --tries
times (the median is reported and checked); the timeout cases once.

usage: hostile_cost.py --bin BUILD/bin --build BUILD --source SRC [--work DIR] [--tries 3]
                       [--only REGEX] [--json FILE] [--check] [--max-cpu-ms 100]
--check: exit 1 unless every case got its expected status and cost under --max-cpu-ms (cases
marked "served" are checked for being served, their cost is reported only). Exit 77 when
python3-grpcio is missing.
"""
import argparse
import json
import os
import re
import shutil
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import hostile_inputs as hi  # noqa: E402

ORIGIN = (47.3769, 8.5417, 450.0)


class Ctx:
    def __init__(self, grpc, pb, mpb, lstub, mstub, tokens):
        self.grpc, self.pb, self.mpb = grpc, pb, mpb
        self.stub, self.map_stub = lstub, mstub
        self.tokens = tokens
        self.counter = 0
        from geoloc.v1 import common_pb2
        self.cpb = common_pb2

    def md(self, who):
        return (("authorization", "Bearer " + self.tokens[who]),) if who else ()

    def drone(self, prefix="hostile"):
        self.counter += 1
        return "%s-%d" % (prefix, self.counter)

    def camera(self, w=320, h=240):
        return self.cpb.CameraIntrinsics(width_px=w, height_px=h, fx_px=0.9 * w, fy_px=0.9 * w,
                                        cx_px=w / 2.0, cy_px=h / 2.0)

    def start(self, drone, camera=None, token=""):
        return self.pb.FlightMessage(start=self.pb.SessionStart(
            drone_id=drone, camera=camera or self.camera(), resume_token=token))

    def keyframe(self, seq, jpeg):
        pb = self.pb
        k = pb.Keyframe(seq=seq, timestamp_s=float(seq), jpeg=jpeg)
        k.vo_from_cam.rotation.w = 1.0
        k.vo_from_cam.translation.x = float(seq)
        k.gnss.position.latitude_deg, k.gnss.position.longitude_deg = ORIGIN[0], ORIGIN[1]
        k.gnss.position.height_m = ORIGIN[2] + 100
        k.gnss.horizontal_sigma_m, k.gnss.vertical_sigma_m = 5.0, 8.0
        return k


def code_name(code):
    return code.name if code is not None else "NO_STATUS"


def short(text, n=110):
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[:n - 3] + "..."


# ------------------------------------------------------------------ case bodies
# Each prepare_* builds the input (not measured) and returns run() -> (status, message).


def session_start_case(ctx, who, start_message, metadata_who=None):
    def run():
        s = hi.FlyStream(ctx.stub, ctx.md(metadata_who if metadata_who is not None else who))
        s.send(start_message)
        i, u = s.next_update({"accepted"}, timeout=10)
        if u is not None:
            s.send(ctx.pb.FlightMessage(end=ctx.pb.SessionEnd()))
            s.close()
            s.finished(10)
            return "accepted", "SessionAccepted %s" % u.accepted.session_id
        s.close()
        s.finished(10)
        return code_name(s.code), s.details
    return run


def keyframe_case(ctx, keyframe, camera=None, who="hostile"):
    """A session (start accepted) that sends `keyframe`: its Error, or 'served' when acked."""
    def run():
        s = hi.FlyStream(ctx.stub, ctx.md(who))
        s.send(ctx.start(ctx.drone(who), camera))
        _, u = s.next_update({"accepted"}, timeout=10)
        if u is None:
            s.close()
            s.finished(10)
            return "start " + code_name(s.code), s.details
        s.send(ctx.pb.FlightMessage(keyframe=keyframe))
        _, u = s.next_update({"error", "pose"}, timeout=60)
        s.send(ctx.pb.FlightMessage(end=ctx.pb.SessionEnd()))
        s.close()
        s.finished(60)
        if u is None:
            return code_name(s.code), s.details
        if u.WhichOneof("msg") == "error":
            return "Error " + u.error.code, u.error.message
        acks = [x.ack for x in s.updates if x.WhichOneof("msg") == "ack"]
        return "served", "ack persisted=%s, pose %s" % (
            acks[0].persisted if acks else None, ctx.pb.PoseStatus.Name(u.pose.status))
    return run


def prepare_jpeg_case(ctx, jpeg, camera):
    return keyframe_case(ctx, ctx.keyframe(1, jpeg), camera)


def prepare_detections(ctx, n, class_name="car", box=(10.0, 10.0, 50.0, 50.0)):
    k = ctx.keyframe(1, hi.baseline_jpeg(320, 240))
    for i in range(n):
        d = k.detections.add(track_id=i + 1, class_name=class_name, score=0.9)
        d.x_min_px, d.y_min_px, d.x_max_px, d.y_max_px = box
    return keyframe_case(ctx, k)


def prepare_mutated(ctx, mutate):
    k = ctx.keyframe(1, hi.baseline_jpeg(320, 240))
    mutate(k)
    return keyframe_case(ctx, k)


def prepare_keyframe_before_start(ctx):
    k = ctx.keyframe(1, hi.baseline_jpeg(320, 240))

    def run():
        s = hi.FlyStream(ctx.stub, ctx.md("hostile"))
        s.send(ctx.pb.FlightMessage(keyframe=k))
        s.close()
        s.finished(10)
        return code_name(s.code), s.details
    return run


def prepare_oversized_message(ctx):
    k = ctx.keyframe(1, b"\xff\xd8" + b"\x00" * (17 << 20) + b"\xff\xd9")
    return keyframe_case(ctx, k)


def prepare_headers_only(ctx, n):
    """n Fly streams that send headers and nothing else (valid token)."""
    def run():
        streams = [hi.FlyStream(ctx.stub, ctx.md("hostile"), timeout=30) for _ in range(n)]
        for s in streams:
            s.finished(20)
        for s in streams:
            s.close()
        codes = {}
        for s in streams:
            codes[code_name(s.code)] = codes.get(code_name(s.code), 0) + 1
        status = ", ".join("%dx %s" % (v, k) for k, v in sorted(codes.items()))
        return status, streams[0].details if n == 1 else "; ".join(sorted(
            {short(s.details, 70) for s in streams}))
    return run


def prepare_idle_session(ctx):
    def run():
        s = hi.FlyStream(ctx.stub, ctx.md("hostile"), timeout=30)
        s.send(ctx.start(ctx.drone()))
        s.next_update({"accepted"}, timeout=10)
        s.finished(20)
        s.close()
        return code_name(s.code), s.details
    return run


def prepare_second_writer(ctx):
    """The owner's session is live (accepted, keyframe 1 stored, stream open); a second stream
    resumes it with the owner's token and drone id."""
    victim = ctx.drone("victim")
    owner = hi.FlyStream(ctx.stub, ctx.md("victim"), timeout=60)
    owner.send(ctx.start(victim))
    _, accepted = owner.next_update({"accepted"}, timeout=10)
    owner.send(ctx.pb.FlightMessage(keyframe=ctx.keyframe(1, hi.baseline_jpeg(320, 240))))
    owner.next_update({"pose", "error"}, timeout=30)
    token = accepted.accepted.resume_token
    run_attack = session_start_case(ctx, "victim", ctx.start(victim, token=token))

    def run():
        status = run_attack()
        return status

    run.cleanup = lambda: (owner.send(ctx.pb.FlightMessage(end=ctx.pb.SessionEnd())),
                           owner.close(), owner.finished(20))
    return run


def prepare_resume_ended(ctx):
    drone = ctx.drone("victim")
    s = hi.FlyStream(ctx.stub, ctx.md("victim"))
    s.send(ctx.start(drone))
    _, accepted = s.next_update({"accepted"}, timeout=10)
    s.send(ctx.pb.FlightMessage(end=ctx.pb.SessionEnd()))
    s.close()
    s.finished(20)
    return session_start_case(ctx, "victim", ctx.start(drone, token=accepted.accepted.resume_token))


def prepare_resume_other_drone(ctx):
    """The attacker (drone 'hostile', its own valid bearer token) gives the victim's live resume
    token with its own drone id."""
    drone = ctx.drone("victim")
    s = hi.FlyStream(ctx.stub, ctx.md("victim"))
    s.send(ctx.start(drone))
    _, accepted = s.next_update({"accepted"}, timeout=10)
    s.send(ctx.pb.FlightMessage(end=ctx.pb.SessionEnd()))
    s.close()
    s.finished(20)
    # the victim's session ended above; the token still belongs to the victim's drone id
    return session_start_case(ctx, "hostile", ctx.start(ctx.drone("hostile"),
                                                        token=accepted.accepted.resume_token))


def prepare_localize(ctx, request, who="hostile"):
    def run():
        try:
            r = ctx.stub.LocalizeFrame(request, metadata=ctx.md(who), timeout=30)
            return "served", "LocalizeFrame %s" % ctx.pb.PoseStatus.Name(r.pose.status)
        except ctx.grpc.RpcError as e:
            return code_name(e.code()), e.details()
    return run


def honest_localize_request(ctx):
    request = ctx.pb.LocalizeFrameRequest(camera=ctx.camera(), jpeg=hi.baseline_jpeg(320, 240))
    request.prior.position.latitude_deg, request.prior.position.longitude_deg = ORIGIN[:2]
    request.prior.position.height_m = ORIGIN[2] + 100
    request.prior.horizontal_sigma_m = request.prior.vertical_sigma_m = 10.0
    return request


def prepare_unary_flood(ctx, n):
    request = honest_localize_request(ctx)

    def run():
        futures = [ctx.stub.LocalizeFrame.future(request, metadata=ctx.md("hostile"), timeout=30)
                   for _ in range(n)]
        codes, retry = {}, 0
        for f in futures:
            try:
                f.result()
                c = "OK"
            except ctx.grpc.RpcError as e:
                c = code_name(e.code())
                if any(k == "retry-after-ms" for k, _ in (e.trailing_metadata() or ())):
                    retry += 1
            codes[c] = codes.get(c, 0) + 1
        status = ", ".join("%dx %s" % (v, k) for k, v in sorted(codes.items()))
        return status, "%d of %d refusals carried retry-after-ms" % (
            retry, codes.get("RESOURCE_EXHAUSTED", 0))
    run.calls = n
    return run


def prepare_stats(ctx, who):
    def run():
        try:
            ctx.map_stub.GetServerStats(ctx.mpb.GetServerStatsRequest(), metadata=ctx.md(who),
                                        timeout=10)
            return "OK", ""
        except ctx.grpc.RpcError as e:
            return code_name(e.code()), e.details()
    return run


def prepare_raw_metadata(ctx, metadata, drone=None):
    def run():
        s = hi.FlyStream(ctx.stub, metadata)
        s.send(ctx.start(drone or ctx.drone()))
        s.close()
        s.finished(10)
        return code_name(s.code), s.details
    return run


def cases(ctx):
    """(name, expected status regex, prepare) in the order of the issue's list."""
    pb = ctx.pb
    cam640 = ctx.camera(640, 480)
    inf, nan = float("inf"), float("nan")

    def set_box(k, x_max):
        d = k.detections.add(track_id=1, class_name="car", score=0.5)
        d.x_min_px, d.y_min_px, d.x_max_px, d.y_max_px = 1.0, 1.0, x_max, 9.0

    def alt(k, baro=None, agl=None):
        if baro is not None:
            k.altitude.has_barometric, k.altitude.barometric_height_m = True, baro
        if agl is not None:
            k.altitude.has_agl, k.altitude.agl_m = True, agl

    lf_bad = pb.LocalizeFrameRequest(camera=cam640, jpeg=hi.progressive_jpeg(640, 480, 4000,
                                                                            1_300_000))
    lf_big = pb.LocalizeFrameRequest(camera=ctx.cpb.CameraIntrinsics(
        width_px=16384, height_px=16384, fx_px=9000, fy_px=9000, cx_px=8192, cy_px=8192),
        jpeg=hi.baseline_jpeg(320, 240))
    return [
        ("progressive JPEG 1.3 MB, 4000 scans, 640x480", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_jpeg_case(ctx, hi.progressive_jpeg(640, 480, 4000, 1_300_000), cam640)),
        ("progressive JPEG 6.3 MB, 20000 scans, 640x480", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_jpeg_case(ctx, hi.progressive_jpeg(640, 480, 20000, 6_300_000), cam640)),
        ("progressive JPEG 6.3 MB, 16 scans (at the limit), 640x480", r"^(served|Error \w+)$",
         lambda: prepare_jpeg_case(ctx, hi.progressive_jpeg(640, 480, 16, 6_300_000), cam640)),
        ("baseline JPEG 6.3 MB (COM padding), 640x480", r"^served$",
         lambda: prepare_jpeg_case(ctx, hi.baseline_jpeg(640, 480, 6_300_000), cam640)),
        ("JPEG 9 MB (over limits.max_image_bytes)", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_jpeg_case(ctx, hi.baseline_jpeg(640, 480, 9_000_000), cam640)),
        ("tiny JPEG whose header says 16384x16384", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_jpeg_case(ctx, hi.baseline_jpeg(16384, 16384)[:4096] + b"\xff\xd9",
                                   None)),
        ("not a JPEG (64 KiB of noise)", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_jpeg_case(ctx, os.urandom(65536), None)),
        ("message of 17 MiB (over max_message_mib)", r"^RESOURCE_EXHAUSTED$",
         lambda: prepare_oversized_message(ctx)),
        ("camera 16384x16384 in SessionStart", r"^INVALID_ARGUMENT$",
         lambda: session_start_case(ctx, "hostile", ctx.start(ctx.drone(), ctx.cpb.CameraIntrinsics(
             width_px=16384, height_px=16384, fx_px=9000, fy_px=9000, cx_px=8192, cy_px=8192)))),
        ("LocalizeFrame camera 16384x16384", r"^INVALID_ARGUMENT$",
         lambda: prepare_localize(ctx, lf_big)),
        ("LocalizeFrame progressive JPEG 1.3 MB, 4000 scans", r"^INVALID_ARGUMENT$",
         lambda: prepare_localize(ctx, lf_bad)),
        ("100,000 detections in one keyframe", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_detections(ctx, 100_000)),
        ("1 MiB class name", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_detections(ctx, 1, class_name="c" * (1 << 20))),
        ("detection box x_max = +inf", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: set_box(k, inf))),
        ("detection box x_max = -inf", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: set_box(k, -inf))),
        ("barometric altitude +inf", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: alt(k, baro=inf))),
        ("AGL altitude -inf", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: alt(k, agl=-inf))),
        ("AGL +inf in an absent field (has_agl false)", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: setattr(k.altitude, "agl_m", inf))),
        ("GNSS height +inf", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: setattr(k.gnss.position, "height_m", inf))),
        ("vo_from_cam translation NaN", r"^Error INVALID_ARGUMENT$",
         lambda: prepare_mutated(ctx, lambda k: setattr(k.vo_from_cam.translation, "y", nan))),
        ("drone id of 1 MiB", r"^INVALID_ARGUMENT$",
         lambda: session_start_case(ctx, "admin", ctx.start("d" * (1 << 20)))),
        ("drone id with terminal escapes", r"^INVALID_ARGUMENT$",
         lambda: session_start_case(ctx, "admin", ctx.start("evil\x1b[2J\ndrone"))),
        ("keyframe before SessionStart", r"^(INVALID_ARGUMENT|FAILED_PRECONDITION)$",
         lambda: prepare_keyframe_before_start(ctx)),
        ("headers-only stream (no SessionStart)", r"^1x DEADLINE_EXCEEDED$",
         lambda: prepare_headers_only(ctx, 1)),
        ("40 headers-only streams from one peer", r"^32x DEADLINE_EXCEEDED, 8x RESOURCE_EXHAUSTED$",
         lambda: prepare_headers_only(ctx, 40)),
        ("idle session (SessionStart, then silence)", r"^DEADLINE_EXCEEDED$",
         lambda: prepare_idle_session(ctx)),
        ("second writer on a live session", r"^ABORTED$", lambda: prepare_second_writer(ctx)),
        ("resume of an ended session", r"^FAILED_PRECONDITION$", lambda: prepare_resume_ended(ctx)),
        ("resume with another drone's token", r"^PERMISSION_DENIED$",
         lambda: prepare_resume_other_drone(ctx)),
        ("resume with an unknown token", r"^NOT_FOUND$",
         lambda: session_start_case(ctx, "hostile", ctx.start(ctx.drone(), token="f" * 32))),
        ("one LocalizeFrame (the flood's request, alone)", r"^(served|NOT_FOUND)$",
         lambda: prepare_localize(ctx, honest_localize_request(ctx))),
        ("unary flood: 300 concurrent LocalizeFrame", r"^(\d+x (OK|NOT_FOUND), )*\d+x RESOURCE_EXHAUSTED$",
         lambda: prepare_unary_flood(ctx, 300)),
        ("Fly without a bearer token", r"^UNAUTHENTICATED$",
         lambda: prepare_raw_metadata(ctx, ())),
        ("Fly with an unknown bearer token", r"^UNAUTHENTICATED$",
         lambda: prepare_raw_metadata(ctx, (("authorization", "Bearer " + "0" * 40),))),
        ("Fly with a malformed authorization", r"^UNAUTHENTICATED$",
         lambda: prepare_raw_metadata(ctx, (("authorization", "Basic Zm9vOmJhcg=="),))),
        ("drone token flying as another drone", r"^PERMISSION_DENIED$",
         lambda: prepare_raw_metadata(ctx, ctx.md("hostile"), drone="victim-x")),
        ("LocalizeFrame without a token", r"^UNAUTHENTICATED$",
         lambda: prepare_localize(ctx, pb.LocalizeFrameRequest(
             camera=ctx.camera(), jpeg=hi.baseline_jpeg(320, 240)), who=None)),
        ("GetServerStats with a drone token", r"^PERMISSION_DENIED$",
         lambda: prepare_stats(ctx, "hostile")),
    ]


TIMEOUT_CASES = ("headers-only", "idle session")


# ------------------------------------------------------------------ measurement


def wait_quiet(pid, quiet_s=0.2, max_s=8.0):
    """Until the server's CPU ticks stop changing for quiet_s (or max_s)."""
    deadline = time.monotonic() + max_s
    last, since = hi.cpu_ticks(pid), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.05)
        now = hi.cpu_ticks(pid)
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return
    return


class Clock:
    """The server's CPU time two ways: /proc/PID/stat utime + stime (clock ticks, 10 ms) and
    the server's own getrusage(RUSAGE_SELF) through MapService.GetServerStats (microseconds;
    the admin token), less what one GetServerStats call costs (calibrated at start)."""

    def __init__(self, ctx, pid):
        self.ctx, self.pid = ctx, pid
        self.stats_call_ms = 0.0
        wait_quiet(pid)
        samples = [self.rusage_ms() for _ in range(21)]
        self.stats_call_ms = statistics.median(b - a for a, b in zip(samples, samples[1:]))

    def rusage_ms(self):
        s = self.ctx.map_stub.GetServerStats(self.ctx.mpb.GetServerStatsRequest(),
                                             metadata=self.ctx.md("admin"), timeout=10)
        return (s.cpu_user_s + s.cpu_system_s) * 1000.0 - self.stats_call_ms

    def now(self):
        return time.monotonic(), hi.cpu_ms(self.pid), self.rusage_ms()


def idle_rates(clock, seconds=2.0):
    wait_quiet(clock.pid)
    t0, p0, r0 = clock.now()
    time.sleep(seconds)
    t1, p1, r1 = clock.now()
    return (p1 - p0) / (t1 - t0), (r1 - r0) / (t1 - t0)


def measure(clock, run, idle):
    """-> status, message, CPU ms by /proc, CPU ms by getrusage, wall s (idle rates removed)."""
    wait_quiet(clock.pid)
    t0, p0, r0 = clock.now()
    status, message = run()
    wait_quiet(clock.pid)
    t1, p1, r1 = clock.now()
    wall = t1 - t0
    return (status, message, max(0.0, p1 - p0 - idle[0] * wall),
            max(0.0, r1 - r0 - idle[1] * wall), wall)


def main():
    global ORIGIN
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", required=True)
    ap.add_argument("--build", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--work", default="")
    ap.add_argument("--tries", type=int, default=3)
    ap.add_argument("--map", default="", help="serve a copy of this map (default: an empty one); "
                    "keyframes' GNSS priors are then 100 m above its ENU origin")
    ap.add_argument("--only", default="")
    ap.add_argument("--json", default="")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--max-cpu-ms", type=float, default=100.0)
    args = ap.parse_args()
    try:
        import grpc  # noqa: F401
    except ImportError:
        print("SKIPPED: python3-grpcio missing (run with Debian's /usr/bin/python3)")
        return 77
    hi.python_path(args.build, args.source)
    from geoloc.v1 import localization_pb2 as pb, localization_pb2_grpc as pbg
    from geoloc.v1 import map_pb2 as mpb, map_pb2_grpc as mpbg
    for tool in ("geoloc-server", "geoloc-map"):
        if not os.path.exists(os.path.join(args.bin, tool)):
            print("FAIL: %s missing in %s (build it first)" % (tool, args.bin))
            return 1

    work = args.work or tempfile.mkdtemp(prefix="hostile_cost_")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    map_path = os.path.join(work, "map.sqlite")
    if args.map:
        shutil.copyfile(args.map, map_path)
    else:
        hi.make_map(args.bin, map_path, ORIGIN)
    tokens = {"hostile": "hostile-token-%d" % os.getpid(), "victim": "victim-token-%d" % os.getpid(),
              "admin": "admin-token-%d" % os.getpid()}
    tokens_csv = os.path.join(work, "tokens.csv")
    with open(tokens_csv, "w") as f:
        f.write("drone_id,role,token_sha256\n")
        f.write("hostile,drone,%s\n" % hi.sha256_hex(tokens["hostile"]))
        f.write("victim,drone,%s\n" % hi.sha256_hex(tokens["victim"]))
        f.write("ops,admin,%s\n" % hi.sha256_hex(tokens["admin"]))
    server = hi.Server(args.bin, map_path, work, [
        "--threads", "2", "--auth-tokens", tokens_csv, "--log-level", "warning",
        "--admission-start-timeout-s", "2", "--admission-idle-timeout-s", "3",
        "--admission-max-streams-per-peer", "32", "--admission-max-unary-inflight", "8"])
    results = []
    failures = []
    try:
        options = [("grpc.max_send_message_length", 64 << 20),
                   ("grpc.max_receive_message_length", 64 << 20)]
        channel = grpc.insecure_channel(server.address, options=options)
        grpc.channel_ready_future(channel).result(timeout=10)
        ctx = Ctx(grpc, pb, mpb, pbg.LocalizationStub(channel), mpbg.MapServiceStub(channel), tokens)
        o = ctx.map_stub.GetMapInfo(mpb.GetMapInfoRequest(), metadata=ctx.md("admin"),
                                    timeout=10).enu_origin
        ORIGIN = (o.latitude_deg, o.longitude_deg, o.height_m)
        # Drone ids: the tokens map a drone id each; the cases fly as "hostile" / "victim"
        # (admin may fly as any id).
        ctx.drone = lambda prefix="hostile": prefix
        clock = Clock(ctx, server.pid)
        idle = idle_rates(clock)
        print("server pid %d at %s, idle %.2f ms CPU/s (/proc) %.2f (getrusage), a stats call "
              "%.2f ms, RSS %.0f MiB" % (server.pid, server.address, idle[0], idle[1],
                                         clock.stats_call_ms, hi.rss_mib(server.pid)), flush=True)
        for name, expected, prepare in cases(ctx):
            if args.only and not re.search(args.only, name):
                continue
            tries = 1 if any(t in name for t in TIMEOUT_CASES) else max(1, args.tries)
            costs, proc_costs, walls, statuses, message, calls = [], [], [], [], "", 1
            for _ in range(tries):
                run = prepare()
                calls = getattr(run, "calls", 1)
                status, message, proc_cost, cost, wall = measure(clock, run, idle)
                if hasattr(run, "cleanup"):
                    run.cleanup()
                costs.append(cost)
                proc_costs.append(proc_cost)
                walls.append(wall)
                statuses.append(status)
            cost = statistics.median(costs)
            proc_cost = statistics.median(proc_costs)
            served = expected == r"^served$" or statuses[0] == "served"
            ok_status = all(re.match(expected, s) for s in statuses)
            # Checked on both clocks: the ticks of /proc and the server's getrusage.
            ok_cost = served or max(cost, proc_cost) / calls < args.max_cpu_ms
            row = {"case": name, "status": statuses[-1], "message": message,
                   "cpu_ms_median": round(cost, 1), "cpu_ms_tries": [round(c, 1) for c in costs],
                   "cpu_ms_proc_median": round(proc_cost, 1),
                   "cpu_ms_proc_tries": [round(c, 1) for c in proc_costs], "calls": calls, "cpu_ms_per_call": round(cost / calls, 2),
                   "wall_s": round(statistics.median(walls), 2), "expected": expected,
                   "ok": ok_status and ok_cost}
            m = re.match(r"^(?:(\d+)x (?:OK|NOT_FOUND), )?(\d+)x RESOURCE_EXHAUSTED$", statuses[-1])
            if m:
                # What one refusal costs at most: the whole flood (served calls included) over
                # the refusals.
                refused_n = int(m.group(2))
                row["cpu_ms_per_refusal_at_most"] = round(cost / refused_n, 3)
                message += "; a refusal costs at most %.3f ms (the whole flood / %d refusals)" % (
                    row["cpu_ms_per_refusal_at_most"], refused_n)
                row["message"] = message
            results.append(row)
            print("%-4s %-58s %-34s %7.1f ms (/proc %3.0f)%s  %s" % (
                "ok" if row["ok"] else "FAIL", name, statuses[-1], cost, proc_cost,
                " (%.2f/call)" % (cost / calls) if calls > 1 else "", short(message)), flush=True)
            if not ok_status:
                failures.append("%s: status %s, expected %s" % (name, statuses, expected))
            if not ok_cost:
                failures.append("%s: %.1f ms of server CPU (getrusage; /proc %.0f ms), limit %.0f"
                                % (name, cost, proc_cost, args.max_cpu_ms))
            if not server.alive():
                failures.append("server died during '%s'" % name)
                break
        channel.close()
        print("server RSS at the end %.0f MiB" % hi.rss_mib(server.pid))
    finally:
        server.stop()
    print("\n| case | status | message | server CPU ms, getrusage (/proc ticks) |\n|---|---|---|---|")
    for r in results:
        per = ", %.2f per call" % r["cpu_ms_per_call"] if r["calls"] > 1 else ""
        print("| %s | %s | %s | %.1f (%.0f)%s |" % (
            r["case"], r["status"], short(r["message"], 90).replace("|", "/"), r["cpu_ms_median"],
            r["cpu_ms_proc_median"], per))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"idle_cpu_ms_per_s": {"proc": idle[0], "getrusage": idle[1]},
                       "stats_call_ms": clock.stats_call_ms, "cases": results}, f, indent=1)
    if failures:
        print("\n".join(["", "FAILED:"] + failures))
        print("server log: " + server.log)
        return 1 if args.check else 0
    if not args.work:
        shutil.rmtree(work, ignore_errors=True)
    print("\nall %d cases: expected status%s" % (
        len(results), ", under %.0f ms of server CPU (or served)" % args.max_cpu_ms))
    return 0


if __name__ == "__main__":
    sys.exit(main())
