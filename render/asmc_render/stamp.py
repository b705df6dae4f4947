"""The stamp in a dataset's `labels/` folder: which build's jobs its images and labels come from.

A label's class number means a state of one build; after the assembly changes, class 1 may be a
bracket where it was a screw. The renderer refuses to add images of one build to a dataset of another,
`asmc build` warns about a kept dataset of another build, and `asmc-train` refuses a dataset whose build
is not that of the tables it trains for (docs/formats.md#provenance).
"""

from __future__ import annotations

import json
from pathlib import Path

from .imageio import write_atomic

STAMP = Path("labels") / "asmc-build.json"
SEQUENCES_STAMP = Path("asmc-build.json")  # at the top of a folder of rendered sequences
FORMAT = "asmc-dataset-stamp/1"


class OtherBuild(Exception):
    """The dataset folder holds images of another build (or of one it cannot tell)."""


def _short(build_id: str) -> str:
    return build_id[:12]


def claim(out: Path, build_id: str) -> None:
    """Stamp `out` as a dataset of `build_id`, or raise `OtherBuild` when it holds another build's labels.

    The stamp is written before any label, so a folder with labels and no stamp was not written by this
    renderer for a build it can name.
    """
    labels = out / "labels"
    unstamped = labels.is_dir() and any(labels.rglob("*.txt"))
    _claim(out / STAMP, out, build_id, f"{labels} holds labels" if unstamped else None)


def claim_sequences(out: Path, build_id: str) -> None:
    """`claim` for a folder of rendered sequences (docs/formats.md#rendered-sequences): its stamp is
    SEQUENCES_STAMP, and a sequence's truth.json without one is of a build it cannot name."""
    unstamped = out.is_dir() and any(out.glob("*/truth.json"))
    _claim(out / SEQUENCES_STAMP, out, build_id, f"{out} holds sequences" if unstamped else None)


def _claim(path: Path, out: Path, build_id: str, unstamped: str | None) -> None:
    """Write the stamp at `path` unless it is there with `build_id`; refuse another build's, and, when
    `unstamped` says what the folder holds without a stamp, refuse that too."""
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8")).get("build_id")
        except (OSError, UnicodeDecodeError, ValueError, AttributeError) as e:
            raise OtherBuild(f"{path} is not a stamp asmc-render wrote ({e}); render into another --out") from e
        if old == build_id:
            return
        raise OtherBuild(
            f"{out} holds the images of build {_short(str(old))}, and these jobs are of build {_short(build_id)} "
            "(the assembly or the build's options changed, so its class numbers may mean other states): "
            "render into another --out, or remove the old dataset first"
        )
    if unstamped:
        raise OtherBuild(
            f"{unstamped} but no {path.name} saying which build they come from: "
            "render into another --out, or remove them first"
        )
    stamp = {"format": FORMAT, "build_id": build_id}
    write_atomic(path, (json.dumps(stamp, indent=2) + "\n").encode("utf-8"))
