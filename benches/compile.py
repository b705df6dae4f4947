#!/usr/bin/env python3
"""Compile benchmarks: `asmc check` and `asmc build` on generated assemblies
of 25 to 800 parts (benches/gen_assembly.py), and the parse throughput of
`asmc check` against serde_json reading the same model as JSON
(benches/json_model.rs).

Every figure is a median over --runs runs of the command as a process:
wall time, CPU time (user + sys, steadier than wall on a shared machine),
and peak resident memory (the child's getrusage maxrss). Prints Markdown
tables, each row with the command that made it; --markdown also writes them
to a file.

    cargo build --release --bin asmc --example json_model
    python3 benches/compile.py                       # all sizes, 3 runs
    python3 benches/compile.py --sizes 25,50 --runs 1 --skip-parse
"""

import argparse
import os
import re
import shlex
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GEN = ROOT / "bench" / "gen_assembly.py"


def run(cmd, timeout):
    """(wall s, cpu s, max rss bytes, stdout, stderr) of one run of `cmd`,
    or None when it ran past `timeout`."""
    out_path, err_path = Path("/tmp") / f"asmc-bench-{os.getpid()}.out", Path("/tmp") / f"asmc-bench-{os.getpid()}.err"
    with open(out_path, "wb") as out, open(err_path, "wb") as err:
        start = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=out, stderr=err, cwd=ROOT)
        deadline = start + timeout
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                os.wait4(p.pid, 0)
                return None
            time.sleep(0.002)
        wall = time.perf_counter() - start
    stdout, stderr = out_path.read_text(), err_path.read_text()
    out_path.unlink()
    err_path.unlink()
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        sys.exit(f"`{shlex.join(map(str, cmd))}` failed ({code}):\n{stderr}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024, stdout, stderr


def measure(cmd, runs, timeout):
    """Medians of wall and CPU time, the largest peak RSS, and the last
    run's output; None when a run timed out."""
    results = []
    for _ in range(runs):
        r = run(cmd, timeout)
        if r is None:
            return None
        results.append(r)
    return {
        "wall": statistics.median(r[0] for r in results),
        "cpu": statistics.median(r[1] for r in results),
        "rss": max(r[2] for r in results),
        "stdout": results[-1][3],
        "stderr": results[-1][4],
    }


def generate(parts, out_dir, *extra):
    done = subprocess.run(
        [sys.executable, str(GEN), str(parts), str(out_dir), *extra],
        check=True, capture_output=True, text=True, cwd=ROOT,
    )
    return Path(done.stdout.strip())


def rel(p):
    try:
        return str(Path(p).resolve().relative_to(ROOT))
    except ValueError:
        return str(p)


def mib(b):
    return f"{b / 2**20:.0f} MiB"


def secs(s):
    return f"{s:.3f} s" if s < 10 else f"{s:.1f} s"


def compile_tables(args, work):
    """The scaling table of check and build, and the raw rows."""
    rows = []
    for n in args.sizes:
        asm = generate(n, work)
        check_cmd = [args.asmc, "check", rel(asm)]
        graph_cmd = [args.asmc, "graph", rel(asm), "--format", "dot",
                     "--max-states", str(args.max_states)]
        out = work / f"out_{n}"
        build_cmd = [args.asmc, "build", rel(asm), "-o", rel(out), "--samples", "1",
                     "--max-states", str(args.max_states)]
        check = measure(check_cmd, args.runs, args.timeout)
        graph = measure(graph_cmd, args.runs, args.timeout)
        build = measure(build_cmd, args.runs, args.timeout)
        states = None
        if build:
            m = re.search(r"(\d+) correct states, (\d+) error states, (\d+) candidates dropped", build["stderr"])
            states = tuple(map(int, m.groups())) if m else None
            build["bytes"] = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
            if not args.keep:
                shutil.rmtree(out)
        rows.append((n, [("check", check_cmd, check), ("graph", graph_cmd, graph),
                         ("build", build_cmd, build)], states))
        print(f"{n} parts: check {check and secs(check['wall'])}, graph {graph and secs(graph['wall'])}, "
              f"build {build and secs(build['wall'])}, states {states}", file=sys.stderr)
    lines = [
        f"Assemblies from `python3 benches/gen_assembly.py N {rel(work)}`; "
        f"median of {args.runs} runs; CPU = user + sys; RSS = peak resident memory; "
        "x2 = time over the time at half the parts. `asmc graph --format dot` "
        "generates the extended graph and prints only its DOT (linear in the states); "
        "`asmc build` also writes every artifact (graph.json and the render jobs list "
        "every placed part of every state, so they grow with states x parts).",
        "",
        "| parts | command | wall | CPU | x2 (wall) | x2 (CPU) | peak RSS | states (correct + error) | written |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    previous = {}
    for n, runs, states in rows:
        for what, cmd, r in runs:
            cmd_text = "`" + shlex.join(["asmc", *map(str, cmd[1:])]) + "`"
            if r is None:
                lines.append(f"| {n} | {cmd_text} | > {args.timeout:.0f} s | | | | | | |")
                previous.pop(what, None)
                continue
            half = previous.get(what)
            x2w = x2c = ""
            if half and half[0] * 2 == n:
                x2w = f"{r['wall'] / half[1]['wall']:.2f}"
                x2c = f"{r['cpu'] / half[1]['cpu']:.2f}"
            st = written = ""
            if what == "build":
                if states:
                    st = f"{states[0]} + {states[1]} ({states[2]} dropped)"
                written = f"{r['bytes'] / 1e6:.0f} MB"
            lines.append(f"| {n} | {cmd_text} | {secs(r['wall'])} | {secs(r['cpu'])} | {x2w} | {x2c} | {mib(r['rss'])} | {st} | {written} |")
            previous[what] = (n, r)
    return "\n".join(lines)


def parse_table(args, work):
    """`asmc check` against serde_json on the same model."""
    json_path = work / f"plates_{args.parse_parts}.json"
    asm = generate(args.parse_parts, work, "--distinct", "--shapes", "--json", str(json_path))
    check_cmd = [args.asmc, "check", rel(asm)]
    json_cmd = [args.json_model, rel(json_path)]
    check = measure(check_cmd, args.runs, args.timeout)
    peer = measure(json_cmd, args.runs, args.timeout)
    a_bytes, j_bytes = asm.stat().st_size, json_path.stat().st_size
    lines = [
        f"One model of {args.parse_parts} parts, each declared on its own with primitive shapes "
        f"(`python3 benches/gen_assembly.py {args.parse_parts} {rel(work)} --distinct --shapes --json {rel(json_path)}`): "
        f"{a_bytes / 1e6:.2f} MB of .asm, {j_bytes / 1e6:.2f} MB of JSON. `asmc check` parses, resolves "
        "and checks; `json_model` only deserializes into typed structs. Median of "
        f"{args.runs} runs.",
        "",
        "| reader | command | wall | MB/s | peak RSS |",
        "|---|---|---|---|---|",
    ]
    for name, cmd, r, size in (("asmc check", check_cmd, check, a_bytes),
                               ("serde_json", json_cmd, peer, j_bytes)):
        cmd_text = "`" + shlex.join([Path(cmd[0]).name if name == "asmc check" else rel(cmd[0]), *map(str, cmd[1:])]) + "`"
        if r is None:
            lines.append(f"| {name} | {cmd_text} | > {args.timeout} s | | |")
            continue
        lines.append(f"| {name} | {cmd_text} | {secs(r['wall'])} | {size / 1e6 / r['wall']:.1f} | {mib(r['rss'])} |")
    if check and peer:
        ratio = (a_bytes / check["wall"]) / (j_bytes / peer["wall"])
        lines += ["", f"Throughput of `asmc check` / serde_json: {ratio:.2f} "
                      f"(time for the same model: {check['wall'] / peer['wall']:.2f}x serde_json's)."]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--asmc", default=str(ROOT / "target/release/asmc"))
    ap.add_argument("--json-model", default=str(ROOT / "target/release/examples/json_model"))
    ap.add_argument("--sizes", default="25,50,100,200,400,800",
                    type=lambda s: [int(x) for x in s.split(",")])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per run")
    ap.add_argument("--max-states", type=int, default=100_000)
    ap.add_argument("--parse-parts", type=int, default=10_000,
                    help="parts of the parse model (asmc allows at most 10,000 instances)")
    ap.add_argument("--skip-parse", action="store_true")
    ap.add_argument("--skip-compile", action="store_true")
    ap.add_argument("--work", type=Path, default=ROOT / "target/bench-compile")
    ap.add_argument("--markdown", type=Path, help="also write the tables here")
    ap.add_argument("--keep", action="store_true", help="keep the build directories")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    parts = []
    if not args.skip_compile:
        parts.append(compile_tables(args, args.work))
    if not args.skip_parse:
        parts.append(parse_table(args, args.work))
    text = "\n\n".join(parts) + "\n"
    print(text)
    if args.markdown:
        args.markdown.write_text(text)


if __name__ == "__main__":
    main()
