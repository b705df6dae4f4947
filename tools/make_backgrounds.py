#!/usr/bin/env python3
"""Writes a few small, deterministic background images (PNG) for the
`backgrounds "backgrounds/"` folders of the examples and language fixtures,
so that a render block always names a folder that exists and holds images.
Real projects put photographs of their workplace there.

Usage: python3 tools/make_backgrounds.py DIR [DIR ...]
(default: examples/drawer/backgrounds and tests/fixtures/language/backgrounds).
Standard library only.
"""

import math
import os
import struct
import sys
import zlib

SIZE = 64


def png(path, pixel):
    rows = b""
    for y in range(SIZE):
        rows += b"\0" + bytes(c for x in range(SIZE) for c in pixel(x, y))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    head = struct.pack(">IIBBBBB", SIZE, SIZE, 8, 2, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(data)


def noise(x, y, seed):
    # a small integer hash: the same pixels on every machine
    h = (x * 374761393 + y * 668265263 + seed * 2147483647) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    return (h ^ (h >> 16)) & 0xFF


def wood(x, y):
    g = 0.5 + 0.5 * math.sin(0.35 * x + 2.0 * math.sin(0.08 * y))
    n = noise(x, y, 1) / 255.0 * 0.15
    return (int(120 + 70 * g + 30 * n), int(80 + 45 * g + 20 * n), int(40 + 20 * g))


def tiles(x, y):
    edge = x % 16 == 0 or y % 16 == 0
    v = 90 if edge else 200 + noise(x // 16, y // 16, 2) % 40
    return (v, v, v - 10)


def desk(x, y):
    n = noise(x, y, 3) % 24
    return (60 + n, 70 + n, 80 + n)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.join(here, "..")
    dirs = sys.argv[1:] or [os.path.join(root, "examples", "drawer", "backgrounds"),
                            os.path.join(root, "tests", "fixtures", "language", "backgrounds")]
    for d in dirs:
        os.makedirs(d, exist_ok=True)
        for name, fn in (("wood.png", wood), ("tiles.png", tiles), ("desk.png", desk)):
            png(os.path.join(d, name), fn)
            print(os.path.join(d, name))


if __name__ == "__main__":
    main()
