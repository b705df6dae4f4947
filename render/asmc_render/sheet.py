"""A contact sheet of rendered samples with their label boxes drawn in: for READMEs and eyeballing.

python -m asmc_render.sheet DATASET OUT.png [--columns 4] [--max 16]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .deps import EXIT_MISSING_DEPENDENCY, missing_dependency

if TYPE_CHECKING:  # main imports numpy after the dependency check, so that --help works without it
    import numpy as np

BOX_RGB = (255, 40, 40)


def draw_box(img: np.ndarray, cx: float, cy: float, w: float, h: float) -> None:
    H, W = img.shape[:2]
    x0, x1 = int(round((cx - w / 2) * W)), int(round((cx + w / 2) * W)) - 1
    y0, y1 = int(round((cy - h / 2) * H)), int(round((cy + h / 2) * H)) - 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W - 1), min(y1, H - 1)
    img[y0, x0 : x1 + 1] = img[y1, x0 : x1 + 1] = BOX_RGB
    img[y0 : y1 + 1, x0] = img[y0 : y1 + 1, x1] = BOX_RGB


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m asmc_render.sheet",
        description=__doc__.splitlines()[0],
        epilog="Exit status: 0 written, 1 no rendered image in the report, 2 usage error, "
        f"{EXIT_MISSING_DEPENDENCY} numpy or bpy is missing or cannot be imported.",
    )
    p.add_argument("dataset", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--columns", type=int, default=4)
    p.add_argument("--max", type=int, default=16)
    p.add_argument("--report", default="render_report.json")
    a = p.parse_args(argv)
    missing = missing_dependency(("numpy", "bpy"))
    if missing:
        print(f"{p.prog}: error: {missing}", file=sys.stderr)
        return EXIT_MISSING_DEPENDENCY
    import numpy as np

    from .blender import import_bpy
    from .imageio import write_png

    bpy = import_bpy()
    report = json.loads((a.dataset / a.report).read_text())
    tiles = []
    for e in report["rendered"][: a.max]:
        img = bpy.data.images.load(str(a.dataset / e["image"]))
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        tile = (px.reshape(h, w, 4)[::-1, :, :3] * 255 + 0.5).astype(np.uint8)
        for line in (a.dataset / e["label"]).read_text().splitlines():
            draw_box(tile, *map(float, line.split()[1:5]))
        tiles.append(tile)
    if not tiles:
        print("no rendered images in the report", file=sys.stderr)
        return 1
    h, w = tiles[0].shape[:2]
    cols = min(a.columns, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.full((rows * (h + 4) + 4, cols * (w + 4) + 4, 3), 255, np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[4 + r * (h + 4) : 4 + r * (h + 4) + t.shape[0], 4 + c * (w + 4) : 4 + c * (w + 4) + t.shape[1]] = t
    write_png(a.out, sheet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
