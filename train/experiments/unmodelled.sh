#!/usr/bin/env bash
# Knowing when the detector does not know (issue 22), measured on held-out error types. The procedure:
#   1. known: a copy of examples/drawer whose `errors { … }` block leaves out the rules of HELD_OUT, built,
#      and a subset of its states rendered: the correct states with at most DONE_MAX steps done and the
#      errors made in the states before them (so each error's intended state is among them too).
#   2. A state-aware + SupCon model trained on those images with --embedding: the export carries the
#      embedding output and each state's mean embedding with the distance threshold chosen on the val
#      split for FALSE_ALARM (docs/formats.md#the-embedding-output).
#   3. novel: the drawer built with all its rules; its error states made in the same states whose every
#      cause is a held-out rule (no kept rule makes them, so the model has no class for them), rendered
#      the same way, every split, into one folder.
#   4. `asmc eval --unmodelled`: how many of the known states' test images are flagged `unmodelled` (the
#      false alarms, beside the FALSE_ALARM aimed at), and how many novel images are flagged rather than
#      taken for a known state (and for which). OUT/unmodelled.json and OUT/unmodelled.txt.
#
# Usage: train/experiments/unmodelled.sh ASMC_BINARY RENDER_VENV TRAIN_VENV OUT
# Settings (environment, defaults in brackets):
#   HELD_OUT  the rules of the drawer's errors block left out of the training build
#             ["std.wrong_orientation std.similar_part": a side turned round, a part swapped for a look-alike]
#   DONE_MAX  the steps done in the last correct states kept [2: start, bottom, left, right]
#   SAMPLES   render jobs per state, split 70/10/20 by asmc build [40]
#   SIZE      render and input size in pixels [96]        RENDER_SAMPLES  Cycles samples [8]
#   MODEL     [yolov8n.yaml]  EPOCHS [30]  BATCH [16]  SEED [0]  DEVICE [cpu]
#   FALSE_ALARM  --unmodelled-false-alarm [0.05]
#   TRAIN_ARGS   more asmc-train arguments ["--set nbs=16": small CPU runs want nbs = batch]
#   RENDER_ARGS  more asmc-render arguments, after --no-shadows []
#   EVAL_ARGS    more `asmc eval` arguments, e.g. "--conf 0.1" []
# A finished step is not redone (a rendered dataset, a model.onnx): delete it to redo it. Nothing downloads.
set -euo pipefail
[ $# -eq 4 ] || { sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 2; }
asmc="$(realpath "$1")"
render_venv="$(realpath "$2")"
train_venv="$(realpath "$3")"
out="$4"
HELD_OUT="${HELD_OUT:-std.wrong_orientation std.similar_part}"
DONE_MAX="${DONE_MAX:-2}"
SAMPLES="${SAMPLES:-40}"
SIZE="${SIZE:-96}"
RENDER_SAMPLES="${RENDER_SAMPLES:-8}"
MODEL="${MODEL:-yolov8n.yaml}"
EPOCHS="${EPOCHS:-30}"
BATCH="${BATCH:-16}"
SEED="${SEED:-0}"
DEVICE="${DEVICE:-cpu}"
FALSE_ALARM="${FALSE_ALARM:-0.05}"
TRAIN_ARGS="${TRAIN_ARGS:---set nbs=16}"
RENDER_ARGS="${RENDER_ARGS:-}"
EVAL_ARGS="${EVAL_ARGS:-}"
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
mkdir -p "$out"
out="$(realpath "$out")"
t0=$SECONDS
log() { echo "$(date -u +%H:%M:%S) $*" >&2; }

# The drawer without the held-out rules: the example's folder copied (its meshes, textures and backgrounds
# are relative to the source), the rules' `use` lines dropped from the errors block.
src="$out/known-src"
if [ ! -d "$src" ]; then
  rm -rf "$src.part"
  cp -r "$repo/examples/drawer" "$src.part"
  "$train_venv/bin/python" - "$src.part/drawer.asm" "$HELD_OUT" <<'PY'
import re, sys
from pathlib import Path
path, held = Path(sys.argv[1]), set(sys.argv[2].split())
lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
used = [m.group(1) for line in lines if (m := re.match(r"\s*use\s+(std\.\w+)", line))]
unknown = held - set(used)
if unknown:
    sys.exit(f"HELD_OUT names {sorted(unknown)}, not in the drawer's errors block: {used}")
if held == set(used):
    sys.exit("HELD_OUT names every rule of the errors block: keep at least one")
kept = [line for line in lines if not ((m := re.match(r"\s*use\s+(std\.\w+)", line)) and m.group(1) in held)]
path.write_text("".join(kept), encoding="utf-8")
print(f"known-src: rules {sorted(set(used) - held)} kept, {sorted(held)} left out", file=sys.stderr)
PY
  mv "$src.part" "$src"
fi

# BUILD KIND (known or novel) JOBS_OUT: the classes of the experiment as described at the top, checked, and
# the build's jobs trimmed to them.
select_classes() {
  "$render_venv/bin/python" - "$1/graph.json" "$2" "$1/render/jobs.jsonl" "$3" "$DONE_MAX" "$HELD_OUT" <<'PY'
import json, sys
from pathlib import Path
from asmc_render import jobs

graph, kind, src, dst, done_max, held = sys.argv[1:7]
states = json.loads(Path(graph).read_text(encoding="utf-8"))["states"]
done_max, held = int(done_max), set(held.split())
def rules(s):
    return {c["rule"] for c in s.get("causes", [])}
def made_early(s):  # an error made in a state before the last kept step
    return s["kind"] == "error" and len(s["steps_done"]) < done_max
if kind == "known":
    leaked = [s["id"] for s in states if rules(s) & held]
    if leaked:
        sys.exit(f"{graph}: states {leaked} come from held-out rules: the errors block was not trimmed")
    chosen = [s for s in states if (s["kind"] == "correct" and len(s["steps_done"]) <= done_max) or made_early(s)]
else:
    chosen = [s for s in states if made_early(s) and rules(s) <= held]
if not chosen:
    sys.exit(f"{graph}: no {kind} states with DONE_MAX={done_max} and HELD_OUT={sorted(held)}")
n = jobs.keep_classes(Path(src), Path(dst), {s["index"] for s in chosen})
names = ", ".join(f"{s['id']} {s['name']}" for s in chosen)
print(f"{kind}: {len(chosen)} states, {n} render jobs: {names}", file=sys.stderr)
PY
}

# KIND SOURCE: build SOURCE into OUT/KIND and render the experiment's states of it into OUT/KIND/dataset.
build_and_render() {
  local kind="$1" source="$2" build="$out/$1"
  [ -f "$build/dataset/render_report.json" ] && return 0
  "$asmc" build "$source" -o "$build" --samples "$SAMPLES" --no-pictures >/dev/null
  select_classes "$build" "$kind" "$build/render/experiment.jsonl"
  log "rendering $kind"
  # shellcheck disable=SC2086  # RENDER_ARGS are words
  "$render_venv/bin/asmc-render" --jobs "$build/render/experiment.jsonl" --build-dir "$build" \
    --out "$build/dataset" --size "${SIZE}x${SIZE}" --samples "$RENDER_SAMPLES" --no-shadows $RENDER_ARGS \
    --asmc "$asmc" 2>"$out/render-$kind.log" || { tail -n 20 "$out/render-$kind.log" >&2; exit 1; }
}
build_and_render known "$src/drawer.asm"
build_and_render novel "$repo/examples/drawer/drawer.asm"
count() { find "$1" -name '*.png' | wc -l; }
known="$out/known/dataset"
log "known: $(count "$known/images/train") train, $(count "$known/images/val") val, $(count "$known/images/test") test images"

# Every split of the novel states in one folder (asmc eval reads a folder of images); job names are unique.
novel="$out/novel-images"
if [ ! -d "$novel" ]; then
  mkdir -p "$novel.part"
  find "$out/novel/dataset/images" -name '*.png' -exec ln {} "$novel.part/" \;
  mv "$novel.part" "$novel"
fi
log "novel: $(count "$novel") images"

run="$out/run"
if [ ! -f "$run/model.onnx" ]; then
  log "training"
  # shellcheck disable=SC2086  # TRAIN_ARGS are words
  "$train_venv/bin/asmc-train" --build "$out/known" --model "$MODEL" --state-aware --supcon --embedding \
    --unmodelled-false-alarm "$FALSE_ALARM" --epochs "$EPOCHS" --imgsz "$SIZE" --batch "$BATCH" --seed "$SEED" \
    --device "$DEVICE" $TRAIN_ARGS --out "$run" >"$run.log" 2>&1 || { tail -n 30 "$run.log" >&2; exit 1; }
fi
grep -E '^asmc-train: (epoch|embedding|warning)' "$run.log" | tail -n 3 >&2

# The measurement. `asmc eval --unmodelled` is the runtime's side of issue 22 (docs/formats.md).
# The report twice, for people and for tables (a few seconds each at this size).
for format in json:json human:txt; do
  # shellcheck disable=SC2086  # EVAL_ARGS are words
  "$asmc" eval --model "$run/model.onnx" --tables "$run/runtime.json" --images "$known/images/test" \
    --labels "$known/labels/test" --unmodelled "$novel" --format "${format%:*}" $EVAL_ARGS \
    >"$out/unmodelled.${format#*:}"
done
cat "$out/unmodelled.txt"
log "done in $((SECONDS - t0)) s"
