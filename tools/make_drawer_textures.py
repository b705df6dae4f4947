#!/usr/bin/env python3
"""Writes examples/drawer/textures/wood.png and wood_normal.png.

The drawer's panels are wood-veneered board: a pale brown with darker,
wavering grain lines running along the image's width (the renderer's box
projection lays the image's width along a panel's longer side for the
drawer's panels, see render/README.md), and a normal map whose shallow
grooves follow the dark lines, so that light rakes across the grain as on
real veneer. Both images tile seamlessly: the noise is periodic over the
image, since the renderer repeats it across a part.

Usage: python3 tools/make_drawer_textures.py [OUTPUT_DIR]
(default: examples/drawer/textures). Standard library only; deterministic.
"""

import math
import os
import random
import struct
import sys
import zlib

SIZE = 256
LIGHT = (214, 176, 128)  # sRGB of the veneer between grain lines
DARK = (150, 104, 62)    # sRGB of a grain line's core


def periodic_noise(rng, cells_x, cells_y):
    """Smooth value noise on the unit square that wraps at its edges."""
    grid = [[rng.random() for _ in range(cells_x)] for _ in range(cells_y)]

    def at(u, v):
        x, y = u * cells_x, v * cells_y
        x0, y0 = int(math.floor(x)), int(math.floor(y))
        fx, fy = x - x0, y - y0
        sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
        g = lambda i, j: grid[(y0 + j) % cells_y][(x0 + i) % cells_x]  # noqa: E731
        top = g(0, 0) + (g(1, 0) - g(0, 0)) * sx
        bottom = g(0, 1) + (g(1, 1) - g(0, 1)) * sx
        return top + (bottom - top) * sy

    return at


def grain_height():
    """Per pixel: 1 inside a grain line, 0 between, as rows of floats."""
    rng = random.Random(18)
    warp = periodic_noise(rng, 2, 4)      # slow waviness of the lines
    strength = periodic_noise(rng, 4, 8)  # lines fade in and out along their length
    fibres = periodic_noise(rng, 4, 64)   # fine streaks along the grain
    lines = 7                             # grain lines across the image
    rows = []
    for py in range(SIZE):
        v = py / SIZE
        row = []
        for px in range(SIZE):
            u = px / SIZE
            phase = (v + 0.18 * warp(u, v)) * lines
            ring = 0.5 + 0.5 * math.cos(2 * math.pi * phase)
            fine = 0.5 + 0.5 * math.cos(2 * math.pi * phase * 4)
            line = ring**8 * (0.5 + 0.6 * strength(u, v)) + 0.15 * fine**4
            row.append(min(1.0, 0.75 * line + 0.3 * fibres(u, v)))
        rows.append(row)
    return rows


def png(path, rows):
    raw = b"".join(b"\x00" + bytes(c for pixel in row for c in pixel) for row in rows)
    chunk = lambda kind, data: (  # noqa: E731
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )
    header = struct.pack(">IIBBBBB", SIZE, SIZE, 8, 2, 0, 0, 0)  # 8-bit RGB
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header))
        f.write(chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def colour(h):
    return tuple(round(a + (b - a) * h) for a, b in zip(LIGHT, DARK))


def normal(height, x, y, depth=2.0):
    """Tangent-space normal (OpenGL convention, +y up the image) of grooves along the dark lines."""
    dx = height[y][(x + 1) % SIZE] - height[y][(x - 1) % SIZE]
    dy = height[(y - 1) % SIZE][x] - height[(y + 1) % SIZE][x]  # image rows run down
    # Grain lines are grooves: the surface dips where the height is high.
    nx, ny, nz = dx * depth, dy * depth, 1.0
    n = math.sqrt(nx * nx + ny * ny + nz * nz)
    return tuple(round(255 * (c / n * 0.5 + 0.5)) for c in (nx, ny, nz))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("examples", "drawer", "textures")
    os.makedirs(out, exist_ok=True)
    height = grain_height()
    png(os.path.join(out, "wood.png"), [[colour(h) for h in row] for row in height])
    png(os.path.join(out, "wood_normal.png"), [[normal(height, x, y) for x in range(SIZE)] for y in range(SIZE)])


if __name__ == "__main__":
    main()
