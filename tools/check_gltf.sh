#!/usr/bin/env bash
# `asmc export gltf` of the bundled examples, one file per state and one with every state, through the
# Khronos glTF validator (npm's gltf-validator, pinned in tools/gltf/package-lock.json, installed with
# `npm ci` into tools/gltf/node_modules): no error and no warning may remain.
# Usage: tools/check_gltf.sh ASMC_BINARY
set -euo pipefail
asmc="$(realpath "$1")"
cd "$(dirname "$0")"
command -v npm >/dev/null 2>&1 || { echo "check_gltf: needs node and npm (apt install nodejs npm)"; exit 2; }
[ -d gltf/node_modules/gltf-validator ] || (cd gltf && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >/dev/null)
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
for example in ../examples/drawer/drawer.asm ../examples/toy_car/toy_car.asm; do
  name="$(basename "$example" .asm)"
  "$asmc" export gltf "$example" -o "$out/$name" 2>/dev/null
  "$asmc" export gltf "$example" -o "$out/$name-single" --single 2>/dev/null
done
files=("$out"/*/*.glb)
node gltf/validate.mjs "${files[@]}" >"$out/report.txt" || { grep -v ': 0 errors, 0 warnings' "$out/report.txt" | head -40; exit 1; }
echo "check_gltf: ${#files[@]} .glb files of the examples valid by the Khronos validator (no error, no warning)"
