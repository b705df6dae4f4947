"""Runs a Python entry point as if some modules were not installed: how the renderer's and the trainer's
tests check that `--help` needs no heavy import and that a missing dependency is one line and exit 3.

    python tools/run_without.py NAMES -m MODULE ARGS...     # NAMES: comma-separated top-level modules
    python tools/run_without.py NAMES SCRIPT ARGS...
"""

import importlib.abc
import runpy
import sys


class Refuse(importlib.abc.MetaPathFinder):
    def __init__(self, refused):
        self.refused = refused

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in self.refused:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


def main():
    sys.meta_path.insert(0, Refuse(set(sys.argv[1].split(","))))
    if sys.argv[2] == "-m":
        sys.argv = sys.argv[3:]
        runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
    else:
        sys.argv = sys.argv[2:]
        runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
