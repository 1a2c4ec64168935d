"""Shared pieces of the issue-15 hostile benchmarks (hostile_cost.py, fairness.py): JPEGs written
byte by byte (no image library in Debian's python3 here), the real geoloc-server started on
loopback, its CPU time from /proc, and a hand-driven Fly stream.

JPEGs (ITU T.81): `baseline_jpeg` is a valid greyscale baseline stream of a constant image
(every 8x8 block: DC difference 0, then end-of-block, with one-code Huffman tables), optionally
padded with COM segments to a byte size; `progressive_jpeg` a progressive (SOF2) stream of N
scans whose entropy data are random bytes (0xFF stuffed), to a byte size."""
import hashlib
import os
import queue
import random
import socket
import struct
import subprocess
import sys
import threading
import time

CLK_TCK = os.sysconf("SC_CLK_TCK")


def _segment(marker, payload):
    return bytes([0xFF, marker]) + struct.pack(">H", len(payload) + 2) + payload


def _dqt():
    return _segment(0xDB, bytes([0x00]) + bytes([1] * 64))


def _sof(marker, width, height):
    return _segment(marker, struct.pack(">BHHB", 8, height, width, 1) + bytes([1, 0x11, 0]))


def _dht():
    # DC table 0 and AC table 0, each one code of length 2 ('00'): DC category 0, AC end-of-block.
    counts = bytes([0, 1] + [0] * 14)
    return _segment(0xC4, bytes([0x00]) + counts + bytes([0x00]) +
                    bytes([0x10]) + counts + bytes([0x00]))


def _sos(ss, se, ah, al):
    return _segment(0xDA, bytes([1, 1, 0x00, ss, se, (ah << 4) | al]))


def _com_padding(size):
    out = bytearray()
    while size > 4:
        n = min(65533, size - 4)
        out += _segment(0xFE, b"P" * n)
        size -= n + 4
    return bytes(out)


def baseline_jpeg(width, height, pad_to_bytes=0):
    blocks = ((width + 7) // 8) * ((height + 7) // 8)
    bits = "0000" * blocks
    bits += "1" * (-len(bits) % 8)
    data = bytes(int(bits[i:i + 8], 2) for i in range(0, len(bits), 8)).replace(b"\xff", b"\xff\x00")
    head = b"\xff\xd8" + _dqt() + _sof(0xC0, width, height) + _dht()
    body = _sos(0, 63, 0, 0) + data + b"\xff\xd9"
    if pad_to_bytes:
        head += _com_padding(pad_to_bytes - len(head) - len(body))
    return head + body


def progressive_jpeg(width, height, scans, total_bytes, seed=15):
    """A progressive stream: DC first scan, DC refinements, then AC bands; each scan's entropy
    data random bytes so the file reaches `total_bytes`."""
    rng = random.Random(seed)
    head = b"\xff\xd8" + _dqt() + _sof(0xC2, width, height) + _dht()
    params = [(0, 0, 0, 1)]
    while len(params) < scans:
        k = len(params)
        params.append((0, 0, 1, 0) if k == 1 else (1 + (k - 2) % 63, 1 + (k - 2) % 63, 0, 0))
    per_scan = max(1, (total_bytes - len(head) - 2) // scans - 10)
    out = bytearray(head)
    for ss, se, ah, al in params:
        out += _sos(ss, se, ah, al)
        out += bytes(rng.getrandbits(8) for _ in range(min(per_scan, 64))).replace(b"\xff", b"\xfe")
        if per_scan > 64:
            out += os.urandom(per_scan - 64).replace(b"\xff", b"\xfe")
    return bytes(out) + b"\xff\xd9"


# ------------------------------------------------------------------ server process


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_ticks(pid):
    """utime + stime of the whole process (dead threads included), clock ticks."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])


def cpu_ms(pid):
    return cpu_ticks(pid) * 1000.0 / CLK_TCK


def rss_mib(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def sha256_hex(text):
    return hashlib.sha256(text.encode()).hexdigest()


class Server:
    """geoloc-server on 127.0.0.1 (free port) over `map_path`, extra flags `args`."""

    def __init__(self, bin_dir, map_path, work, args=(), name="server"):
        self.log = os.path.join(work, name + ".log")
        port_file = os.path.join(work, name + ".port")
        if os.path.exists(port_file):
            os.remove(port_file)
        argv = [os.path.join(bin_dir, "geoloc-server"), "--map", map_path, "--listen",
                "127.0.0.1:0", "--port-file", port_file] + list(args)
        self.proc = subprocess.Popen(argv, stdout=open(self.log, "w"), stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            if self.proc.poll() is not None:
                raise RuntimeError("geoloc-server exited %s: %s" % (
                    self.proc.returncode, open(self.log).read()[-2000:]))
            time.sleep(0.05)
        else:
            raise RuntimeError("geoloc-server did not listen within 30 s")
        self.address = "127.0.0.1:" + open(port_file).read().strip()
        self.pid = self.proc.pid

    def alive(self):
        return self.proc.poll() is None

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def make_map(bin_dir, path, origin=(47.3769, 8.5417, 450.0)):
    if os.path.exists(path):
        os.remove(path)
    subprocess.run([os.path.join(bin_dir, "geoloc-map"), "init", path, "--origin",
                    "%r,%r,%r" % origin], check=True, capture_output=True)


def python_path(build_dir, source_dir):
    """The generated geoloc.v1 modules and the geoloc_client package, importable."""
    for p in (os.path.join(source_dir, "clients", "python"),
              os.path.join(build_dir, "clients", "python")):
        if p not in sys.path:
            sys.path.insert(0, p)


# ------------------------------------------------------------------ a hand-driven Fly stream


class FlyStream:
    """A Fly call whose requests are pushed one by one (send), half-closed by close(); updates
    and the final status are read on a thread. `next_update(kinds, timeout)` waits for the next
    update of one of `kinds` ("accepted", "ack", "pose", "error", ...)."""

    def __init__(self, stub, metadata=(), timeout=60):
        import grpc
        self._grpc = grpc
        self._requests = queue.Queue()
        self.updates = []
        self.cv = threading.Condition()
        self.code = None
        self.details = ""
        self.trailing = {}
        self.call = stub.Fly(iter(self._requests.get, None), metadata=metadata, timeout=timeout)
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        try:
            for update in self.call:
                with self.cv:
                    self.updates.append(update)
                    self.cv.notify_all()
            code, details = self._grpc.StatusCode.OK, ""
        except self._grpc.RpcError as e:
            code, details = e.code(), e.details() or ""
        try:
            self.trailing = dict(self.call.trailing_metadata() or ())
        except Exception:  # noqa: BLE001 - no trailers on some failures
            self.trailing = {}
        with self.cv:
            self.code, self.details = code, details
            self.cv.notify_all()

    def send(self, message):
        self._requests.put(message)

    def close(self):
        self._requests.put(None)

    def cancel(self):
        self.call.cancel()

    def wait(self, predicate, timeout):
        with self.cv:
            return self.cv.wait_for(predicate, timeout)

    def next_update(self, kinds, start_index=0, timeout=10):
        """(index, update) of the first update at or after start_index of one of `kinds`, or
        (None, None) when the stream ended or the time ran out."""
        found = {}

        def ready():
            for i in range(start_index, len(self.updates)):
                if self.updates[i].WhichOneof("msg") in kinds:
                    found["i"] = i
                    return True
            return self.code is not None

        self.wait(ready, timeout)
        if "i" in found:
            return found["i"], self.updates[found["i"]]
        return None, None

    def finished(self, timeout):
        self.wait(lambda: self.code is not None, timeout)
        return self.code
