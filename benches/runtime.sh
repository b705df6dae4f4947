#!/usr/bin/env bash
# End-to-end runtime benchmark (issue 8): `asmc run` (ONNX Runtime and tract)
# against a Python onnxruntime pipeline on a YOLOv8n-sized model at 512x512,
# and post-processing against ultralytics' NMS. Prints the BENCHMARKS.md rows.
#
#   benches/runtime.sh [--frames 40] [--rounds 3] [--tract-frames 10]
#
# ULTRA_VENV: a venv with ultralytics, torch, torchvision, onnx, onnxslim,
# opencv and onnxruntime==1.31.1 (default target/ultra-venv).
# BENCH_WORK: where the tables, frames and model go (default target/bench-runtime).
set -euo pipefail
cd "$(dirname "$0")/.."
frames=40 rounds=3 tract_frames=10
while [ $# -gt 0 ]; do
  case "$1" in
    --frames) frames=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --tract-frames) tract_frames=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
venv=${ULTRA_VENV:-target/ultra-venv}
py="$venv/bin/python"
if [ ! -x "$py" ]; then
  echo "no venv at $venv: make one with" >&2
  echo "  python3 -m venv $venv && $venv/bin/pip install ultralytics onnx onnxslim onnxruntime==1.31.1" >&2
  echo "or point ULTRA_VENV at one" >&2
  exit 2
fi
work=${BENCH_WORK:-target/bench-runtime}
mkdir -p "$work"

cargo build --release -j2 --bin asmc
cargo build --release -j2 --example runtime_stages
stages=target/release/examples/runtime_stages
asmc=target/release/asmc
ort_lib=$("$py" -c 'import onnxruntime, os; print(os.path.join(os.path.dirname(onnxruntime.__file__), "capi", "libonnxruntime.so." + onnxruntime.__version__))')

# The drawer's tables with the input set to the benchmark's 512x512 (the
# drawer's own is 640x640; the tracker does not depend on it).
"$asmc" build examples/drawer/drawer.asm -o "$work/drawer" --samples 1 >/dev/null
"$py" - "$work/drawer/runtime.json" "$work/runtime.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
t["input"] = {"width": 512, "height": 512}
json.dump(t, open(sys.argv[2], "w"), indent=1)
PY
rm -rf "$work/frames"
"$py" benches/runtime_frames.py "$work/frames" --frames "$frames"
rm -rf "$work/png"
"$py" benches/runtime_frames.py "$work/png" --frames 8 --png
# No network: ultralytics must not fetch fonts, weights or packages. Where
# network namespaces are not allowed, its offline switches still apply.
offline=()
if unshare -n true 2>/dev/null; then offline=(unshare -n); fi
"${offline[@]}" "$py" benches/runtime_make_model.py --tables "$work/runtime.json" \
  --frames "$work/frames" --imgsz 512 --out "$work/yolov8n_random.onnx"
"$py" benches/runtime_bench.py --asmc "$asmc" --stages "$stages" --tables "$work/runtime.json" \
  --model "$work/yolov8n_random.onnx" --frames "$work/frames" --ort-lib "$ort_lib" \
  --check-frames "$work/png" --rounds "$rounds" --tract-frames "$tract_frames" --json "$work/figures.json" --markdown \
  --command "benches/runtime.sh --frames $frames --rounds $rounds --tract-frames $tract_frames"
"$py" benches/runtime_serve_memory.py --asmc "$asmc" --tables "$work/runtime.json" \
  --model "$work/yolov8n_random.onnx" --frames "$work/frames" --ort-lib "$ort_lib" --clients 8 \
  --markdown "benches/runtime.sh --frames $frames --rounds $rounds --tract-frames $tract_frames"
