#!/usr/bin/env bash
# The training package's unit tests, then
# build -> render -> asmc-train -> asmc run / asmc eval, at tiny scale on the CPU (issue 10's CI check):
# 80 64x64 drawer frames of 8 states (10 each, so SupCon has positives in a batch), a yolov8n-sized state-aware + SupCon model for 2 epochs, its ONNX export
# (with the embedding output and its statistics, checked with ONNX Runtime) run by `asmc run` (events must come out)
# and evaluated by `asmc eval --model` on the test split.
# Mixed training (issue 22): no photos ship with asmc, so a second render of the same build with other seeds
# and fewer samples per pixel stands in for real images; the run mixes 10 % of it in, `asmc eval --real` scores it.
# Usage: tools/ci_train.sh ASMC_BINARY RENDER_VENV [TRAIN_VENV]
# TRAIN_VENV (default .venv-train) gets `pip install -c train/constraints.txt -e 'train/[test]'` (a no-op
# when it is up to date); ASMC_TRAIN_PIP_ARGS adds pip arguments (e.g. a CPU-only torch index) to that install.
# The training tests compare tract and ONNX Runtime with PyTorch through target/debug/examples/raw_output
# (built by `cargo test --all-targets`, or here when missing), and `asmc eval --multi-label` (ASMC_BINARY)
# with ultralytics' validator.
set -euo pipefail
asmc="$(realpath "$1")"
render_venv="$2"
train_venv="${3:-.venv-train}"
cd "$(dirname "$0")/.."
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

[ -x "$train_venv/bin/python" ] || python3 -m venv "$train_venv"
# shellcheck disable=SC2086  # ASMC_TRAIN_PIP_ARGS is a list of words
"$train_venv/bin/python" -m pip install --disable-pip-version-check --quiet ${ASMC_TRAIN_PIP_ARGS:-} \
  -c train/constraints.txt -e 'train/[test]'
[ -x target/debug/examples/raw_output ] || cargo build --quiet --example raw_output
start=$SECONDS
CI="${CI:-1}" ASMC_BINARY="$asmc" ASMC_RAW_OUTPUT="$PWD/target/debug/examples/raw_output" "$train_venv/bin/python" -m unittest discover -s train/tests -t train 2>"$out/unittest.log" \
  || { tail -n 40 "$out/unittest.log"; exit 1; }
tail -n 3 "$out/unittest.log"
echo "unit tests in $((SECONDS - start)) s"

"$asmc" build examples/drawer/drawer.asm -o "$out/build" --samples 10 --sequences 1 --hold 10..10 >/dev/null
# The start, the first steps and errors made in them: the dataset keeps all 88 classes, 8 have images;
# the sequences are cut to the same states (errors made and repaired on the way, 290 frames).
"$render_venv/bin/python" - "$out/build/render" <<'PY'
import pathlib, sys
from asmc_render import jobs, sequences
render = pathlib.Path(sys.argv[1])
keep = {0, 1, 2, 3, 4, 42, 44, 46}
jobs.keep_classes(render / "jobs.jsonl", render / "ci-jobs.jsonl", keep)
sequences.keep_classes(render / "sequences.jsonl", render / "ci-sequences.jsonl", keep)
PY
"$render_venv/bin/asmc-render" --jobs "$out/build/render/ci-jobs.jsonl" --build-dir "$out/build" \
  --out "$out/build/dataset" --size 64x64 --samples 4 --no-shadows --asmc "$asmc" 2>"$out/render.log" \
  || { tail -n 20 "$out/render.log"; exit 1; }
echo "built and rendered after $((SECONDS - start)) s: $(ls "$out/build/dataset/images/train" | wc -l) train," \
  "$(ls "$out/build/dataset/images/test" | wc -l) test frames"

# The stand-in for photos: the same scenes with other seeds (other poses, lights, backgrounds, camera draws) at
# 2 samples per pixel, 3 training and 2 test images a state, converted to the real-image layout
# (docs/formats.md, "Real images") with label numbers that are not the build's class indices, so that the
# trainer and `asmc eval` must read them through data.yaml's state ids.
"$render_venv/bin/python" - "$out/build/render" <<'PY'
import json, pathlib, sys
render = pathlib.Path(sys.argv[1])
lines = (render / "ci-jobs.jsonl").read_text().splitlines()
kept, per_state = [lines[0]], {}
for text in lines[1:]:
    job = json.loads(text)
    if "scene" in job:
        kept.append(text)
        continue
    k = per_state[job["state"]] = per_state.get(job["state"], -1) + 1
    if k < 5:
        seed = (job["seed"] * 6364136223846793005 + 1442695040888963407) % 2**64  # another draw, same scene
        job.update(split="train" if k < 3 else "test", seed=seed)
        kept.append(json.dumps(job))
(render / "ci-photo-jobs.jsonl").write_text("\n".join(kept) + "\n")
PY
"$render_venv/bin/asmc-render" --jobs "$out/build/render/ci-photo-jobs.jsonl" --build-dir "$out/build" \
  --out "$out/photos-render" --size 64x64 --samples 2 --no-shadows --asmc "$asmc" 2>"$out/render-photos.log" \
  || { tail -n 20 "$out/render-photos.log"; exit 1; }
"$render_venv/bin/python" - "$out/build/runtime.json" "$out/photos-render" "$out/photos" <<'PY'
import json, pathlib, shutil, sys
tables, rendered, real = (pathlib.Path(a) for a in sys.argv[1:])
ids = [c["state"] for c in json.loads(tables.read_text())["classes"]]
present = sorted(
    {int(line.split()[0]) for f in rendered.glob("labels/*/*.txt") for line in f.read_text().splitlines() if line.strip()}
)
names = present[::-1]  # label number k is state names[k]: not the class index
real.mkdir()
(real / "data.yaml").write_text(f"# CI stand-in photos (renders)\nnames: [{', '.join(ids[c] for c in names)}]\n")
for split in ("train", "test"):
    (real / "images" / split).mkdir(parents=True)
    (real / "labels" / split).mkdir(parents=True)
    for image in sorted((rendered / "images" / split).glob("*.png")):
        shutil.copyfile(image, real / "images" / split / f"photo-{image.name}")
        lines = (rendered / "labels" / split / f"{image.stem}.txt").read_text().splitlines()
        fields = [line.split(None, 1) for line in lines if line.strip()]
        text = "".join(f"{names.index(int(cls))} {box}\n" for cls, box in fields)
        (real / "labels" / split / f"photo-{image.stem}.txt").write_text(text)
print(f"stand-in photos: {len(list(real.glob('images/train/*')))} train, {len(list(real.glob('images/test/*')))} test")
PY
echo "stand-in photos rendered and converted after $((SECONDS - start)) s"

# Plain ultralytics reads the build's dataset.yaml from another working directory (issue 18): its own
# checker finds every split's images, with no download.
train_python="$(cd "$train_venv" && pwd)/bin/python"
for where in "/tmp $out/build/dataset.yaml" "$out build/dataset.yaml"; do
  read -r cwd yaml <<<"$where"
  (cd "$cwd" && "$train_python" - "$yaml" <<'PY'
import sys
from pathlib import Path
import ultralytics.data.utils as data_utils
data_utils.check_font = lambda *args, **kwargs: None  # it fetches Arial for its plots: no network here
data = data_utils.check_det_dataset(sys.argv[1], autodownload=False)
for split in ("train", "val", "test"):
    images = list(Path(data[split]).glob("*.png"))
    assert images, (split, data[split])
assert data["nc"] == 88, data["nc"]
print(f"ultralytics check_det_dataset of {sys.argv[1]} from {Path.cwd()}: train/val/test found, nc {data['nc']}")
PY
  )
done

"$train_venv/bin/asmc-train" --build "$out/build" --model yolov8n.yaml --state-aware --supcon --embedding \
  --epochs 2 --imgsz 64 --batch 16 --seed 1 --real "$out/photos" --real-fraction 0.1 --out "$out/run" \
  >"$out/train.log" 2>&1 || { tail -n 40 "$out/train.log"; exit 1; }
grep '^asmc-train:' "$out/train.log"
echo "trained and exported after $((SECONDS - start)) s"
# The embedding (docs/formats.md#the-embedding-output): a unit-norm second output, and statistics that ONNX
# Runtime reproduces from the calibration images (64 px renders, the input size: no letterbox to do). With
# one val image a state, the train split calibrates.
"$train_venv/bin/python" - "$out" <<'PY'
import json, pathlib, sys
import numpy as np, onnxruntime
from PIL import Image
out = pathlib.Path(sys.argv[1])
session = onnxruntime.InferenceSession(str(out / "run/model.onnx"))
shapes = {o.name: o.shape for o in session.get_outputs()}
stats = json.loads(session.get_modelmeta().custom_metadata_map["asmc_embedding"])
assert list(stats) == ["format", "metric", "dim", "target_false_alarm", "threshold", "calibration", "classes"], stats
assert (stats["format"], stats["metric"], stats["target_false_alarm"]) == ("asmc-embedding/1", "cosine", 0.05), stats
assert list(shapes) == ["output0", "embedding"] and shapes["embedding"] == [1, stats["dim"]], shapes
classes = json.loads((out / "run/runtime.json").read_text())["classes"]
def first_classes(split):
    return {p.stem: int(p.read_text().split()[0]) for p in sorted((out / f"build/dataset/labels/{split}").glob("*.txt"))}
val = list(first_classes("val").values())
split = "val" if len(set(val)) < len(val) else "train"
z = {}
for stem, c in first_classes(split).items():
    rgb = np.asarray(Image.open(out / f"build/dataset/images/{split}/{stem}.png").convert("RGB"), np.float32)
    feeds = {"images": rgb.transpose(2, 0, 1)[None] / 255, "prev_state": np.eye(len(classes), dtype=np.float32)[[c]]}
    z.setdefault(c, []).append(session.run(["embedding"], feeds)[0][0].astype(np.float64))
norms = [np.linalg.norm(v) for vs in z.values() for v in vs]
assert max(abs(n - 1) for n in norms) < 1e-5, (min(norms), max(norms))
def unit(v):
    return v / np.linalg.norm(v)
d = [1 - v @ unit(sum(vs) - v) for vs in z.values() if len(vs) > 1 for v in vs]  # each against the others of its state
assert stats["calibration"] == {"split": split, "images": len(norms), "distances": len(d)}, stats["calibration"]
assert [e["class"] for e in stats["classes"]] == sorted(z), [e["class"] for e in stats["classes"]]
for e in stats["classes"]:
    mean = np.asarray(e["mean"])
    assert e["state"] == classes[e["class"]]["state"] and e["images"] == len(z[e["class"]]), e["class"]
    assert abs(np.linalg.norm(mean) - 1) < 1e-5 and len(mean) == stats["dim"], e["class"]
expected = sorted(d)[int(np.ceil(0.95 * len(d) - 1e-9)) - 1]
assert abs(stats["threshold"] - expected) < 1e-4, (stats["threshold"], expected)
print(f"embedding: dim {stats['dim']}, {len(norms)} {split} images of {len(z)} states, threshold {stats['threshold']}")
PY
# The fraction is exact: round(0.1 x the synthetic training images) stand-in photos, recorded, staged, and
# trained on (ultralytics' own count of the training images).
"$train_venv/bin/python" - "$out" <<'PY'
import json, pathlib, re, sys
out = pathlib.Path(sys.argv[1])
synthetic = len(list((out / "build/dataset/images/train").glob("*.png")))
chosen = json.loads((out / "run/asmc-train.json").read_text())["real_train"]
staged = sorted(p.name for p in (out / "run/real-train/images/train").iterdir())
assert len(chosen) == int(0.1 * synthetic + 0.5), (len(chosen), synthetic)
assert staged == sorted(chosen), (staged, chosen)
used = re.findall(r"Using (\d+) train, \d+ val images", (out / "train.log").read_text())
assert used and all(int(n) == synthetic + len(chosen) for n in used), (used, synthetic, len(chosen))
print(f"mixed training: {len(chosen)} stand-in photos with {synthetic} synthetic images (round(0.1 x {synthetic}))")
PY

# The frames in state order; a window of 1 confirms every change of the detected state, so events follow.
# Two epochs leave the class scores near their initial bias (about 1e-5 for 88 classes): a tiny --conf.
# --strict: the exported model carries the build id of the tables (issue 18's provenance).
"$asmc" run --tables "$out/run/runtime.json" --model "$out/run/model.onnx" --conf 0.000001 --window 1 \
  --min-agreement 0.5 --strict "$out/build/dataset/images/test" >"$out/events.jsonl"
# Every previous-state protocol side by side, decoded as the validators do.
"$asmc" eval --model "$out/run/model.onnx" --tables "$out/run/runtime.json" --prev-state all --multi-label \
  --images "$out/build/dataset/images/test" --labels "$out/build/dataset/labels/test" --format json >"$out/eval.json"
# The side-by-side table people read: its header and the `all` row.
"$asmc" eval --model "$out/run/model.onnx" --tables "$out/run/runtime.json" --prev-state all --multi-label \
  --images "$out/build/dataset/images/test" --labels "$out/build/dataset/labels/test" | sed -n '1,4p;$p'

"$train_venv/bin/python" - "$out" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
frames = sorted((out / "build/dataset/images/test").glob("*.png"))
lines = [json.loads(l) for l in (out / "events.jsonl").read_text().splitlines()]
assert len(lines) == len(frames), (len(lines), len(frames))
nc = len(json.loads((out / "run/runtime.json").read_text())["classes"])
assert all(l["detected"] is not None and 0 <= l["detected"]["class"] < nc for l in lines), "a frame had no detection"
events = [l for l in lines if "event" in l]
assert events, "asmc run printed no event"
metrics = json.loads((out / "eval.json").read_text())
text = json.dumps(metrics)
assert metrics["decoding"] == "multi-label", text[:300]
assert [p["prev_state"] for p in metrics["protocols"]] == ["self", "predecessor", "none"], text[:300]
assert all("map50" in p for p in metrics["protocols"]), text[:300]
print(f"asmc run: {len(lines)} frames, {len(events)} events ({', '.join(sorted({e['event'] for e in events}))})")
print(f"asmc eval --model: {text[:200]}")
PY
# The synthetic and the real (stand-in) test set, reported apart.
"$asmc" eval --model "$out/run/model.onnx" --tables "$out/run/runtime.json" --images "$out/build/dataset/images/test" \
  --labels "$out/build/dataset/labels/test" --real "$out/photos" --format json >"$out/eval-real.json"
"$asmc" eval --model "$out/run/model.onnx" --tables "$out/run/runtime.json" --images "$out/build/dataset/images/test" \
  --labels "$out/build/dataset/labels/test" --real "$out/photos" | grep 'test set:'
"$train_venv/bin/python" - "$out" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
report = json.loads((out / "eval-real.json").read_text())
for name, images in (("synthetic", out / "build/dataset/images/test"), ("real", out / "photos/images/test")):
    assert report[name]["images"] == len(list(images.glob("*.png"))), (name, report[name]["images"])
    assert "map50" in report[name], json.dumps(report)[:300]
print(f"asmc eval --real: synthetic mAP50 {report['synthetic']['map50']:.4f}, real {report['real']['map50']:.4f}")
PY
# Synthetic sequences (issue 19): rendered tiny, run through the runtime by `asmc eval --sequences` with
# the trained model (its numbers mean nothing after 2 epochs: the report must come out), then with the
# frames painted for a colour model whose every event is known, where the counts must be exact.
"$render_venv/bin/asmc-render" --sequences "$out/build/render/ci-sequences.jsonl" --out "$out/sequences" \
  --size 64x64 --samples 2 --no-shadows 2>"$out/render-sequences.log" || { tail -n 20 "$out/render-sequences.log"; exit 1; }
"$asmc" eval --sequences "$out/sequences" --model "$out/run/model.onnx" --tables "$out/run/runtime.json" \
  --window 5,15 --strict | sed -n '1,5p'
"$train_venv/bin/python" tools/check_sequence_events.py "$asmc" "$out/build/runtime.json" "$out/sequences" "$out/painted"

# Provenance: the same assembly rebuilt with other options into the same folder is another build. The
# kept dataset is named by asmc build, and the renderer, the trainer and `asmc run --strict` refuse to mix.
expect_refusal() {  # WHAT EXPECTED_TEXT COMMAND...
  local what="$1" text="$2"
  shift 2
  if "$@" >"$out/refused.log" 2>&1; then
    echo "ci_train: $what accepted data of another build"; cat "$out/refused.log"; exit 1
  fi
  grep -q "$text" "$out/refused.log" || { echo "ci_train: $what: unexpected message"; cat "$out/refused.log"; exit 1; }
  echo "refused as expected: $what"
}
"$asmc" build examples/drawer/drawer.asm -o "$out/build" --samples 11 --no-pictures 2>"$out/rebuild.log"
grep -q "holds images rendered from another build" "$out/rebuild.log" || { cat "$out/rebuild.log"; exit 1; }
echo "asmc build named the dataset of the earlier build"
expect_refusal asmc-render "holds the images of build" "$render_venv/bin/asmc-render" \
  --jobs "$out/build/render/jobs.jsonl" --out "$out/build/dataset" --limit 1 --asmc "$asmc"
expect_refusal asmc-train "were rendered from build" "$train_venv/bin/asmc-train" --build "$out/build" \
  --model yolov8n.yaml --epochs 1 --imgsz 64 --batch 16 --out "$out/run-mixed"
expect_refusal "asmc run --strict" "another build" "$asmc" run --tables "$out/build/runtime.json" \
  --model "$out/run/model.onnx" --strict "$out/build/dataset/images/test"
echo "ci_train: done in $((SECONDS - start)) s (without the install)"
