#!/usr/bin/env bash
# The Blender renderer's throughput (issue 18): images per second per core with one scene reused for the whole
# run against one scene set up per image (--scene-per-image, the renderer as it was), and where an image's time
# goes.
#
#   bash benches/render_throughput.sh ASMC VENV [WORK_DIR]
#
# ASMC is an asmc binary (it builds the drawer and pre-screens the draws), VENV a render venv
# (bash render/setup.sh VENV), WORK_DIR a scratch folder (default: a new temporary one, removed at the end
# unless KEEP=1). It builds the drawer, takes PER_STATE consecutive images of each of STATES states spread
# evenly over it (a run renders a state's images one after another, as the jobs file lists them), renders
# them at SIZE with the renderer's defaults plus RENDER_ARGS, once with --scene-per-image and once without,
# then (unless DENOISER_RUN=0) once more reused with --no-denoise, and prints per run the kept images per
# second per core, both per CPU second (user + sys of the renderer and its `asmc visibility`, /usr/bin/time)
# and per wall second of the whole process (bpy's start included) over CORES, the report's split of the
# jobs' time (docs/formats.md, timing) and the share of it outside Cycles' sampling; then the speed-up of the
# reused scene, whether both runs wrote the same labels and images, and the denoiser's share of the sampling
# (Cycles reports no progress of its own for it: the difference of sample_s with and without it).
#
# Environment: SIZE (default 512x512), STATES (4), PER_STATE (3), THREADS (0: all cores), CORES (default:
# THREADS, else nproc), RENDER_ARGS, DENOISER_RUN (1), KEEP=1 to keep WORK_DIR. About 4 minutes on 2 busy
# cores at the defaults.
set -euo pipefail

if [ $# -lt 2 ]; then
  sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
fi
asmc="$(realpath "$1")"
venv="$(realpath "$2")"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
size="${SIZE:-512x512}"
states="${STATES:-4}"
per_state="${PER_STATE:-3}"
threads="${THREADS:-0}"
if [ "$threads" -gt 0 ]; then cores="${CORES:-$threads}"; else cores="${CORES:-$(nproc)}"; fi
render_args="${RENDER_ARGS:-}"
if [ $# -ge 3 ]; then
  mkdir -p "$3"
  work="$(realpath "$3")"
else
  work="$(mktemp -d -t asmc-render-throughput.XXXXXX)"
  [ "${KEEP:-0}" = 1 ] || trap 'rm -rf "$work"' EXIT
fi
py="$venv/bin/python"
[ -x "$py" ] || { echo "render_throughput.sh: no python in $venv (bash render/setup.sh $venv)" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "render_throughput.sh: needs /usr/bin/time (GNU time)" >&2; exit 2; }

cd "$root"
echo "render_throughput.sh: asmc $("$asmc" --version 2>/dev/null || echo '?'), bpy in $venv, $(nproc) cores" \
  "(counted: $cores), size $size" >&2
"$asmc" build examples/drawer/drawer.asm -o "$work/drawer" --no-pictures >/dev/null

"$py" - "$work/drawer/render/jobs.jsonl" "$work/subset.jsonl" "$states" "$per_state" <<'EOF'
import json, sys
src, dst, n, per = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
with open(src, encoding="utf-8") as f:
    header, lines = f.readline(), f.readlines()
scenes = [i for i, line in enumerate(lines) if line.startswith('{"scene":')]
n = min(n, len(scenes))
pick = sorted({scenes[round(k * (len(scenes) - 1) / max(n - 1, 1))] for k in range(n)})
with open(dst, "w", encoding="utf-8") as out:
    out.write(header)
    for i in pick:
        out.write("".join(lines[i : i + 1 + per]))  # the scene line and its first images (a state has more)
print(f"render_throughput.sh: {per} images of each of the states "
      + " ".join(json.loads(lines[i])["scene"]["state"] for i in pick), file=sys.stderr)
EOF

run_one() {  # NAME ARGS...: render the subset into WORK/NAME, CPU and wall seconds into WORK/NAME.cpu
  local name="$1"
  shift
  rm -rf "${work:?}/$name"
  # shellcheck disable=SC2086  # RENDER_ARGS is a list of flags
  /usr/bin/time -f "%U %S %e" -o "$work/$name.cpu" \
    "$venv/bin/asmc-render" --jobs "$work/subset.jsonl" --build-dir "$work/drawer" --out "$work/$name" \
    --size "$size" --threads "$threads" --asmc "$asmc" "$@" $render_args 2>"$work/$name.log" ||
    { tail -20 "$work/$name.log" >&2; exit 1; }
}

run_one per_image --scene-per-image
run_one reused
[ "${DENOISER_RUN:-1}" = 0 ] || run_one no_denoiser --no-denoise

"$py" - "$work" "$size" "$cores" <<'EOF'
import json, sys
from pathlib import Path

work, size, cores = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
rates, sample_s = {}, {}
runs = [("per_image", "one scene per image (--scene-per-image)"), ("reused", "one scene for the run")]
if (work / "no_denoiser.cpu").is_file():
    runs.append(("no_denoiser", "one scene for the run, --no-denoise"))
for name, what in runs:
    user, sys_, wall = map(float, (work / f"{name}.cpu").read_text().split()[-3:])
    report = json.loads((work / name / "render_report.json").read_text())
    kept, jobs = len(report["rendered"]), report["jobs_done"]
    t = report["timing"]
    jobs_s = sum(e["seconds"] for e in report["rendered"] + report["dropped"])
    rates[name] = (kept / (user + sys_), kept / wall / cores)
    sample_s[name] = t["stages_s"]["sample_s"]
    print(f"({name}) {what}, {size}, samples {report['samples']}, denoise {report['denoise']}: "
          f"{kept} kept of {jobs} jobs, {report['renders']} Cycles renders")
    print(f"  {user + sys_:.1f} CPU s, {wall:.1f} s wall: kept images/s per core {rates[name][0]:.4f} by CPU, "
          f"{rates[name][1]:.4f} by wall ({(user + sys_) / kept:.2f} CPU s, {wall / kept:.2f} s wall per kept image)")
    order = ("setup_s", "load_s", "build_s", "sync_s", "sample_s", "exr_write_s", "exr_read_s", "write_s")
    split = ", ".join(f"{k[:-2]} {t['stages_s'][k] / jobs_s:.1%}" for k in order)
    rest = 1 - sum(t["stages_s"].values()) / jobs_s
    print(f"  jobs' {jobs_s:.1f} s: {split}, other (planning, pre-screen) {rest:.1%}")
    print(f"  outside Cycles' sampling: {t['outside_sampling_share']:.1%} of the jobs' time")
by_cpu, by_wall = (rates["reused"][i] / rates["per_image"][i] for i in (0, 1))
print(f"\nspeed-up of the reused scene: {by_cpu:.2f}x images per CPU second, {by_wall:.2f}x per wall second")
if "no_denoiser" in sample_s:
    share = 1 - sample_s["no_denoiser"] / sample_s["reused"]
    print(f"the denoiser: about {share:.0%} of sample_s ({sample_s['reused']:.1f} s with it, "
          f"{sample_s['no_denoiser']:.1f} s without)")

def files(name, kind):
    return {p.relative_to(work / name / kind): p.read_bytes() for p in (work / name / kind).rglob("*") if p.is_file()}

for kind in ("labels", "images"):
    a, b = files("per_image", kind), files("reused", kind)
    same = sum(a[k] == b.get(k) for k in a)
    print(f"{kind}: {same} of {len(a)} files the same bytes in both runs" + ("" if a.keys() == b.keys() else
          f" (different sets of files: {sorted(map(str, a.keys() ^ b.keys()))})"))
EOF
