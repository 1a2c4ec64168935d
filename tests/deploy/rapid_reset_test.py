#!/usr/bin/python3
"""HTTP/2 rapid reset (CVE-2023-44487 class, issue 15) against the real geoloc-server, directly
and through nginx with deploy/nginx-grpc.conf: one TCP connection sends PAIRS pairs of
HEADERS (a Fly call) + RST_STREAM(CANCEL) as fast as the socket takes them, while an honest
client calls MapService.GetMapInfo every 100 ms on its own connection.

Measured and printed per path: the server's RSS before / peak / after, the honest calls'
latency (median, max) and failures during the flood, the time the flood took.
Checked (each can fail):
  direct    the server process survives, answers the honest call after the flood, and within
            26 s it keeps less than --max-kept-mib above its RSS before: Debian's gRPC 1.51
            has no server-side rapid-reset limit, so the burst's calls all live at once (about
            27 KiB each) and glibc kept their freed memory until the server's periodic
            malloc_trim (admission.malloc_trim_interval_s, default 10 s) was added;
  nginx     the same, and the server's RSS grows by less than --max-growth-mib through nginx
            and no honest call fails during the flood (nginx absorbs the resets: the front proxy
            is the mitigation the deployment docs prescribe).
The frames are written by hand (the HTTP/2 framing and HPACK literals of RFC 9113 / 7541; no
Huffman, static-table names), so nothing beyond python3 and python3-grpcio is needed.
Exit 0 pass, 1 fail, 77 skipped (nginx or grpcio missing).
"""
import argparse
import os
import shutil
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from nginx_harness import (check, failures, free_port, run, skip, stop_and_clean, wait_for,  # noqa: E402
                           write_nginx_conf)

PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
FRAME_HEADERS, FRAME_RST_STREAM, FRAME_SETTINGS, FRAME_PING = 0x1, 0x3, 0x4, 0x6
FLAG_END_HEADERS, FLAG_ACK = 0x4, 0x1
CANCEL = 0x8


def frame(kind, flags, stream, payload=b""):
    return struct.pack(">I", len(payload))[1:] + bytes([kind, flags]) + struct.pack(
        ">I", stream & 0x7FFFFFFF) + payload


def hpack_string(value):
    data = value.encode()
    assert len(data) < 127
    return bytes([len(data)]) + data


def hpack_fly_headers(authority):
    """POST /geoloc.v1.Localization/Fly as an HPACK block: indexed :method POST (static 3) and
    :scheme http (6); literals without indexing for :path (name 4), :authority (name 1),
    content-type (name 31, 4-bit prefix 15 + 16) and te (new name)."""
    block = bytes([0x83, 0x86])
    block += bytes([0x04]) + hpack_string("/geoloc.v1.Localization/Fly")
    block += bytes([0x01]) + hpack_string(authority)
    block += bytes([0x0F, 0x10]) + hpack_string("application/grpc")
    block += bytes([0x00]) + hpack_string("te") + hpack_string("trailers")
    return block


class Attacker:
    """One HTTP/2 connection; a reader thread ACKs the peer's SETTINGS and PINGs and drains."""

    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=10)
        self.sock.sendall(PREFACE + frame(FRAME_SETTINGS, 0, 0))
        self.closed = False
        self.lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        buf = b""
        try:
            while True:
                chunk = self.sock.recv(65536)
                if not chunk:
                    break
                buf += chunk
                while len(buf) >= 9:
                    length = int.from_bytes(buf[:3], "big")
                    if len(buf) < 9 + length:
                        break
                    kind, flags = buf[3], buf[4]
                    payload = buf[9:9 + length]
                    buf = buf[9 + length:]
                    if kind == FRAME_SETTINGS and not flags & FLAG_ACK:
                        self._send(frame(FRAME_SETTINGS, FLAG_ACK, 0))
                    elif kind == FRAME_PING and not flags & FLAG_ACK:
                        self._send(frame(FRAME_PING, FLAG_ACK, 0, payload))
        except OSError:
            pass
        self.closed = True

    def _send(self, data):
        with self.lock:
            self.sock.sendall(data)

    def flood(self, pairs, authority, batch=500):
        """Returns the pairs actually written before the peer closed the connection."""
        block = hpack_fly_headers(authority)
        sent = 0
        stream = 1
        while sent < pairs:
            n = min(batch, pairs - sent)
            data = b"".join(
                frame(FRAME_HEADERS, FLAG_END_HEADERS, stream + 2 * i, block) +
                frame(FRAME_RST_STREAM, 0, stream + 2 * i, struct.pack(">I", CANCEL))
                for i in range(n))
            try:
                self._send(data)
            except OSError:
                break
            stream += 2 * n
            sent += n
        return sent

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass


def rss_mib(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


class Prober:
    """An honest client: GetMapInfo (empty request) every 100 ms, latencies and failures."""

    def __init__(self, grpc, target):
        self.channel = grpc.insecure_channel(target)
        self.call = self.channel.unary_unary("/geoloc.v1.MapService/GetMapInfo")
        self.grpc = grpc
        self.latencies, self.failures = [], []
        self.running = False

    def once(self, timeout=5.0):
        t = time.monotonic()
        try:
            self.call(b"", timeout=timeout)
            return time.monotonic() - t, None
        except self.grpc.RpcError as e:
            return time.monotonic() - t, "%s: %s" % (e.code().name, e.details())

    def start(self):
        self.running = True
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self):
        while self.running:
            latency, error = self.once()
            (self.failures if error else self.latencies).append(error or latency)
            time.sleep(0.1)

    def stop(self):
        self.running = False
        self.thread.join(timeout=10)


def attack(grpc, server, target_host, target_port, pairs, label, max_kept, max_growth,
           strict_serving):
    prober = Prober(grpc, "%s:%d" % (target_host, target_port))
    wait_for(lambda: prober.once(timeout=2)[1] is None, 30, label + ": first honest answer")
    for _ in range(5):
        prober.once()
    before = rss_mib(server.pid)
    peak = [before]
    sampling = [True]

    def sample():
        while sampling[0]:
            peak[0] = max(peak[0], rss_mib(server.pid))
            time.sleep(0.05)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    prober.start()
    attacker = Attacker(target_host, target_port)
    t0 = time.monotonic()
    sent = attacker.flood(pairs, "%s:%d" % (target_host, target_port))
    flood_s = time.monotonic() - t0
    time.sleep(1.0)  # calls in flight during the flood's tail
    prober.stop()
    attacker.close()
    # The burst's calls are freed, then the server's next malloc_trim (every 10 s by default)
    # hands the pages back: wait up to 25 s for the RSS to come back within max_kept.
    settle_t0 = time.monotonic()
    while time.monotonic() - settle_t0 < 25 and rss_mib(server.pid) - before >= max_kept:
        time.sleep(0.5)
    settle_s = time.monotonic() - settle_t0
    sampling[0] = False
    sampler.join()
    after = rss_mib(server.pid)
    latency, error = prober.once()
    lat = sorted(prober.latencies)
    print("%s: %d of %d HEADERS+RST_STREAM pairs written in %.2f s; server RSS %.0f -> peak %.0f "
          "-> %.0f MiB %.1f s after; honest GetMapInfo during the flood: %d answered (median %.1f ms, "
          "max %.1f ms), %d failed%s" %
          (label, sent, pairs, flood_s, before, peak[0], after, 1.0 + settle_s, len(lat),
           1e3 * statistics.median(lat) if lat else float("nan"), 1e3 * lat[-1] if lat else float("nan"),
           len(prober.failures), (" (first: %s)" % prober.failures[0]) if prober.failures else ""),
          flush=True)
    check(server.poll() is None, label + ": the server survived the flood")
    check(error is None and latency < 2.0,
          label + ": honest call answered after the flood (%.1f ms%s)" %
          (1e3 * latency, ", " + error if error else ""))
    check(after - before < max_kept,
          label + ": server RSS %.1f s after the flood %.0f MiB, %.0f MiB above before (< %.0f)" %
          (1.0 + settle_s, after, after - before, max_kept))
    if max_growth is not None:
        check(peak[0] - before < max_growth, label + ": server RSS grew %.0f MiB (< %.0f MiB)" %
              (peak[0] - before, max_growth))
    if strict_serving:
        check(not prober.failures, label + ": no honest call failed during the flood")
    prober.channel.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--pairs", type=int, default=20000)
    ap.add_argument("--max-kept-mib", type=float, default=64)
    ap.add_argument("--max-growth-mib", type=float, default=64)
    args = ap.parse_args()
    try:
        import grpc
    except ImportError:
        skip("python3-grpcio is not installed")
    nginx = shutil.which("nginx") or ("/usr/sbin/nginx" if os.path.exists("/usr/sbin/nginx") else None)
    os.makedirs(args.work, exist_ok=True)
    work = tempfile.mkdtemp(prefix="rapid_reset.", dir=args.work)
    procs = []
    try:
        store = os.path.join(work, "map.sqlite")
        run([os.path.join(args.bin, "geoloc-map"), "init", store, "--origin", "47.3769,8.5417,455"])
        port_file = os.path.join(work, "server.port")
        log = open(os.path.join(work, "server.log"), "w")
        server = subprocess.Popen(
            [os.path.join(args.bin, "geoloc-server"), "--map", store, "--listen", "127.0.0.1:0",
             "--port-file", port_file], stdout=log, stderr=subprocess.STDOUT)
        procs.append(server)
        wait_for(lambda: (os.path.exists(port_file) and open(port_file).read().strip()) or
                 server.poll() is not None, 30, "the server to listen")
        if server.poll() is not None:
            log.close()
            raise RuntimeError("geoloc-server exited %s: %s" % (
                server.returncode, open(os.path.join(work, "server.log")).read()[-2000:]))
        port = int(open(port_file).read().strip())
        attack(grpc, server, "127.0.0.1", port, args.pairs, "direct", args.max_kept_mib, None, False)
        if nginx is None:
            print("nginx is not installed (Debian package nginx): the proxied case is not run")
        else:
            listen = free_port()
            address = "127.0.0.1:%d" % port
            write_nginx_conf(args.source, work, "127.0.0.1:%d" % listen, address, address)
            proxy = subprocess.Popen([nginx, "-p", work, "-c", "nginx.conf", "-g", "daemon off;"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
            procs.append(proxy)
            attack(grpc, server, "127.0.0.1", listen, args.pairs, "nginx", args.max_kept_mib,
                   args.max_growth_mib, True)
    finally:
        stop_and_clean(procs, work)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
