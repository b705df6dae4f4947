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
# and per wall second of the whole process (bpy's start included) over CORES, its peak RSS, the report's
# split of the jobs' time (docs/formats.md, timing) and the share of it outside Cycles' sampling; then the
# speed-up of the reused scene, whether both runs wrote the same labels and images, and the denoiser's share
# of the sampling (Cycles reports no progress of its own for it: the difference of sample_s with and
# without it).
#
# Environment: SIZE (default 512x512), STATES (4), PER_STATE (3), THREADS (0: all cores), CORES (default:
# THREADS, else nproc), RENDER_ARGS, DENOISER_RUN (1), KEEP=1 to keep WORK_DIR. About 4 minutes on 2 busy
# cores at the defaults.
set -euo pipefail

# shellcheck source=benches/render_lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/render_lib.sh"
render_bench_init render_throughput.sh '2,23p' "$@"
states="${STATES:-4}"
per_state="${PER_STATE:-3}"
if [ "$threads" -gt 0 ]; then cores="${CORES:-$threads}"; else cores="${CORES:-$(nproc)}"; fi

cd "$root"
echo "render_throughput.sh: asmc $("$asmc" --version 2>/dev/null || echo '?'), bpy in $venv, $(nproc) cores" \
  "(counted: $cores), size $size" >&2
"$asmc" build examples/drawer/drawer.asm -o "$work/drawer" --no-pictures >/dev/null

render_bench_subset "$work/drawer/render/jobs.jsonl" "$work/subset.jsonl" "$states" "$per_state"

render_bench_run per_image --asmc "$asmc" --scene-per-image
render_bench_run reused --asmc "$asmc"
[ "${DENOISER_RUN:-1}" = 0 ] || render_bench_run no_denoiser --asmc "$asmc" --no-denoise

"$py" - "$work" "$size" "$cores" <<'EOF'
import json, sys
from pathlib import Path

work, size, cores = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
rates, sample_s = {}, {}
runs = [("per_image", "one scene per image (--scene-per-image)"), ("reused", "one scene for the run")]
if (work / "no_denoiser.cpu").is_file():
    runs.append(("no_denoiser", "one scene for the run, --no-denoise"))
for name, what in runs:
    user, sys_, wall, rss_kb = map(float, (work / f"{name}.cpu").read_text().split()[-4:])
    report = json.loads((work / name / "render_report.json").read_text())
    kept, jobs = len(report["rendered"]), report["jobs_done"]
    t = report["timing"]
    jobs_s = sum(e["seconds"] for e in report["rendered"] + report["dropped"])
    rates[name] = (kept / (user + sys_), kept / wall / cores)
    sample_s[name] = t["stages_s"]["sample_s"]
    print(f"({name}) {what}, {size}, samples {report['samples']}, denoise {report['denoise']}: "
          f"{kept} kept of {jobs} jobs, {report['renders']} Cycles renders")
    print(f"  {user + sys_:.1f} CPU s, {wall:.1f} s wall: kept images/s per core {rates[name][0]:.4f} by CPU, "
          f"{rates[name][1]:.4f} by wall ({(user + sys_) / kept:.2f} CPU s, {wall / kept:.2f} s wall per kept image), "
          f"peak RSS {rss_kb / 1024:.0f} MB")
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
