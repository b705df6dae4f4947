#!/usr/bin/env bash
# A small real dataset from the drawer with the Blender renderer: build the
# jobs, render a few 128x128 frames, killed half-way and run again, check the
# labels and that the second run went on where the first stopped (issues 4
# and 18's CI check).
# Usage: tools/ci_render_drawer.sh ASMC_BINARY VENV_DIR
set -euo pipefail
asmc="$1"
venv="$2"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

"$asmc" build examples/drawer/drawer.asm -o "$out/build" --samples 1
render=("$venv/bin/asmc-render" --jobs "$out/build/render/jobs.jsonl" --build-dir "$out/build"
  --out "$out/build/dataset" --shard 0/11 --size 128x128 --samples 4 --no-shadows --asmc "$asmc")
# Killed once two jobs are done, then run again: it goes on from there.
"${render[@]}" 2>/dev/null &
pid=$!
for _ in $(seq 600); do
  [ "$(find "$out/build/dataset/done" -name '*.json' 2>/dev/null | wc -l)" -ge 2 ] && break
  sleep 0.1
done
kill -9 "$pid"
wait "$pid" || true
"${render[@]}"
"$venv/bin/python" - "$out/build" <<'PY'
import json, math, pathlib, sys
build = pathlib.Path(sys.argv[1])
report = next((build / "dataset").glob("render_report*.json"))
r = json.loads(report.read_text())
rendered = r["rendered"]
assert rendered, "no frame was kept"
assert r["jobs_resumed"] >= 2 and r["jobs_done"] == r["jobs_planned"], (r["jobs_resumed"], r["jobs_done"])
assert not list(build.rglob("*.tmp")), "a temporary file left behind"
classes = json.loads((build / "runtime.json").read_text())["classes"]
# The pre-screen: every image of the shard kept, each with its newest part visible to asmc's rasteriser
# and to Cycles.
assert r["prescreen"] and r["short_states"] == {}, r["short_states"]
jobs = {}
for line in (build / "render" / "jobs.jsonl").read_text().splitlines()[1:]:
    if line.startswith('{"scene"'):
        scene = json.loads(line)["scene"]
        jobs[scene["state"]] = scene
for job in rendered:
    scene = jobs[job["state"]]
    # Without a newest part (the start state) the whole assembly must show.
    newest = [o["instance"] for o in scene["objects"] if o["role"] == "newest"] or [
        o["instance"] for o in scene["objects"] if o["role"] == "assembly"
    ]
    minimum = math.ceil(scene["min_visible_px"] * 128 * 128 / (scene["image"]["width"] * scene["image"]["height"]))
    for px in (job["prescreen_px"], job["visible_px"]):
        assert sum(px[n] for n in newest) >= minimum, (job["job"], newest, px, minimum)
for job in rendered:
    label = build / "dataset" / job["label"]
    image = build / "dataset" / job["image"]
    assert image.is_file(), image
    cls, cx, cy, w, h = label.read_text().split()
    assert int(cls) == job["class"] and classes[int(cls)]["index"] == job["class"], label
    cx, cy, w, h = map(float, (cx, cy, w, h))
    assert w > 0 and h > 0, label
    for lo, hi in ((cx - w / 2, cx + w / 2), (cy - h / 2, cy + h / 2)):
        assert -1e-6 <= lo and hi <= 1 + 1e-6, (label, lo, hi)
print(f"drawer dataset: {len(rendered)} frames rendered, {len(r['dropped'])} dropped, labels inside the image, "
      f"{r['jobs_resumed']} done before the kill not rendered again; pre-screen: "
      f"{r['draws_screened_out']} hidden viewpoints re-drawn, {r['renders_dropped']} of {r['renders']} renders dropped")
PY
