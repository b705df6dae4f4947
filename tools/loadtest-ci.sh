#!/usr/bin/env bash
# CI-sized load test of `asmc serve` (about 15 s): 8 WebSocket clients at
# 30 fps for 10 s with every attack of tools/loadtest.py in the middle.
# Exits non-zero when the server crashes, an attack is not rejected, memory
# passes the bound or frames go missing.
# Usage: tools/loadtest-ci.sh [ASMC_BINARY]  (default: cargo builds one)
set -euo pipefail
cd "$(dirname "$0")/.."
asmc="${1:-}"
if [ -z "$asmc" ]; then
  cargo build --quiet --bin asmc
  asmc=target/debug/asmc
fi
python3 tools/loadtest.py --asmc "$asmc" --seconds 10 --json target/loadtest-ci.json
