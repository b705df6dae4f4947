#!/usr/bin/env python3
"""Peak memory of `asmc serve` under 8 concurrent clients: a measurement only
(the load test proper lives elsewhere). Starts the server, lets N client
threads POST frames to /frame on their own sessions as fast as it answers,
samples the server's RSS every 10 ms and reads its high-water mark (VmHWM).

  python benches/runtime_serve_memory.py --asmc target/release/asmc --tables T --model M \
      --frames DIR --ort-lib LIB [--clients 8] [--seconds 20] [--workers 1]

Reports the RSS after loading (before any client), the peak, the model file
size, and the peak beyond the model (the target of issue 8 is < 300 MiB).
Standard library only.
"""

import argparse
import http.client
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path


def status_kib(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise KeyError(key)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthy(port, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"asmc serve exited with {proc.returncode}")
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=2)
            c.request("GET", "/health")
            r = c.getresponse()
            body = json.loads(r.read())
            if r.status == 200:
                return body
        except OSError:
            time.sleep(0.2)
    raise SystemExit("asmc serve did not become healthy")


def client(port, session, frames, stop, counts, lock):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    i = 0
    while not stop.is_set():
        body = frames[i % len(frames)]
        i += 1
        conn.request("POST", "/frame", body=body,
                     headers={"X-Asmc-Session": session, "Content-Type": "application/octet-stream"})
        r = conn.getresponse()
        r.read()
        with lock:
            counts[r.status] = counts.get(r.status, 0) + 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--asmc", required=True)
    ap.add_argument("--tables", required=True)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--frames", type=Path, required=True)
    ap.add_argument("--ort-lib", required=True)
    ap.add_argument("--backend", default="onnxruntime")
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seconds", type=float, default=20)
    ap.add_argument("--markdown", metavar="COMMAND", help="also print a BENCHMARKS.md row naming COMMAND")
    args = ap.parse_args()

    frames = [p.read_bytes() for p in sorted(args.frames.iterdir())
              if p.suffix.lower() in (".jpg", ".jpeg", ".png")]
    port = free_port()
    env = dict(os.environ, ORT_DYLIB_PATH=args.ort_lib)
    proc = subprocess.Popen([args.asmc, "serve", "--backend", args.backend, "--tables", args.tables,
                             "--model", str(args.model), "--listen", f"127.0.0.1:{port}",
                             "--workers", str(args.workers)],
                            env=env, stderr=subprocess.DEVNULL)
    try:
        wait_healthy(port, proc)
        idle_kib = status_kib(proc.pid, "VmRSS")
        stop, lock, counts, samples = threading.Event(), threading.Lock(), {}, []
        threads = [threading.Thread(target=client, args=(port, f"client{i}", frames, stop, counts, lock))
                   for i in range(args.clients)]
        for t in threads:
            t.start()
        t_end = time.monotonic() + args.seconds
        while time.monotonic() < t_end:
            samples.append(status_kib(proc.pid, "VmRSS"))
            time.sleep(0.01)
        stop.set()
        for t in threads:
            t.join()
        peak_kib = status_kib(proc.pid, "VmHWM")
    finally:
        proc.terminate()
        proc.wait()
    mib = 1024.0
    model_mib = args.model.stat().st_size / 2**20
    result = {
        "clients": args.clients, "workers": args.workers, "seconds": args.seconds,
        "replies": {str(k): v for k, v in sorted(counts.items())},
        "idle_rss_mib": idle_kib / mib, "peak_rss_mib": peak_kib / mib,
        "max_sampled_rss_mib": max(samples) / mib, "model_file_mib": model_mib,
        "peak_beyond_model_mib": peak_kib / mib - model_mib,
        "peak_beyond_idle_mib": (peak_kib - idle_kib) / mib,
    }
    print(json.dumps(result))
    if args.markdown:
        r = result
        print("\n| `asmc serve`, %d clients posting JPEG frames for %.0f s, %d worker(s) | RSS after load | peak RSS "
              "(VmHWM) | model file | peak beyond the model (target < 300 MiB) | replies | command |" %
              (r["clients"], r["seconds"], r["workers"]))
        print("|---|---|---|---|---|---|---|")
        print(f"| {args.backend} | {r['idle_rss_mib']:.0f} MiB | {r['peak_rss_mib']:.0f} MiB | "
              f"{r['model_file_mib']:.1f} MiB | {r['peak_beyond_model_mib']:.0f} MiB | "
              + ", ".join(f"{v} x {k}" for k, v in r["replies"].items()) + f" | `{args.markdown}` |")
    return 0 if result["peak_beyond_model_mib"] < 300 else 1


if __name__ == "__main__":
    sys.exit(main())
