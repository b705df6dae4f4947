#!/usr/bin/env bash
# The whole test suite. Installs what the tests need that cargo does not;
# nothing downloads at build or run time, only here, from the registries.
set -euo pipefail
cd "$(dirname "$0")/.."

# ONNX Runtime 1.31 for the runtime tests on the second backend.
# Every Python package below is pinned by a constraints file (how to move
# the pins: the file's header).
# pycocotools reads `asmc export coco`'s files (tests/export_coco.rs).
python3 -m venv .venv-test
.venv-test/bin/python -m pip install --disable-pip-version-check --quiet \
  -c tools/test-constraints.txt onnxruntime==1.31.1 pycocotools==2.0.11
ORT_DYLIB_PATH="$(.venv-test/bin/python -c 'import onnxruntime, os; print(os.path.join(os.path.dirname(onnxruntime.__file__), "capi", "libonnxruntime.so.1.31.1"))')"
ASMC_TEST_PYTHON="$PWD/.venv-test/bin/python"
export ORT_DYLIB_PATH ASMC_REQUIRE_ONNXRUNTIME=1 ASMC_TEST_PYTHON ASMC_REQUIRE_PYCOCOTOOLS=1

# Debian's packages the tests drive: Chromium (the preview report and the
# web client in a real browser) and ffmpeg (videos for `asmc run`, the
# Python client and the browser's fake camera).
missing=""
command -v chromium >/dev/null 2>&1 || missing="$missing chromium"
command -v ffmpeg >/dev/null 2>&1 || missing="$missing ffmpeg"
if [ -n "$missing" ]; then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  # shellcheck disable=SC2086
  $sudo apt-get update -qq && $sudo apt-get install -y -qq $missing >/dev/null
fi

cargo test --all-targets

# The service under load: 8 streaming clients, slow and hostile ones beside them.
bash tools/loadtest-ci.sh target/debug/asmc

# The rule-pack snapshot tests, as users run them.
target/debug/asmc test rules/tests

# Editor support: tree-sitter and TextMate grammars over every source, the VS Code .vsix.
bash tools/check_editors.sh target/debug/asmc

# The Blender renderer: its own tests, then a small real dataset of the drawer. setup.sh installs the
# pinned ray too: render/tests/test_ray.py renders six drawer images on a local Ray cluster of 2 workers,
# kills one mid-chunk, and runs tools/render/slurm.sbatch's body per array task, each against the plain run.
bash render/setup.sh .venv-render
ASMC="$PWD/target/debug/asmc" .venv-render/bin/python -m unittest discover -s render/tests
bash tools/ci_render_drawer.sh target/debug/asmc .venv-render

# Training: build -> render -> asmc-train -> asmc run / eval, tiny, on the CPU.
bash tools/ci_train.sh target/debug/asmc .venv-render .venv-train

# The reference Python client against the real server: a folder, a
# video, a cut-off video, a token.
ASMC_BINARY=target/debug/asmc python3 -m unittest discover -s tools/tests

# The workbench web client in headless Chromium with a fake camera: the
# error, its repair and the fix appear in order; the token prompt; HTTPS.
bash tools/check_client_in_chromium.sh target/debug/asmc target/client-error.png

# The preview report opens in a real browser (Debian's headless Chromium).
target/debug/asmc preview examples/drawer/drawer.asm -o target/preview-drawer
bash tools/check_report_in_chromium.sh target/preview-drawer target/preview-drawer/screenshot.png

# asmc export gltf of the examples through the Khronos glTF validator (Blender's importer reads them back
# in render/tests/test_gltf_import.py).
bash tools/check_gltf.sh target/debug/asmc

# Fuzzing at CI size: every cargo-fuzz target for a minute, crashes fail.
bash tools/fuzz.sh 60
