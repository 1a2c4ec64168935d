"""Helpers of nginx_replicas_test.py: the replica and nginx processes, the servers' logs, the
store, and the checks' bookkeeping (the real binaries, a real nginx, the real SQLite file)."""
import csv
import datetime
import json
import os
import re
import socket
import sqlite3
import subprocess
import sys
import time

SKIP = 77
failures = []


def skip(why):
    print("SKIPPED: " + why, flush=True)
    sys.exit(SKIP)


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)
    return ok


def run(argv, timeout=120):
    p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise RuntimeError("%s exited %d: %s" % (" ".join(argv), p.returncode, p.stderr[-2000:]))
    return p.stdout


def stop_and_clean(procs, work):
    """SIGTERM every process still running, wait (SIGKILL after 15 s), then remove `work`
    unless a check failed (then it is kept and named)."""
    import shutil
    import signal
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
    if not failures:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print("kept for inspection: " + work)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    raise RuntimeError("timed out after %.0f s waiting for %s" % (timeout_s, what))


SESSION_START = re.compile(r'session start: drone "([^"]*)" session (\S+) (resumed after seq (\d+)|new)')


def session_starts(log_path, with_time=False):
    """[(drone, session, resumed_after or None)] from a server log (JSON lines or glog text);
    with_time: (..., unix seconds or None) from the JSON lines' "ts"."""
    out = []
    with open(log_path, errors="replace") as f:
        for line in f:
            ts = None
            if line.startswith("{"):
                try:
                    record = json.loads(line)
                    line = record.get("msg", "")
                    ts = datetime.datetime.strptime(record["ts"], "%Y-%m-%dT%H:%M:%S.%fZ").replace(
                        tzinfo=datetime.timezone.utc).timestamp()
                except (ValueError, KeyError):
                    pass
            m = SESSION_START.search(line)
            if m:
                item = (m.group(1), m.group(2), int(m.group(4)) if m.group(4) else None)
                out.append(item + (ts,) if with_time else item)
    return out


class Replica:
    def __init__(self, name, bin_dir, config, store, work, extra=()):
        self.name = name
        self.log = os.path.join(work, name + ".log")
        port_file = os.path.join(work, name + ".port")
        self.proc = subprocess.Popen(
            [os.path.join(bin_dir, "geoloc-server"), "--config", config, "--map", store,
             "--listen", "127.0.0.1:0", "--port-file", port_file] + list(extra),
            stdout=open(self.log, "w"), stderr=subprocess.STDOUT)
        wait_for(lambda: os.path.exists(port_file) and open(port_file).read().strip() or
                 self.proc.poll() is not None, 30, name + " to listen")
        if self.proc.poll() is not None:
            raise RuntimeError("%s exited %s: %s" % (name, self.proc.returncode, open(self.log).read()[-2000:]))
        self.address = "127.0.0.1:" + open(port_file).read().strip()


DEPLOYED_STREAM_LIMIT = 16  # limit_conn geoloc_streams in deploy/nginx-grpc.conf


def write_nginx_conf(source, work, listen, replica_a, replica_b, stream_limit=None):
    """The deployed snippet with its ${GEOLOC_*} filled, included from a minimal nginx.conf that
    keeps every path nginx writes inside `work` (no root needed, nothing of the system's).
    `stream_limit`: the per-address stream limit instead of the deployed 16, for a test that
    flies more drones than that from its one address (127.0.0.1)."""
    with open(os.path.join(source, "deploy", "nginx-grpc.conf")) as f:
        snippet = f.read()
    deployed = "limit_conn geoloc_streams %d;" % DEPLOYED_STREAM_LIMIT
    if deployed not in snippet:
        raise RuntimeError("nginx-grpc.conf no longer says '%s' (update the harness)" % deployed)
    if stream_limit is not None:
        snippet = snippet.replace(deployed, "limit_conn geoloc_streams %d;" % stream_limit)
    values = {"GEOLOC_NGINX_LISTEN": listen, "GEOLOC_REPLICA_A": replica_a,
              "GEOLOC_REPLICA_B": replica_b}
    for key, value in values.items():
        snippet = snippet.replace("${%s}" % key, value)
    left = re.findall(r"\$\{[A-Z_]+\}", snippet)
    if left:
        raise RuntimeError("unfilled placeholders in nginx-grpc.conf: %s" % left)
    with open(os.path.join(work, "geoloc.conf"), "w") as f:
        f.write(snippet)
    os.makedirs(os.path.join(work, "temp"), exist_ok=True)
    with open(os.path.join(work, "nginx.conf"), "w") as f:
        f.write("""worker_processes 1;
pid nginx.pid;
error_log error.log info;
events { worker_connections 1024; }
http {
    log_format geoloc '$http_x_drone_id $upstream_addr $status $request_uri $request_time';
    access_log access.log geoloc;
    client_body_temp_path temp/body;
    proxy_temp_path temp/proxy;
    fastcgi_temp_path temp/fastcgi;
    uwsgi_temp_path temp/uwsgi;
    scgi_temp_path temp/scgi;
    include geoloc.conf;
}
""")


def check_stream_limit(grpc, listen, limit):
    """nginx's limit_conn: `limit` Fly streams open from one address at once, the next one is
    refused (HTTP 429, which gRPC reports as UNAVAILABLE) while the others stay open."""
    import threading
    release = threading.Event()

    # (grpcio logs an hpack "content-type text/html" error for the 429 page: expected.)
    def idle_requests():  # sends nothing until released: the stream just stays open
        release.wait(20)
        return
        yield

    channel = grpc.insecure_channel(listen)
    fly = channel.stream_stream("/geoloc.v1.Localization/Fly")
    calls = []
    for i in range(limit + 1):
        calls.append(fly(idle_requests(), metadata=(("x-drone-id", "limit-%02d" % i),), timeout=30))
        time.sleep(0.05)  # in order, so the last one is the one over the limit
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and all(c.running() for c in calls):
        time.sleep(0.05)
    time.sleep(0.3)
    refused = [i for i, c in enumerate(calls) if not c.running()]
    codes = [calls[i].code() for i in refused]
    check(refused == [limit] and codes == [grpc.StatusCode.UNAVAILABLE],
          "nginx limit_conn: %d streams from one address open, stream %d refused UNAVAILABLE "
          "(refused %s, codes %s)" % (limit, limit + 1, refused, codes))
    release.set()
    for c in calls:
        try:
            c.code()  # waits for the end: the server closes each (no SessionStart)
        except Exception:
            pass
    channel.close()


def healthcheck_argv(source, client):
    """deploy/Dockerfile's HEALTHCHECK CMD (exec form), run with this build's geoloc-client."""
    text = open(os.path.join(source, "deploy", "Dockerfile")).read().replace("\\\n", " ")
    m = re.search(r"^HEALTHCHECK .*?CMD (\[.*\])\s*$", text, re.M)
    if m is None:
        raise RuntimeError("no exec-form HEALTHCHECK in deploy/Dockerfile")
    argv = json.loads(m.group(1))
    if argv[0] != "geoloc-client":
        raise RuntimeError("HEALTHCHECK does not run geoloc-client: %s" % argv)
    return [client] + argv[1:]


def fly(client, flight, server, drone, out, rate):
    argv = [client, "fly", flight, "--server", server,
            "--drone-id", drone, "--out", out, "--resume-timeout-s", "30", "--timeout-s", "20"]
    if rate:
        argv += ["--rate", str(rate)]
    os.makedirs(out, exist_ok=True)
    return subprocess.Popen(argv, stdout=open(out + ".stdout", "w"), stderr=open(out + ".stderr", "w"))


def _rows(store, sql):
    """Rows of `sql` from the results log: a SQLite file path, or a PostgresStore
    (postgres_harness.py) whose psql rows are converted by the callers."""
    if not isinstance(store, str):
        return store.query(sql)
    db = sqlite3.connect("file:%s?mode=ro" % store, uri=True, timeout=10)
    try:
        return list(db.execute(sql))
    finally:
        db.close()


def store_keyframes(store):
    """{drone: {session public id: [seq, ...]}} and {(session, seq): timestamp_s}."""
    per_drone = {}
    stamps = {}
    for drone, session, seq, t in _rows(
            store, "SELECT s.drone_id, s.public_id, k.seq, k.timestamp_s FROM keyframes k "
                   "JOIN sessions s ON s.id = k.session_id ORDER BY s.id, k.seq"):
        per_drone.setdefault(drone, {}).setdefault(session, []).append(int(seq))
        stamps[(session, int(seq))] = float(t)
    return per_drone, stamps


def last_seqs(store):
    return {pid: (drone, int(last)) for pid, drone, last in
            _rows(store, "SELECT public_id, drone_id, last_seq FROM sessions")}


def session_count(store):
    return int(_rows(store, "SELECT count(*) FROM sessions")[0][0])


def acked_seqs(results_dir):
    with open(os.path.join(results_dir, "poses.csv")) as f:
        rows = list(csv.DictReader(f))
    return ([int(r["seq"]) for r in rows if r["acked"] in ("1", "true")],
            [int(r["seq"]) for r in rows if r["persisted"] in ("1", "true")])


