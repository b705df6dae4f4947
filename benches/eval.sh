#!/usr/bin/env bash
# `asmc eval` against pycocotools and faster-coco-eval on 1,000 and 10,000
# generated images, numbers checked to agree (issue 8). Prints the
# BENCHMARKS.md table.
#
#   benches/eval.sh [--sizes 1000,10000] [--runs 3]
#
# EVAL_VENV: a venv with numpy, pycocotools and faster-coco-eval; made in
# target/eval-venv from PyPI when not given.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${EVAL_VENV:-target/eval-venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet numpy pycocotools faster-coco-eval
fi
cargo build --release -j2 --bin asmc
exec "$venv/bin/python" benches/eval_bench.py --asmc target/release/asmc --command "benches/eval.sh $*" "$@"
