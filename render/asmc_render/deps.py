"""The renderer's heavy dependencies, checked in one place before rendering starts.

`--help` and the job-file checks import none of them. Rendering needs all three, so the command line
imports them up front: a missing one is then one line on stderr and exit status 3, before any frame
(OpenEXR would otherwise first be imported after Blender rendered the first one), never a traceback.
"""

from __future__ import annotations

import importlib

EXIT_MISSING_DEPENDENCY = 3
INSTALL = "pip install -c render/constraints.txt ./render, Python 3.11"
REQUIRED = ("numpy", "bpy", "OpenEXR")
# `--ray` only: an extra of the package (render/setup.sh installs it).
RAY_INSTALL = "pip install -c render/constraints.txt './render[ray]', or bash render/setup.sh"


def missing_dependency(names: tuple[str, ...] = REQUIRED, install: str = INSTALL) -> str | None:
    """Why the first of `names` that fails to import does (one line), or None when all import."""
    for name in names:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            # The module itself, or one it imports (a dependency of bpy's, say): the install adds either.
            return f"{(e.name or name).partition('.')[0]} is not installed ({install})"
        except (ImportError, OSError) as e:
            # Installed but unloadable, e.g. bpy without a system library it links: the error says which.
            first = next((line for line in str(e).splitlines() if line.strip()), type(e).__name__)
            return f"{name} cannot be imported: {first.strip()}"
    return None
