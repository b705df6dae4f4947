#!/usr/bin/env bash
# Creates the Python 3.11 venv the renderer runs in and installs the asmc-render
# package into it, with every dependency from PyPI at the version of
# constraints.txt (bpy is a ~350 MB wheel, ~1.6 GB installed), with the
# `ray` extra that --ray needs (a ~76 MB wheel, ~240 MB installed, ~15 s).
#
#   bash render/setup.sh [VENV_DIR]        # default: .venv-render
#   VENV_DIR/bin/asmc-render --jobs BUILD/render/jobs.jsonl --out dataset/
#
# PYTHON=/path/to/python3.11 picks the interpreter. The install is a normal
# (not editable) one, as a user gets it: the tests then check the installed
# package, and rerunning this script after an edit reinstalls it (seconds;
# the pinned dependencies are already there).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${1:-.venv-render}"

find_python() {
  local c
  for c in "${PYTHON:-}" python3.11 python3; do
    [ -n "$c" ] || continue
    command -v "$c" >/dev/null 2>&1 || continue
    if "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      echo "$c"
      return 0
    fi
  done
  return 1
}

if ! py="$(find_python)"; then
  echo "setup.sh: bpy 4.2 needs Python 3.11, and none was found." >&2
  echo "  Install it (e.g. apt-get install python3.11 python3.11-venv, or pyenv install 3.11)" >&2
  echo "  or point PYTHON at one: PYTHON=/usr/bin/python3.11 bash $0 $venv" >&2
  exit 2
fi

if [ ! -x "$venv/bin/python" ]; then
  echo "setup.sh: creating $venv with $("$py" --version 2>&1)" >&2
  "$py" -m venv "$venv"
fi
# setuptools builds in render/build/ and installs everything it finds there: start from an empty one,
# so that a module deleted from the source does not live on in the venv.
rm -rf "$here/build"
"$venv/bin/python" -m pip install --disable-pip-version-check --quiet \
  -c "$here/constraints.txt" "$here[ray]"
"$venv/bin/python" -c 'import bpy, OpenEXR, ray, asmc_render; print("setup.sh: ready: bpy", bpy.app.version_string, "| run:", "'"$venv"'/bin/asmc-render --help")'
