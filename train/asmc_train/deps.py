"""The trainer's heavy dependencies, checked in one place before a command uses them.

`--help` and argument errors import none of them. Training and export need all four, so the command line
imports them up front: a missing one is then one line on stderr and exit status 3, before any work (onnx
would otherwise first be imported by the export after the last epoch), never a traceback.
"""

from __future__ import annotations

import importlib

EXIT_MISSING_DEPENDENCY = 3
INSTALL = "pip install -c train/constraints.txt -e train/"
REQUIRED = ("torch", "ultralytics", "onnx", "yaml")


def missing_dependency(names: tuple[str, ...] = REQUIRED) -> str | None:
    """Why the first of `names` that fails to import does (one line), or None when all import."""
    for name in names:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            # The module itself, or one it imports (opencv's cv2 for ultralytics, say): the install adds either.
            return f"{(e.name or name).partition('.')[0]} is not installed ({INSTALL})"
        except (ImportError, OSError) as e:
            # Installed but unloadable, e.g. a CUDA torch without its libraries: the error says which.
            first = next((line for line in str(e).splitlines() if line.strip()), type(e).__name__)
            return f"{name} cannot be imported: {first.strip()}"
    return None
