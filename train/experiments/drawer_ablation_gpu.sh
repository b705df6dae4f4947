#!/usr/bin/env bash
# drawer_ablation.sh at the paper's settings for Drawer-small-err, on one GPU: the 11 states of CLASSES,
# 1,500 render jobs a state (70/10/20 train/val/test: 1,050 training images a state, 16,500 images in all)
# at 512x512, YOLOv9-C (yolov9c.yaml, from scratch) for 150 epochs, batch 32, SGD lr 0.01, on CUDA device 0,
# the four variants (baseline, state, supcon, state_supcon) with seeds 0 1 2, and the same report
# (OUT/results.md; PHASE=events for OUT/events.md). Not run in the session that wrote it: no GPU there.
#
# Usage: train/experiments/drawer_ablation_gpu.sh ASMC_BINARY RENDER_VENV TRAIN_VENV OUT
# Every setting of drawer_ablation.sh can still be given in the environment; these are only the defaults.
# The evaluations run on the CPU (one thread a session), 8 at a time beside the next training (EVAL_JOBS=8),
# with ONNX Runtime (EVAL_ARGS="--backend onnxruntime", several times faster than tract): a YOLOv9-C on
# 3,300 test images, 3 previous-state protocols x 2 decodings, is ~20,000 inferences a state-aware model.
# asmc finds ONNX Runtime through ORT_DYLIB_PATH or the onnxruntime==1.31.1 package of `python3`
# (docs/design.md): put TRAIN_VENV/bin first on PATH, the train venv has it (train/constraints.txt).
# train/experiments/README.md says what to install and how long it should take.
set -euo pipefail
export MODEL="${MODEL:-yolov9c.yaml}"
export SIZE="${SIZE:-512}"
export EPOCHS="${EPOCHS:-150}"
export SAMPLES="${SAMPLES:-1500}"
export BATCH="${BATCH:-32}"
export DEVICE="${DEVICE:-0}"
export SEEDS="${SEEDS:-0 1 2}"
export VARIANTS="${VARIANTS:-baseline state supcon state_supcon}"
export EVAL_ARGS="${EVAL_ARGS:---backend onnxruntime}"
export EVAL_JOBS="${EVAL_JOBS:-8}"
export SEQUENCES="${SEQUENCES:-20}"
exec bash "$(dirname "$0")/drawer_ablation.sh" "$@"
