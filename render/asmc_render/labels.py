"""From the object-index pass to visibility counts, the keep/drop decision and a YOLO box."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def visible_counts(index: np.ndarray, ids: dict[str, int]) -> dict[str, int]:
    """Pixels per instance whose first camera hit is that instance's pass index."""
    ids_arr = np.rint(index).astype(np.int64)
    values, counts = np.unique(ids_arr, return_counts=True)
    by_id = dict(zip(values.tolist(), counts.tolist()))
    return {name: int(by_id.get(i, 0)) for name, i in ids.items()}


@dataclass(frozen=True)
class Box:
    """Pixel box, edges in continuous coordinates: x0 <= x < x1, y0 <= y < y1."""

    x0: int
    y0: int
    x1: int
    y1: int

    def yolo(self, width: int, height: int) -> tuple[float, float, float, float]:
        return (
            (self.x0 + self.x1) / 2 / width,
            (self.y0 + self.y1) / 2 / height,
            (self.x1 - self.x0) / width,
            (self.y1 - self.y0) / height,
        )


def union_box(index: np.ndarray, pass_indices: list[int]) -> Box | None:
    """The extent of the pixels showing any of the given objects, or None if none shows."""
    mask = np.isin(np.rint(index).astype(np.int64), pass_indices)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return None
    return Box(int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)


def yolo_line(cls: int, box: Box, width: int, height: int) -> str:
    cx, cy, w, h = box.yolo(width, height)
    return f"{cls} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}\n"


@dataclass(frozen=True)
class Verdict:
    keep: bool
    reason: str | None
    detail: str | None


def judge(counts: dict[str, int], newest: list[str], labelled: list[str], min_visible_px: int) -> Verdict:
    """Keep a frame only if the part that was just mounted can be seen.

    With no `newest` part (the start state) the whole assembly must show
    `min_visible_px` pixels instead; a frame with nothing of the assembly in
    view is never kept, whatever the threshold.
    """
    if newest:
        seen = sum(counts[n] for n in newest)
        if seen < min_visible_px:
            return Verdict(
                False,
                "newest_occluded",
                f"newest part {'+'.join(newest)} shows {seen} px < min_visible_px {min_visible_px}",
            )
    seen_all = sum(counts[n] for n in labelled)
    if seen_all == 0:
        return Verdict(False, "assembly_not_visible", "no pixel of the assembly is in view")
    if not newest and seen_all < min_visible_px:
        return Verdict(False, "assembly_occluded", f"assembly shows {seen_all} px < min_visible_px {min_visible_px}")
    return Verdict(True, None, None)
