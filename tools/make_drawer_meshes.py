#!/usr/bin/env python3
"""Writes examples/drawer/meshes/front.stl, the drawer front.

The front is the one drawer part whose shape matters beyond a box: it slides
onto two wooden dowels, so its back face has two blind holes that take them
(radius 4.25 mm for 4 mm dowels, 15 mm deep: the length a dowel stands out
of a side). A box primitive would make the mated dowels overlap the front.
The grid of 9 x 4 square cells (36 mm) on the back face puts the holes at
cell centres, x = +-144 mm and z = -18 mm, the positions drawer.asm mounts
them at (holed cells must be square, see meshgen._circle). The front is
taller and wider than the drawer box (100 mm high, 300 mm wide), as drawer
fronts are.

Usage: python3 tools/make_drawer_meshes.py [OUTPUT_DIR]
(default: examples/drawer/meshes). Standard library only; deterministic.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import meshgen  # noqa: E402

SIZE = (324.0, 18.0, 144.0)       # width, thickness, height
CELLS = (9, 1, 4)                 # 36 mm square cells on the back face
SOCKETS = [(0, 0, 1), (8, 0, 1)]  # cells of x = -144 and x = +144, z = -18


def front():
    holes = [{"axis": "y", "cell": c, "r": 4.25, "depth": 15.0, "from": -1} for c in SOCKETS]
    return meshgen.holed_box(SIZE, CELLS, holes)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "examples", "drawer", "meshes")
    os.makedirs(out, exist_ok=True)
    mesh = front()
    if meshgen.check_closed(mesh):
        raise SystemExit("front.stl: mesh is not closed")
    path = os.path.join(out, "front.stl")
    mesh.write_stl(path, "drawer front")
    print(f"{path}: {len(mesh.tris)} triangles, {os.path.getsize(path)} bytes")


if __name__ == "__main__":
    main()
