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
# them at SIZE with the renderer's defaults plus RENDER_ARGS, ROUNDS times with --scene-per-image and as
# often without, alternating (ABBA...), then (unless DENOISER_RUN=0) once reused with --no-denoise. It prints
# per way, over its runs, the kept images per second per core, both per CPU second (user + sys of the
# renderer and its `asmc visibility`, /usr/bin/time) and per wall second of the whole process (bpy's start
# included) over CORES, the peak RSS, the report's split of the jobs' time (docs/formats.md, timing) and
# the share of it outside Cycles' sampling; then the speed-up of the reused scene, whether every run wrote
# the same labels and images, and the denoiser's share of the sampling (Cycles reports no progress of its
# own for it: the difference of sample_s with and without it).
#
# Environment: SIZE (default 512x512), STATES (4), PER_STATE (3), THREADS (0: all cores), CORES (default:
# THREADS, else nproc), RENDER_ARGS, ROUNDS (2), DENOISER_RUN (1), KEEP=1 to keep WORK_DIR. About 6 minutes
# on 2 busy cores at the defaults.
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

# The two ways alternate, ABBA..., so a load that drifts on a shared machine weighs on both alike.
rounds="${ROUNDS:-2}"
for r in $(seq "$rounds"); do
  if [ $((r % 2)) = 1 ]; then order="per_image reused"; else order="reused per_image"; fi
  for way in $order; do
    if [ "$way" = per_image ]; then
      render_bench_run "per_image.$r" --asmc "$asmc" --scene-per-image
    else
      render_bench_run "reused.$r" --asmc "$asmc"
    fi
  done
done
[ "${DENOISER_RUN:-1}" = 0 ] || render_bench_run no_denoiser.1 --asmc "$asmc" --no-denoise

"$py" - "$work" "$size" "$cores" "$rounds" <<'EOF'
import json, sys
from pathlib import Path

work, size, cores, rounds = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
ORDER = ("setup_s", "load_s", "build_s", "sync_s", "sample_s", "exr_write_s", "exr_read_s", "write_s")


def measure(run):
    user, sys_, wall, rss_kb = map(float, (work / f"{run}.cpu").read_text().split()[-4:])
    report = json.loads((work / run / "render_report.json").read_text())
    jobs = report["rendered"] + report["dropped"]
    return {"cpu": user + sys_, "wall": wall, "rss_mb": rss_kb / 1024, "kept": len(report["rendered"]),
            "jobs": len(jobs), "renders": report["renders"], "jobs_s": sum(e["seconds"] for e in jobs),
            "stages": report["timing"]["stages_s"], "report": report}


rates, sample_s = {}, {}
ways = [("per_image", "one scene per image (--scene-per-image)", rounds), ("reused", "one scene for the run", rounds)]
if (work / "no_denoiser.1.cpu").is_file():
    ways.append(("no_denoiser", "one scene for the run, --no-denoise", 1))
for way, what, n in ways:
    runs = [measure(f"{way}.{r}") for r in range(1, n + 1)]
    total = {k: sum(m[k] for m in runs) for k in ("cpu", "wall", "kept", "jobs", "renders", "jobs_s")}
    stages = {k: sum(m["stages"][k] for m in runs) for k in ORDER}
    kept = total["kept"]
    rates[way] = (kept / total["cpu"], kept / total["wall"] / cores)
    sample_s[way] = stages["sample_s"] / n
    report = runs[0]["report"]
    per_run = ", ".join(f"{m['cpu'] / m['kept']:.2f}" for m in runs)
    print(f"({way}) {what}, {size}, samples {report['samples']}, denoise {report['denoise']}, {n} run(s): "
          f"{kept} kept of {total['jobs']} jobs, {total['renders']} Cycles renders")
    print(f"  {total['cpu']:.1f} CPU s, {total['wall']:.1f} s wall: kept images/s per core {rates[way][0]:.4f} by CPU, "
          f"{rates[way][1]:.4f} by wall ({total['cpu'] / kept:.2f} CPU s, {total['wall'] / kept:.2f} s wall per kept "
          f"image; by run {per_run} CPU s); peak RSS {max(m['rss_mb'] for m in runs):.0f} MB")
    split = ", ".join(f"{k[:-2]} {stages[k] / total['jobs_s']:.1%}" for k in ORDER)
    rest = 1 - sum(stages.values()) / total["jobs_s"]
    print(f"  jobs' {total['jobs_s']:.1f} s: {split}, other (planning, pre-screen) {rest:.1%}")
    print(f"  outside Cycles' sampling: {1 - stages['sample_s'] / total['jobs_s']:.1%} of the jobs' time")
by_cpu, by_wall = (rates["reused"][i] / rates["per_image"][i] for i in (0, 1))
print(f"\nspeed-up of the reused scene: {by_cpu:.2f}x images per CPU second, {by_wall:.2f}x per wall second")
if "no_denoiser" in sample_s:
    share = 1 - sample_s["no_denoiser"] / sample_s["reused"]
    print(f"the denoiser: about {share:.0%} of sample_s ({sample_s['reused']:.1f} s a run with it, "
          f"{sample_s['no_denoiser']:.1f} s without)")


def files(run, kind):
    return {p.relative_to(work / run / kind): p.read_bytes() for p in (work / run / kind).rglob("*") if p.is_file()}


for kind in ("labels", "images"):
    a = files("per_image.1", kind)
    for run in [f"{way}.{r}" for r in range(1, rounds + 1) for way in ("per_image", "reused")][1:]:
        b = files(run, kind)
        same = sum(a[k] == b.get(k) for k in a)
        print(f"{kind}: {same} of {len(a)} files of per_image.1 the same bytes in {run}"
              + ("" if a.keys() == b.keys() else f" (other files: {sorted(map(str, a.keys() ^ b.keys()))})"))
EOF
