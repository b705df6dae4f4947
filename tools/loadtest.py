#!/usr/bin/env python3
"""Load test of `asmc serve`, standard library only, loopback only.

Starts `asmc serve` on 127.0.0.1 with the runtime test fixture (the colour
state-aware detector of tests/fixtures/runtime, tract backend) and a token,
then streams frames from CLIENTS WebSocket clients at FPS each for SECONDS.
In the middle third of the run, attackers send malformed requests, wrong
tokens, oversized bodies, slowloris-style partial headers and bodies, and a
WebSocket message that never completes. Reports the streamers' latency
(p50/p99, quiet and under attack), frames sent/answered/dropped (and whether
every drop reached its client), how each attack was answered, and the
server's peak RSS. Exits 1 when the server crashed, an attack was not
rejected, memory passed --max-rss-mb, frames went missing, or the p99
latency under attack exceeded four times the quiet p99 plus 100 ms.

    python3 tools/loadtest.py --seconds 60            # the README figures
    python3 tools/loadtest.py --seconds 10            # CI size (tools/loadtest-ci.sh)
"""

import argparse
import base64
import json
import os
import secrets
import socket
import struct
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from asmc_client import HandshakeError, WebSocket, stop_child  # noqa: E402 - the WebSocket client, shared

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIXTURES = os.path.join(ROOT, "tests", "fixtures", "runtime")


def frames():
    d = os.path.join(FIXTURES, "frames")
    out = []
    for name in sorted(os.listdir(d)):
        if name.endswith(".png"):
            with open(os.path.join(d, name), "rb") as f:
                out.append(f.read())
    return out


# The server's limits, and the peak memory SECURITY.md's formula gives for
# them beyond what the server holds at rest: the decode budget, two frame
# limits per connection or WebSocket (a message is read up to twice the
# limit), and the queued frames of every session.
QUEUE, FRAME_MB, SESSIONS, CONNECTIONS, DECODE_MB = 2, 1, 16, 64, 64
FORMULA_MB = DECODE_MB + CONNECTIONS * 2 * FRAME_MB + SESSIONS * QUEUE * FRAME_MB


def png(width, height):
    """A black RGB PNG: tiny compressed, width x height x 3 bytes decoded."""
    import zlib

    def chunk(kind, data):
        return struct.pack("!I", len(data)) + kind + data + struct.pack("!I", zlib.crc32(kind + data))

    row = b"\x00" + bytes(width * 3)
    raw = zlib.compress(row * height, 9)
    head = struct.pack("!IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", raw) + chunk(b"IEND", b"")


class Server:
    def __init__(self, args, token):
        cmd = [
            args.asmc, "serve",
            "--tables", os.path.join(FIXTURES, "runtime.json"),
            "--model", os.path.join(FIXTURES, "colour_stateyolo.onnx"),
            "--backend", "tract",
            "--listen", "127.0.0.1:0",
            "--workers", str(args.workers),
            "--queue", str(QUEUE),
            "--max-frame-bytes", str(FRAME_MB << 20),
            "--max-sessions", str(SESSIONS),
            "--max-connections", str(CONNECTIONS),
            "--decode-budget-mb", str(DECODE_MB),
            "--request-timeout-secs", str(args.request_timeout),
            "--ws-idle-secs", str(args.ws_idle),
        ]
        env = dict(os.environ, ASMC_SERVE_TOKEN=token)
        self.proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, env=env, text=True)
        self.log = []
        deadline = time.monotonic() + 60
        self.port = None
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line:
                break
            self.log.append(line)
            if "listening on http://" in line:
                addr = line.split("http://", 1)[1].split()[0]
                self.port = int(addr.rsplit(":", 1)[1])
                break
        if self.port is None:
            self.proc.kill()
            sys.exit("asmc serve did not start:\n" + "".join(self.log))
        threading.Thread(target=self._drain, daemon=True).start()
        self.rss = []  # (time, kB)
        self.stop = threading.Event()
        threading.Thread(target=self._sample_memory, daemon=True).start()

    def _drain(self):
        for line in self.proc.stderr:
            self.log.append(line)

    def _status(self, key):
        try:
            with open(f"/proc/{self.proc.pid}/status") as f:
                for line in f:
                    if line.startswith(key + ":"):
                        return int(line.split()[1])
        except OSError:
            return None
        return None

    def _sample_memory(self):
        while not self.stop.is_set():
            kb = self._status("VmRSS")
            if kb is not None:
                self.rss.append((time.monotonic(), kb))
            time.sleep(0.25)

    def peak_rss_kb(self):
        return self._status("VmHWM")


def read_until(sock, marker, limit=1 << 16):
    buf = b""
    while marker not in buf:
        chunk = sock.recv(4096)
        if not chunk:
            break
        buf += chunk
        if len(buf) > limit:
            break
    return buf


def ws_open(port, path, token):
    """A WebSocket to the server, the token in the handshake's header."""
    return WebSocket.connect("127.0.0.1", port, path, {"Authorization": f"Bearer {token}"}, timeout=30)


def percentile(values, p):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(round(p / 100 * (len(v) - 1))))]


class Streamer:
    """One client: frames at a fixed rate (open loop, as a headset sends
    them), replies matched to frames by the server's `t_ms`."""

    def __init__(self, port, token, name, fps, seconds, images):
        self.ws = ws_open(port, f"/ws?session={name}", token)
        self.name, self.fps, self.seconds, self.images = name, fps, seconds, images
        self.sent = []  # monotonic send times
        self.latencies = []  # (send time, seconds)
        self.answered = 0
        self.drop_notices = 0
        self.dropped_total = 0
        self.errors = []
        self.done_sending = threading.Event()

    def run(self):
        rx = threading.Thread(target=self._receive, daemon=True)
        rx.start()
        start = time.monotonic()
        i = 0
        while True:
            due = start + i / self.fps
            if due - start >= self.seconds:
                break
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.sent.append(time.monotonic())
            try:
                self.ws.send(0x2, self.images[i % len(self.images)])
            except OSError as e:
                self.errors.append(f"send: {e}")
                break
            i += 1
        self.done_sending.set()
        rx.join(timeout=15)

    def _receive(self):
        next_frame = 0
        while True:
            if self.done_sending.is_set() and self.answered + self.dropped_seen() >= len(self.sent):
                return
            try:
                op, payload = self.ws.recv()
            except (OSError, ConnectionError) as e:
                if not self.done_sending.is_set():
                    self.errors.append(f"receive: {e}")
                return
            now = time.monotonic()
            if op != 0x1:
                continue
            msg = json.loads(payload)
            if "dropped" in msg:
                self.drop_notices += msg["dropped"]["frames"]
                self.dropped_total = max(self.dropped_total, msg["dropped"]["total"])
            elif "error" in msg:
                self.errors.append(msg["error"])
            else:
                self.answered += 1
                self.dropped_total = max(self.dropped_total, msg.get("dropped_total", 0))
                # The frame whose send offset is nearest the server's t_ms.
                t = msg["t_ms"] / 1000.0
                k = next_frame
                base = self.sent[0]
                while k + 1 < len(self.sent) and abs(self.sent[k + 1] - base - t) <= abs(self.sent[k] - base - t):
                    k += 1
                if k < len(self.sent):
                    self.latencies.append((self.sent[k], now - self.sent[k]))
                next_frame = k + 1

    def dropped_seen(self):
        return max(self.drop_notices, self.dropped_total)


def http_raw(port, data, wait=10.0):
    """Sends raw bytes; returns (status or None, seconds until answer/close)."""
    t0 = time.monotonic()
    s = socket.create_connection(("127.0.0.1", port), timeout=wait)
    try:
        s.sendall(data)
        head = read_until(s, b"\r\n")
    except OSError:
        head = b""
    finally:
        s.close()
    parts = head.split(b" ", 2)
    status = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else None
    return status, time.monotonic() - t0


def request(method, path, headers, body=b""):
    host = headers.pop("Host", "127.0.0.1")
    head = f"{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\nContent-Length: {len(body)}\r\n"
    for k, v in headers.items():
        head += f"{k}: {v}\r\n"
    return head.encode() + b"\r\n" + body


def trickle(port, first, drip, limit):
    """Sends `first`, then one byte of `drip` a second; returns (status or
    None, seconds until the server answered or closed)."""
    t0 = time.monotonic()
    s = socket.create_connection(("127.0.0.1", port), timeout=limit)
    s.sendall(first)
    s.setblocking(False)
    status = None
    try:
        for b in drip:
            try:
                data = s.recv(4096)
                if not data:
                    break
                parts = data.split(b" ", 2)
                status = int(parts[1]) if len(parts) > 1 and parts[1].isdigit() else None
                break
            except BlockingIOError:
                pass
            except OSError:  # reset: the server closed on unread data
                break
            if time.monotonic() - t0 > limit:
                return "still open", time.monotonic() - t0
            try:
                s.send(bytes([b]))
            except OSError:
                break
            time.sleep(1.0)
    finally:
        s.close()
    return status, time.monotonic() - t0


def attacks(port, token, image, args):
    """Every kind of bad client at once; returns {attack: (ok, detail)}."""
    results = {}
    limit = args.request_timeout + 5
    auth = {"Authorization": f"Bearer {token}", "X-Asmc-Session": "attacker"}

    def record(name, fn):
        try:
            results[name] = fn()
        except Exception as e:  # noqa: BLE001 - any failure is a finding
            results[name] = (False, f"raised {e!r}")

    def wrong_token():
        got = [http_raw(port, request("POST", "/frame", {"Authorization": "Bearer nope"}, image))[0] for _ in range(20)]
        got += [http_raw(port, request("GET", "/state?session=s0", {}))[0] for _ in range(5)]
        return all(g == 401 for g in got), f"{len(got)} requests: {sorted(set(got))}"

    def malformed():
        got = [
            http_raw(port, b"NOT HTTP AT ALL\r\n\r\n")[0],
            http_raw(port, b"\x00\xff" * 512 + b"\r\n\r\n")[0],
            http_raw(port, request("POST", "/frame", auth, b"GIF89a not a png"))[0],
            http_raw(port, request("POST", "/frame", auth, b"\x89PNG\r\n\x1a\n truncated"))[0],
            http_raw(port, request("GET", "/state?session=../../etc", {"Authorization": f"Bearer {token}"}))[0],
        ]
        # The first two may be answered 400 or just closed.
        ok = got[0] in (400, None) and got[1] in (400, None) and all(g == 400 for g in got[2:])
        return ok, f"statuses {got}"

    def oversized():
        t0 = time.monotonic()
        s = socket.create_connection(("127.0.0.1", port), timeout=limit)
        head = f"POST /frame HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\nContent-Length: {64 << 20}\r\n\r\n"
        s.sendall(head.encode() + image)
        status = read_until(s, b"\r\n").split(b" ", 2)
        s.close()
        code = int(status[1]) if len(status) > 1 and status[1].isdigit() else None
        return code == 413, f"64 MiB declared: {code} after {time.monotonic() - t0:.2f} s"

    def slow_headers():
        out = []
        lock = threading.Lock()

        def one():
            r = trickle(port, b"POST /frame HTTP/1.1\r\nHost: 127.0.0.1\r\n", b"X-Slow: " + b"a" * 100, limit)
            with lock:
                out.append(r)

        ts = [threading.Thread(target=one) for _ in range(args.slowloris)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        worst = max(t for _, t in out)
        ok = all(s != "still open" for s, _ in out) and worst <= args.request_timeout + 2.5
        return ok, f"{len(out)} connections closed by the server within {worst:.1f} s (timeout {args.request_timeout} s)"

    def slow_body():
        head = f"POST /frame HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\nContent-Length: 100000\r\n\r\n".encode()
        status, took = trickle(port, head, b"\x89PNG" + b"0" * 100, limit)
        ok = status == 408 and took <= args.request_timeout + 2.5
        return ok, f"answered {status} after {took:.1f} s"

    def stalled_ws():
        ws = ws_open(port, "/ws?session=staller", token)
        t0 = time.monotonic()
        # A frame header for 100 kB, then a few bytes, then nothing.
        ws.sock.sendall(struct.pack("!BBQ", 0x82, 0x80 | 127, 100000) + os.urandom(4) + b"\x89PNG")
        ws.sock.settimeout(args.ws_idle + 10)
        try:
            while True:
                op, _ = ws.recv()
                if op == 0x8:
                    break
        except (OSError, ConnectionError):
            pass
        took = time.monotonic() - t0
        return took <= args.ws_idle + 2.5, f"closed after {took:.1f} s (idle limit {args.ws_idle} s)"

    def rebinding():
        # A page whose domain now resolves to 127.0.0.1 names itself as Host.
        host = {"Host": f"rebound.example:{port}"}
        got = [http_raw(port, request("GET", p, dict(host, **auth)))[0] for p in ("/graph", "/state", "/health")]
        got.append(http_raw(port, request("POST", "/frame", dict(host, **auth), image))[0])
        return all(g == 421 for g in got), f"statuses {got}"

    def foreign_origin():
        # A page of another site posting a frame (a "simple" text/plain POST
        # needs no preflight) and opening a WebSocket from the user's browser.
        evil = {"Origin": "http://evil.example", "Content-Type": "text/plain"}
        got = [http_raw(port, request("POST", "/frame", dict(evil, **auth), image))[0] for _ in range(5)]
        key = base64.b64encode(os.urandom(16)).decode()
        upgrade = (
            f"GET /ws?session=evil HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nAuthorization: Bearer {token}\r\n"
            f"Origin: http://evil.example\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
        got.append(http_raw(port, upgrade)[0])
        return all(g == 403 for g in got), f"statuses {got}"

    def decompression_bombs():
        # Frames of a few kB that expand to hundreds of MB, in parallel:
        # beyond the decode budget they are refused from the header; within
        # it they share the budget instead of multiplying it.
        out = []
        lock = threading.Lock()

        def post(body, session):
            status = http_raw(port, request("POST", "/frame", dict(auth, **{"X-Asmc-Session": session}), body), wait=60)[0]
            with lock:
                out.append((len(body), status))

        big, fits = png(6000, 6000), png(1500, 1500)
        ts = [threading.Thread(target=post, args=(big, f"bomb{i}")) for i in range(6)]
        ts += [threading.Thread(target=post, args=(fits, f"fits{i}")) for i in range(6)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        refused = [s for n, s in out if n == len(big)]
        served = [s for n, s in out if n == len(fits)]
        # Each frame is a session of its own, beside the streamers' and the
        # other attackers' (--max-sessions 16): when every session is busy,
        # a new one is refused with 503, as documented, and that is fine.
        ok = all(s == 400 for s in refused) and all(s in (200, 429, 503) for s in served) and 200 in served
        return ok, f"{len(big)} B bombs: {refused}; {len(fits)} B frames within the budget: {served}"

    def crowd():
        # Many WebSockets on one session: each is a connection, refused
        # (503) beyond the limit, and every open one is answered.
        opened, refused, answered = [], 0, 0
        for _ in range(20):
            try:
                opened.append(ws_open(port, "/ws?session=crowd", token))
            except HandshakeError as e:
                if e.status != 503:
                    raise
                refused += 1
        for ws in opened:
            ws.send(0x2, image)
        for ws in opened:
            ws.sock.settimeout(30)
            try:
                op, payload = ws.recv()
                answered += op == 0x1 and (b'"session"' in payload or b'"dropped"' in payload)
            except (OSError, ConnectionError):
                pass
            ws.sock.close()
        return answered == len(opened), f"{len(opened)} opened, {refused} refused, {answered} answered"

    def flood():
        # A noisy neighbour: one session sending far faster than it is
        # served. Its oldest waiting frames are dropped, and it is told.
        s = Streamer(port, token, "flooder", 2000, 3.0, [image])
        s.run()
        told = s.dropped_seen()
        ok = told > 0 and s.answered + told == len(s.sent) and not s.errors
        return ok, (
            f"{len(s.sent)} frames in 3 s: {s.answered} answered, {told} dropped "
            f"({s.drop_notices} drop notices, dropped_total {s.dropped_total})"
        )

    ts = [
        threading.Thread(target=record, args=(n, f))
        for n, f in [
            ("flooding session", flood),
            ("wrong token", wrong_token),
            ("malformed requests", malformed),
            ("oversized body", oversized),
            ("slowloris headers", slow_headers),
            ("slow body", slow_body),
            ("stalled WebSocket message", stalled_ws),
            ("DNS rebinding Host", rebinding),
            ("foreign page's Origin", foreign_origin),
            ("parallel decompression bombs", decompression_bombs),
            ("many WebSockets on one session", crowd),
        ]
    ]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return results


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--asmc", default=os.path.join(ROOT, "target", "debug", "asmc"))
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--fps", type=float, default=30.0, help="frames per second per client")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--request-timeout", type=int, default=3)
    ap.add_argument("--ws-idle", type=int, default=5)
    ap.add_argument("--slowloris", type=int, default=32, help="slow-header connections")
    ap.add_argument("--max-rss-mb", type=float, default=512.0)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    if not 1 <= args.clients <= 64 or not 0 < args.seconds <= 600 or not 0 < args.fps <= 120:
        sys.exit("bounded: 1-64 clients, up to 600 s, up to 120 fps")

    token = secrets.token_hex(16)
    images = frames()
    server = Server(args, token)
    failures = []
    try:
        streamers = [Streamer(server.port, token, f"s{i}", args.fps, args.seconds, images) for i in range(args.clients)]
        threads = [threading.Thread(target=s.run) for s in streamers]
        t_start = time.monotonic()
        for t in threads:
            t.start()
        # Attacks in the middle third.
        time.sleep(args.seconds / 3)
        attack_start = time.monotonic()
        results = attacks(server.port, token, images[0], args)
        attack_end = time.monotonic()
        for t in threads:
            t.join()
        t_end = time.monotonic()
        server.stop.set()
        alive = server.proc.poll() is None
        if not alive:
            failures.append(f"the server exited with {server.proc.returncode}")
        peak_kb = server.peak_rss_kb() or max((kb for _, kb in server.rss), default=0)

        lat_all = [l for s in streamers for _, l in s.latencies]
        lat_attack = [l for s in streamers for t, l in s.latencies if attack_start <= t <= attack_end]
        lat_quiet = [l for s in streamers for t, l in s.latencies if not attack_start <= t <= attack_end]
        sent = sum(len(s.sent) for s in streamers)
        answered = sum(s.answered for s in streamers)
        dropped = sum(s.dropped_seen() for s in streamers)
        notices = sum(s.drop_notices for s in streamers)
        errors = [e for s in streamers for e in s.errors]
        third = t_start + (t_end - t_start) / 3
        rss_third = next((kb for t, kb in server.rss if t >= third), 0)
        rss_last = server.rss[-1][1] if server.rss else 0

        def ms(v):
            return None if v is None else round(v * 1000, 1)

        figures = {
            "clients": args.clients,
            "seconds": args.seconds,
            "fps_per_client": args.fps,
            "workers": args.workers,
            "frames_sent": sent,
            "frames_answered": answered,
            "frames_dropped": dropped,
            "drop_notices_received": notices,
            "answered_per_second": round(answered / (t_end - t_start), 1),
            "latency_ms": {
                "p50": ms(percentile(lat_all, 50)),
                "p99": ms(percentile(lat_all, 99)),
                "max": ms(max(lat_all, default=None)),
                "p99_quiet": ms(percentile(lat_quiet, 99)),
                "p99_under_attack": ms(percentile(lat_attack, 99)),
            },
            "server_peak_rss_mb": round(peak_kb / 1024, 1),
            "server_rss_mb_at_start_and_formula_bound": [
                round((server.rss[0][1] if server.rss else 0) / 1024, 1),
                FORMULA_MB,
            ],
            "server_rss_mb_at_one_third_and_end": [round(rss_third / 1024, 1), round(rss_last / 1024, 1)],
            "attacks": {k: {"handled": ok, "detail": d} for k, (ok, d) in results.items()},
            "client_errors": errors[:10],
        }
        for name, (ok, detail) in results.items():
            if not ok:
                failures.append(f"{name}: {detail}")
        if answered == 0:
            failures.append("no frame was answered")
        if answered + dropped != sent:
            failures.append(f"{sent} frames sent, {answered} answered + {dropped} dropped: frames went missing")
        q, a = percentile(lat_quiet, 99), percentile(lat_attack, 99)
        # Loose on purpose (shared CI machines): only a real hold-up fails.
        if q is not None and a is not None and a > 4 * q + 0.1:
            failures.append(f"p99 under attack {a * 1000:.1f} ms against {q * 1000:.1f} ms quiet")
        if errors:
            failures.append(f"{len(errors)} client errors, first: {errors[0]}")
        if peak_kb / 1024 > args.max_rss_mb:
            failures.append(f"server peak RSS {peak_kb / 1024:.0f} MB > {args.max_rss_mb} MB")
        base_kb = server.rss[0][1] if server.rss else 0
        if (peak_kb - base_kb) / 1024 > FORMULA_MB:
            failures.append(
                f"server peak RSS {peak_kb / 1024:.0f} MB is {(peak_kb - base_kb) / 1024:.0f} MB over its "
                f"start, more than the formula's {FORMULA_MB} MB"
            )
        figures["failures"] = failures
        print(json.dumps(figures, indent=2))
        if args.json:
            with open(args.json, "w") as f:
                json.dump(figures, f, indent=2)
    finally:
        server.stop.set()
        stop_child(server.proc)
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures), file=sys.stderr)
        sys.exit(1)
    print("load test passed", file=sys.stderr)


if __name__ == "__main__":
    main()
