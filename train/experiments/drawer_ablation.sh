#!/usr/bin/env bash
# The paper's table-2 ablation on the drawer, at CPU scale: render a subset of the drawer's states, train
# the variants with the same settings, evaluate each exported model with `asmc eval --model` on the held-out
# rendered test split (mAP50 and mAP50-95, COCO and YOLO conventions), and write OUT/results.md.
#
# Usage: train/experiments/drawer_ablation.sh ASMC_BINARY RENDER_VENV TRAIN_VENV OUT
# Settings (environment, defaults in brackets):
#   CLASSES   the states rendered ["0 1 2 3 4 42 44 46 48 49 51": start, bottom, left, right, left+right and
#             six errors made in start/bottom, 11 states like the paper's Drawer-small-err]
#   SAMPLES   render jobs per state, split 70/10/20 by asmc build [40]
#   SIZE      render and input size in pixels [128]        RENDER_SAMPLES  Cycles samples [8]
#   MODEL     [yolov8n.yaml]  EPOCHS [20]  BATCH [32]  SEED [0]  DEVICE [cpu]
#   VARIANTS  any of baseline state supcon state_supcon [baseline state_supcon]
#   TRAIN_ARGS more asmc-train arguments for every variant, e.g. "--set nbs=16" (ultralytics accumulates
#             gradients up to a nominal batch of 64: with a few hundred images that is a handful of steps
#             per epoch, so small CPU runs want nbs = batch) []
# The paper's own run would be MODEL=yolov9c.yaml SIZE=512 EPOCHS=150 SAMPLES=1500 on a GPU (DEVICE=0).
#
# A state-aware model is evaluated twice: as `asmc eval` feeds it (the previous image's labelled state, in
# file-name order, which within one state's images is the state itself, as the runtime's confirmed state
# is) and with the test images in a shuffled order, where the previous state is mostly another state.
set -euo pipefail
asmc="$(realpath "$1")"
render_venv="$(realpath "$2")"
train_venv="$(realpath "$3")"
out="$4"
CLASSES="${CLASSES:-0 1 2 3 4 42 44 46 48 49 51}"
SAMPLES="${SAMPLES:-40}"
SIZE="${SIZE:-128}"
RENDER_SAMPLES="${RENDER_SAMPLES:-8}"
MODEL="${MODEL:-yolov8n.yaml}"
EPOCHS="${EPOCHS:-20}"
BATCH="${BATCH:-32}"
SEED="${SEED:-0}"
DEVICE="${DEVICE:-cpu}"
VARIANTS="${VARIANTS:-baseline state_supcon}"
TRAIN_ARGS="${TRAIN_ARGS:-}"
repo="$(cd "$(dirname "$0")/../.." && pwd)"
mkdir -p "$out"
out="$(realpath "$out")"
build="$out/build"
data="$build/dataset"
t0=$SECONDS

if [ ! -f "$data/render_report.json" ]; then
  "$asmc" build "$repo/examples/drawer/drawer.asm" -o "$build" --samples "$SAMPLES" >/dev/null
  "$render_venv/bin/python" - "$build/render" "$CLASSES" <<'PY'
import pathlib, sys
from asmc_render.jobs import keep_classes
render, keep = pathlib.Path(sys.argv[1]), {int(c) for c in sys.argv[2].split()}
n = keep_classes(render / "jobs.jsonl", render / "subset.jsonl", keep)
print(f"{n} render jobs for {len(keep)} states", file=sys.stderr)
PY
  "$render_venv/bin/asmc-render" --jobs "$build/render/subset.jsonl" \
    --build-dir "$build" --out "$data" --size "${SIZE}x${SIZE}" --samples "$RENDER_SAMPLES" --no-shadows --asmc "$asmc" \
    2>"$out/render.log"
fi
render_s="$("$train_venv/bin/python" -c 'import json,sys; print(round(json.load(open(sys.argv[1]))["timing"]["total_s"]))' \
  "$data/render_report.json")"
count() { find "$data/images/$1" -name '*.png' | wc -l; }
echo "dataset: $(count train) train, $(count val) val, $(count test) test images (render ${render_s} s)" >&2

# The test images in a shuffled order (fixed seed), as links with a rank prefix, and their labels.
shuffled="$out/test-shuffled"
if [ ! -d "$shuffled" ]; then
  "$render_venv/bin/python" - "$data" "$shuffled" <<'PY'
import pathlib, random, sys
data, dst = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
images = sorted((data / "images/test").glob("*.png"))
random.Random(0).shuffle(images)
for sub in ("images", "labels"):
    (dst / sub).mkdir(parents=True)
for rank, image in enumerate(images):
    stem = f"{rank:05d}-{image.stem}"
    (dst / "images" / f"{stem}.png").symlink_to(image)
    (dst / "labels" / f"{stem}.txt").symlink_to(data / "labels/test" / f"{image.stem}.txt")
PY
fi

flags_of() {
  case "$1" in
    baseline) echo "" ;;
    state) echo "--state-aware mlp" ;;
    supcon) echo "--supcon 0.01" ;;
    state_supcon) echo "--state-aware mlp --supcon 0.01" ;;
    *) echo "unknown variant $1" >&2; exit 2 ;;
  esac
}

evaluate() {  # model tables images labels convention -> "map50 map50_95"
  "$asmc" eval --model "$1" --tables "$2" --images "$3" --labels "$4" --convention "$5" --format json \
    | "$train_venv/bin/python" -c 'import json,sys; m=json.load(sys.stdin); print("%.3f %.3f" % (m["map50"], m["map50_95"]))'
}

rows=()
for v in $VARIANTS; do
  run="$out/$v"
  if [ ! -f "$run/model.onnx" ]; then
    # shellcheck disable=SC2046  # the flags are words
    # shellcheck disable=SC2086
    "$train_venv/bin/asmc-train" --build "$build" --data "$data" --model "$MODEL" $(flags_of "$v") $TRAIN_ARGS \
      --epochs "$EPOCHS" --imgsz "$SIZE" --batch "$BATCH" --seed "$SEED" --device "$DEVICE" --out "$run" \
      >"$run.log" 2>&1 || { tail -n 30 "$run.log"; exit 1; }
  fi
  train_s="$("$train_venv/bin/python" -c 'import json,sys; print(round(json.load(open(sys.argv[1]))["seconds"]))' \
    "$run/summary.json")"
  grep '^asmc-train: epoch' "$run.log" | tail -n 1 >&2 || true
  for conv in coco yolo; do
    read -r m50 m5095 < <(evaluate "$run/model.onnx" "$run/runtime.json" "$data/images/test" "$data/labels/test" "$conv")
    rows+=("| $v | $conv | file order | $m50 | $m5095 | $train_s |")
    case "$v" in state*)
      read -r m50 m5095 < <(evaluate "$run/model.onnx" "$run/runtime.json" "$shuffled/images" "$shuffled/labels" "$conv")
      rows+=("| $v | $conv | shuffled | $m50 | $m5095 | |") ;;
    esac
  done
done

{
  echo "# Drawer ablation ($(date -u +%Y-%m-%dT%H:%MZ))"
  echo
  echo "States ${CLASSES}; ${SAMPLES} jobs per state rendered at ${SIZE}x${SIZE} (${RENDER_SAMPLES} Cycles samples, no"
  echo "shadows): $(count train) train, $(count val) val, $(count test) test images, render ${render_s} s wall."
  echo "${MODEL}, ${EPOCHS} epochs, batch ${BATCH}, SGD lr 0.01, seed ${SEED}, device ${DEVICE}, extra: ${TRAIN_ARGS:-none}."
  echo "Evaluated with \`asmc eval --model\` on the test split (conf 0.001, NMS IoU 0.45); the previous state is"
  echo "the previous image's label in file order (mostly the same state) or in a shuffled order."
  echo
  echo "| variant | convention | previous state | mAP50 | mAP50-95 | train s (wall) |"
  echo "|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Total $((SECONDS - t0)) s wall."
} >"$out/results.md"
cat "$out/results.md"
