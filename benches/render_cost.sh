#!/usr/bin/env bash
# What a kept training image costs the Blender renderer, before and after issue 24 (2 denoised samples and the pre-screen
# instead of 16 plain ones), and what the drawer's and the toy car's datasets would cost at their defaults.
#
#   bash benches/render_cost.sh ASMC VENV [WORK_DIR]
#
# ASMC is an asmc binary, VENV a render venv (bash render/setup.sh VENV), WORK_DIR a scratch folder
# (default: a new temporary one, removed at the end unless KEEP=1). It builds the drawer, takes the first
# image of each of STATES states spread evenly over its classes, renders them at SIZE with
#   (a) the settings before issue 24: OLD_ARGS (--samples 16 --no-denoise --adaptive-threshold 0)
#   (b) the renderer's defaults, plus NEW_ARGS (empty by default),
# both with RENDER_ARGS (any other renderer flags, e.g. a visibility pre-screen's), and prints per setting
# the CPU seconds (user + sys of the renderer process and its `asmc visibility`, /usr/bin/time) per kept
# image, the share of jobs dropped and of Cycles renders dropped, and the CPU hours the drawer's and the toy
# car's full datasets (images per state x states, as `asmc build` writes them at their defaults, every one
# kept) would take at that cost. A job dropped by the renderer still
# costs what it cost: CPU per kept image is all CPU over the images kept. The CPU includes the renderer's start
# (bpy's import, about a second), so a run of few small frames overstates the cost per frame; the projection
# to the examples' own image size scales by the pixels, which holds near the measured size only.
#
# Environment: SIZE (default 512x512), STATES (12), THREADS (0: all cores), RENDER_ARGS, OLD_ARGS, NEW_ARGS,
# KEEP=1 to keep WORK_DIR. About 6 minutes on 2 cores at the defaults; SIZE=256x256 STATES=4 for a quick look.
# Example: RENDER_ARGS="--no-shadows" bash benches/render_cost.sh target/release/asmc .venv-render
set -euo pipefail

# shellcheck source=benches/render_lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/render_lib.sh"
render_bench_init render_cost.sh '2,20p' "$@"
states="${STATES:-12}"
old_args="${OLD_ARGS:---samples 16 --no-denoise --adaptive-threshold 0}"
new_args="${NEW_ARGS:-}"

cd "$root"
echo "render_cost.sh: asmc $("$asmc" --version 2>/dev/null || echo '?'), bpy in $venv, $(nproc) cores, size $size" >&2

# The full datasets' sizes: every image line of a default build (no pictures: they do not change the jobs).
"$asmc" build examples/drawer/drawer.asm -o "$work/drawer" --no-pictures >/dev/null
"$asmc" build examples/toy_car/toy_car.asm -o "$work/toy_car" --no-pictures >/dev/null

# The fixed set: the first image of STATES states spread over the drawer's classes (in class order).
render_bench_subset "$work/drawer/render/jobs.jsonl" "$work/subset.jsonl" "$states" 1

# shellcheck disable=SC2086
render_bench_run old $old_args
# shellcheck disable=SC2086
render_bench_run new $new_args

"$py" - "$work" "$size" "$old_args" "$new_args $render_args" <<'EOF'
import json, sys
from pathlib import Path

work, size, old_args, new_args = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
w, h = map(int, size.split("x"))

def dataset(build):
    states = images = 0
    image = None
    with open(build / "render" / "jobs.jsonl", encoding="utf-8") as f:
        f.readline()
        for line in f:
            if line.startswith('{"scene":'):
                states += 1
                image = image or json.loads(line)["scene"]["image"]
            else:
                images += 1
    return states, images, (image["width"], image["height"])

sets = {name: dataset(work / name) for name in ("drawer", "toy_car")}
print(f"render cost at {size} ({', '.join(f'{k}: {s} states, {i} images, {iw}x{ih} by default' for k, (s, i, (iw, ih)) in sets.items())})")
rows = []
for name, args in (("old", old_args), ("new", "defaults " + new_args.strip())):
    user, sys_, wall = map(float, (work / f"{name}.cpu").read_text().split()[-4:-1])
    report = json.loads((work / name / "render_report.json").read_text())
    kept, dropped = len(report["rendered"]), len(report["dropped"])
    cpu = user + sys_
    per_job, per_kept = cpu / (kept + dropped), cpu / kept if kept else float("nan")
    print(f"\n({name}) {args.strip()}: samples {report['samples']}, denoise {report.get('denoise')}, "
          f"adaptive {report.get('adaptive_threshold')}, shadows {report['shadows']}")
    print(f"  {kept + dropped} jobs, {kept} kept, {dropped} dropped ({100 * dropped / (kept + dropped):.0f}%): "
          f"{cpu:.1f} CPU s ({user:.1f} user + {sys_:.1f} sys), {wall:.1f} s wall; "
          f"{per_kept:.2f} CPU s per kept image, {per_job:.2f} per job; "
          f"mean render {report['timing']['mean_render_s']:.2f} s wall")
    renders = report.get("renders", kept + dropped)
    renders_dropped = report.get("renders_dropped", dropped)
    print(f"  Cycles renders: {renders}, of which dropped after rendering {renders_dropped} "
          f"({100 * renders_dropped / renders:.0f}%); viewpoints screened out unrendered: "
          f"{report.get('draws_screened_out', 0)}; states short: {len(report.get('short_states', {}))}")
    # A full dataset keeps every image: its cost is the images times the CPU per kept image.
    for k, (states, images, (iw, ih)) in sets.items():
        hours = images * per_kept / 3600
        print(f"  {k}: {images} images x {per_kept:.2f} s = {hours:,.0f} CPU h at {size}"
              f" (~{hours * iw * ih / (w * h):,.0f} CPU h at its {iw}x{ih}, scaled by the pixels)")
    rows.append(per_kept)
if all(rows):
    print(f"\nnew / old CPU per kept image: {rows[1] / rows[0]:.2f} ({rows[0] / rows[1]:.1f}x cheaper)")
EOF
