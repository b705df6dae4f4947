"""The pre-screen: how much of each object a viewpoint shows, before Cycles renders it.

A frame whose newest part is hidden is thrown away after rendering; at
seconds of Cycles per frame that is most of the cost of a dataset. The
built-in rasteriser of `asmc` (`asmc visibility`, one long-running process
speaking JSON lines) draws the id buffer of the same layout in
milliseconds, so a viewpoint that would be dropped is re-drawn instead of
rendered. The two renderers agree up to the pixels at silhouette edges;
the Blender pass still judges every frame it renders.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np


class PrescreenError(RuntimeError):
    """`asmc visibility` could not be started or answered with an error."""


def find_asmc(given: Path | None) -> Path | None:
    """The asmc binary: `--asmc`, else $ASMC, else `asmc` on the PATH."""
    if given is not None:
        return given
    env = os.environ.get("ASMC")
    if env:
        return Path(env)
    found = shutil.which("asmc")
    return Path(found) if found else None


def triangles(faces) -> list[list[int]]:
    """Polygons as triangle fans (the hands are made of quads)."""
    out = []
    for f in faces:
        out.extend([int(f[0]), int(f[i]), int(f[i + 1])] for i in range(1, len(f) - 1))
    return out


def _matrix(m: np.ndarray) -> list:
    return np.asarray(m, dtype=float).tolist()


class Prescreen:
    """A running `asmc visibility`; use as a context manager, or call `close`."""

    def __init__(self, asmc: Path):
        try:
            self.proc = subprocess.Popen(
                [str(asmc), "visibility"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                bufsize=1,
            )
        except OSError as e:
            raise PrescreenError(f"cannot start `{asmc} visibility` for the pre-screen: {e}") from e
        self.asmc = asmc

    def count(self, width: int, height: int, K, world_from_cam, objects: list[dict]) -> dict[int, int]:
        """Visible pixels per id. `objects` hold `id` and `mesh` + `pose`, or `vertices` + `triangles`."""
        request = {
            "width": width,
            "height": height,
            "K": _matrix(K),
            "world_from_cam": _matrix(world_from_cam),
            "objects": objects,
        }
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        if not line:
            err = self.proc.stderr.read().strip() if self.proc.poll() is not None else ""
            raise PrescreenError(
                f"`{self.asmc} visibility` stopped answering{': ' + err if err else ''} "
                "(is it an asmc with the `visibility` command?)"
            )
        reply = json.loads(line)
        if "error" in reply:
            raise PrescreenError(f"pre-screen: {reply['error']}")
        return {int(k): int(v) for k, v in reply["pixels"].items()}

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            stream.close()

    def __enter__(self) -> Prescreen:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
