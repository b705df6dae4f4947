#!/usr/bin/env bash
# The paper's table-2 ablation on the drawer: render a subset of the drawer's states once, train each variant
# with each seed under the same settings, evaluate every exported model with `asmc eval --model` on the
# held-out rendered test split, and write OUT/results.md: per variant mean ± sample std (min–max) over the
# seeds of mAP50 and mAP50-95 (COCO convention), for each previous-state protocol (`--prev-state all`: self,
# predecessor, none) and for single-label (the runtime's decoder) and multi-label decoding.
#
# Usage: train/experiments/drawer_ablation.sh ASMC_BINARY RENDER_VENV TRAIN_VENV OUT
# Settings (environment, defaults in brackets):
#   PHASE     train: render, train, evaluate the test split -> OUT/results.md
#             events: reuse the trained models; build and render assembly sequences of the same states
#             and evaluate the runtime's events with `asmc eval --sequences` -> OUT/events.md  [train]
#   CLASSES   the states rendered ["0 1 2 3 4 42 44 46 48 49 51": start, bottom, left, right, left+right and
#             six errors made in start/bottom, 11 states like the paper's Drawer-small-err]
#   SAMPLES   render jobs per state, split 70/10/20 by asmc build [40]
#   SIZE      render and input size in pixels [128]        RENDER_SAMPLES  Cycles samples [8]
#   MODEL     [yolov8n.yaml]  EPOCHS [20]  BATCH [32]  DEVICE [cpu]
#   SEEDS     the training seeds, one run per variant and seed ["0"]; runs go seed by seed, so a cut-short
#             run has whole seeds of every variant
#   VARIANTS  any of baseline state supcon state_supcon [baseline state supcon state_supcon]
#   TRAIN_ARGS more asmc-train arguments for every variant, e.g. "--set nbs=16" (ultralytics accumulates
#             gradients up to a nominal batch of 64: with a few hundred images that is a handful of steps
#             per epoch, so small CPU runs want nbs = batch) []
#   RENDER_ARGS more asmc-render arguments, after --no-shadows, e.g. "--device optix" or "--shadows" []
#   EVAL_ARGS  more `asmc eval --model` arguments, e.g. "--backend onnxruntime" (faster than tract for a big
#             model) []
#   EVAL_JOBS  evaluations run in the background at once, beside the next training (a GPU run's CPU cores
#             are idle); 0: each right after its training, in the foreground [0]
#   events phase: SEQUENCES walks asked of asmc build (more come when the errors need them) [4]
#             SEQ_SAMPLES Cycles samples [8]  WINDOWS [5,9,15]
#             SEQ_CONF  the detector's confidence threshold for the runtime [unset: the runtime's, 0.25];
#             set, the results go to RUN/events-confX.json and OUT/events-confX.md (a weak model whose
#             scores stay below 0.25 makes no event at all)
# drawer_ablation_gpu.sh sets the paper's sizes (yolov9c, 512 px, 150 epochs, 1,500 images a state) for one GPU.
# A finished step is not redone: a run folder with model.onnx is evaluated again, not retrained; delete it to
# retrain. Nothing downloads: asmc-train keeps ultralytics offline (train/README.md).
set -euo pipefail
asmc="$(realpath "$1")"
render_venv="$(realpath "$2")"
train_venv="$(realpath "$3")"
out="$4"
PHASE="${PHASE:-train}"
CLASSES="${CLASSES:-0 1 2 3 4 42 44 46 48 49 51}"
SAMPLES="${SAMPLES:-40}"
SIZE="${SIZE:-128}"
RENDER_SAMPLES="${RENDER_SAMPLES:-8}"
MODEL="${MODEL:-yolov8n.yaml}"
EPOCHS="${EPOCHS:-20}"
BATCH="${BATCH:-32}"
SEEDS="${SEEDS:-0}"
DEVICE="${DEVICE:-cpu}"
VARIANTS="${VARIANTS:-baseline state supcon state_supcon}"
TRAIN_ARGS="${TRAIN_ARGS:-}"
RENDER_ARGS="${RENDER_ARGS:-}"
EVAL_ARGS="${EVAL_ARGS:-}"
EVAL_JOBS="${EVAL_JOBS:-0}"
SEQUENCES="${SEQUENCES:-4}"
SEQ_SAMPLES="${SEQ_SAMPLES:-8}"
WINDOWS="${WINDOWS:-5,9,15}"
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
mkdir -p "$out"
out="$(realpath "$out")"
build="$out/build"
data="$build/dataset"
py="$train_venv/bin/python"
report() { "$py" "$here/ablation_report.py" "$@"; }
t0=$SECONDS

flags_of() {
  case "$1" in
    baseline) echo "" ;;
    state) echo "--state-aware mlp" ;;
    supcon) echo "--supcon 0.01" ;;
    state_supcon) echo "--state-aware mlp --supcon 0.01" ;;
    *) echo "unknown variant $1" >&2; exit 2 ;;
  esac
}

# KIND (jobs or sequences) SRC DST DIR SIZE SAMPLES LOG [asmc-render args]: SRC trimmed to CLASSES by
# asmc_render's keep_classes of that kind into DST, and DST rendered into DIR.
render_subset() {
  local kind="$1" src="$2" dst="$3" dir="$4" size="$5" samples="$6" log="$7"
  shift 7
  "$render_venv/bin/python" - "$kind" "$src" "$dst" "$CLASSES" <<'PY'
import importlib
import pathlib
import sys

kind, src, dst, keep = sys.argv[1], pathlib.Path(sys.argv[2]), pathlib.Path(sys.argv[3]), sys.argv[4]
module = importlib.import_module(f"asmc_render.{kind}")
n = module.keep_classes(src, dst, {int(c) for c in keep.split()})
what = "render jobs" if kind == "jobs" else "frames"
print(f"{n} {what} of {src.name} kept for {len(keep.split())} states", file=sys.stderr)
PY
  # shellcheck disable=SC2086  # RENDER_ARGS are words
  "$render_venv/bin/asmc-render" "--$kind" "$dst" --build-dir "$(dirname "$(dirname "$src")")" --out "$dir" \
    --size "${size}x${size}" --samples "$samples" --no-shadows $RENDER_ARGS "$@" 2>"$log" \
    || { tail -n 20 "$log" >&2; return 1; }
}

# RUN DECODING (single or multi): the test split's mAP under every previous-state protocol.
eval_test() {
  local run="$1" decoding="$2" extra=()
  [ "$decoding" = multi ] && extra=(--multi-label)
  # shellcheck disable=SC2086  # EVAL_ARGS are words
  "$asmc" eval --model "$run/model.onnx" --tables "$run/runtime.json" --images "$data/images/test" \
    --labels "$data/labels/test" --prev-state all "${extra[@]}" $EVAL_ARGS --format json \
    >"$run/eval-$decoding.json" 2>"$run/eval-$decoding.log" || { cat "$run/eval-$decoding.log" >&2; return 1; }
}

# Run a command now (EVAL_JOBS=0) or as one of at most EVAL_JOBS background jobs, which overlap the next
# training; settle waits for them all (a failed one stops the script).
pending=()
spawn() {
  if [ "$EVAL_JOBS" -eq 0 ]; then "$@"; return; fi
  while [ "$(jobs -rp | wc -l)" -ge "$EVAL_JOBS" ]; do wait -n; done
  "$@" &
  pending+=("$!")
}
settle() {
  local pid
  for pid in "${pending[@]}"; do wait "$pid"; done
  pending=()
}

if [ ! -f "$data/render_report.json" ]; then
  [ "$PHASE" = train ] || { echo "no rendered dataset in $data: run PHASE=train first" >&2; exit 2; }
  "$asmc" build "$repo/examples/drawer/drawer.asm" -o "$build" --samples "$SAMPLES" >/dev/null
  render_subset jobs "$build/render/jobs.jsonl" "$build/render/subset.jsonl" "$data" "$SIZE" "$RENDER_SAMPLES" \
    "$out/render.log" --asmc "$asmc"
fi
render_s="$(report value "$data/render_report.json" timing.total_s)"
count() { find "$data/images/$1" -name '*.png' | wc -l; }
echo "dataset: $(count train) train, $(count val) val, $(count test) test images (render ${render_s} s)" >&2

if [ "$PHASE" = train ]; then
  for seed in $SEEDS; do
    for v in $VARIANTS; do
      run="$out/$v/seed$seed"
      mkdir -p "$out/$v"
      if [ ! -f "$run/model.onnx" ]; then
        echo "$(date -u +%H:%M:%S) training $v seed $seed" >&2
        # shellcheck disable=SC2046,SC2086  # the flags are words
        "$train_venv/bin/asmc-train" --build "$build" --data "$data" --model "$MODEL" $(flags_of "$v") $TRAIN_ARGS \
          --epochs "$EPOCHS" --imgsz "$SIZE" --batch "$BATCH" --seed "$seed" --device "$DEVICE" --out "$run" \
          >"$run.log" 2>&1 || { tail -n 30 "$run.log"; exit 1; }
        grep '^asmc-train: epoch' "$run.log" | tail -n 1 >&2 || true
      fi
      spawn eval_test "$run" single
      spawn eval_test "$run" multi
    done
  done
  settle
  {
    echo "# Drawer ablation ($(date -u +%Y-%m-%dT%H:%MZ))"
    echo
    echo "States ${CLASSES}; ${SAMPLES} jobs per state rendered at ${SIZE}x${SIZE} (${RENDER_SAMPLES} Cycles samples, no"
    echo "shadows): $(count train) train, $(count val) val, $(count test) test images, render ${render_s} s wall."
    echo "${MODEL}, ${EPOCHS} epochs, batch ${BATCH}, SGD lr 0.01, seeds ${SEEDS}, device ${DEVICE}, extra: ${TRAIN_ARGS:-none}."
    echo "Evaluated with \`asmc eval --model --prev-state all\` on the test split (conf 0.001, NMS IoU 0.45). A"
    echo "baseline or supcon model has no previous-state input: its one number is in the self column."
    echo
    report maps "$out" "$VARIANTS" "$SEEDS"
    echo "Total $((SECONDS - t0)) s wall."
  } >"$out/results.md"
  cat "$out/results.md"
  exit 0
fi

[ "$PHASE" = events ] || { echo "PHASE must be train or events, not $PHASE" >&2; exit 2; }
# The sequences get a build of their own (the training build's jobs and dataset stay as they were); the
# render's wall time goes into OUT/sequences.seconds, written when it is done.
seqbuild="$out/seqbuild"
seqdir="$out/sequences"
if [ ! -f "$out/sequences.seconds" ]; then
  t1=$SECONDS
  "$asmc" build "$repo/examples/drawer/drawer.asm" -o "$seqbuild" --sequences "$SEQUENCES" 2>"$out/seqbuild.log" \
    >/dev/null || { cat "$out/seqbuild.log" >&2; exit 1; }
  render_subset sequences "$seqbuild/render/sequences.jsonl" "$seqbuild/render/sequences-subset.jsonl" "$seqdir" \
    "$SIZE" "$SEQ_SAMPLES" "$out/render-sequences.log"
  echo "$((SECONDS - t1))" >"$out/sequences.seconds"
fi
seq_s="$(cat "$out/sequences.seconds")"
seq_n="$(find "$seqdir" -name truth.json | wc -l)"
seq_frames="$(find "$seqdir" -path '*/frames/*.png' | wc -l)"
# RUN: the runtime's events over the rendered sequences, per window (kept if RUN/$name.json is there).
name="events${SEQ_CONF:+-conf$SEQ_CONF}"
conf=()
[ -n "${SEQ_CONF:-}" ] && conf=(--conf "$SEQ_CONF")
eval_events() {
  [ -f "$1/$name.json" ] && return 0
  # shellcheck disable=SC2086  # EVAL_ARGS are words
  "$asmc" eval --sequences "$seqdir" --model "$1/model.onnx" --tables "$1/runtime.json" --window "$WINDOWS" \
    "${conf[@]}" $EVAL_ARGS --format json >"$1/$name.json.part" 2>"$1/$name.log" \
    || { cat "$1/$name.log" >&2; return 1; }
  mv "$1/$name.json.part" "$1/$name.json"
}
for seed in $SEEDS; do
  for v in $VARIANTS; do
    run="$out/$v/seed$seed"
    [ -f "$run/model.onnx" ] || { echo "no model in $run: run PHASE=train first" >&2; exit 2; }
    spawn eval_events "$run"
  done
done
settle
{
  echo "# Drawer ablation, events ($(date -u +%Y-%m-%dT%H:%MZ))"
  echo
  echo "The models of results.md (seeds ${SEEDS}) run by \`asmc eval --sequences --window ${WINDOWS}\`"
  echo "(detector confidence threshold ${SEQ_CONF:-0.25: the runtime default}) over"
  echo "the walks of \`asmc build --sequences ${SEQUENCES}\`, trimmed to states ${CLASSES} by keep_classes:"
  echo "${seq_n} sequences, ${seq_frames} frames rendered at ${SIZE}x${SIZE} (${SEQ_SAMPLES} Cycles samples, no shadows;"
  echo "build and render ${seq_s} s wall)."
  echo
  report events "$out" "$VARIANTS" "$SEEDS" "$name.json"
  echo "Total $((SECONDS - t0)) s wall."
} >"$out/$name.md"
cat "$out/$name.md"
