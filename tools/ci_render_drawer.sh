#!/usr/bin/env bash
# A small real dataset from the drawer with the Blender renderer: build the
# jobs, render a few 64x64 frames, check the labels (issue 4's CI check).
# Usage: tools/ci_render_drawer.sh ASMC_BINARY VENV_DIR
set -euo pipefail
asmc="$1"
venv="$2"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

"$asmc" build examples/drawer/drawer.asm -o "$out/build" --samples 1
"$venv/bin/asmc-render" --jobs "$out/build/render/jobs.jsonl" --build-dir "$out/build" \
  --out "$out/build/dataset" --shard 0/11 --size 64x64 --samples 4 --no-shadows
"$venv/bin/python" - "$out/build" <<'PY'
import json, pathlib, sys
build = pathlib.Path(sys.argv[1])
report = next((build / "dataset").glob("render_report*.json"))
r = json.loads(report.read_text())
rendered = r["rendered"]
assert rendered, "no frame was kept"
classes = json.loads((build / "runtime.json").read_text())["classes"]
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
print(f"drawer dataset: {len(rendered)} frames rendered, {len(r['dropped'])} dropped, labels inside the image")
PY
