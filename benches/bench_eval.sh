#!/usr/bin/env bash
# Benchmark of `asmc eval` against pycocotools on 10,000 generated images
# (issue 7: asmc must be at least 10x faster and agree to 1e-6).
# Usage: benches/bench_eval.sh [--images N]   (from anywhere in the repo)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${EVAL_VENV:-target/eval-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet numpy pycocotools
fi
cargo build --release --bin asmc
exec "$venv/bin/python" benches/bench_eval.py --asmc target/release/asmc "$@"
