#!/usr/bin/env python3
"""Writes the glTF 2.0 test fixtures of tests/fixtures/gltf/ and
tests/fixtures/check/meshes/.

* gltf/box.gltf + box.bin: a 20 x 10 x 40 mm box (glTF x, y, z; metres in
  the file) under a root node moved 10 mm up (glTF +y): one mesh node, so
  a part needs no `node`.
* gltf/car.glb, and the same in check/meshes/car.glb: a root `car` moved
  0.1 m along +x, with two mesh nodes `body` (a 100 x 20 x 40 mm box) and
  `wheel` (a 40 x 40 x 10 mm box moved 30 mm along glTF +z).
* gltf/embedded.gltf: one triangle, its buffer in a data: URI.
* check/meshes/lost.gltf: a buffer file that does not exist.

tests/gltf.rs states every number above again, converted into asmc's
z-up frame, and checks the loader against them.

Usage: python3 tools/make_gltf_fixtures.py [REPO_ROOT]. Standard library
only; the output is byte-for-byte deterministic.
"""

import base64
import json
import os
import struct
import sys

FLOAT, USHORT = 5126, 5123


def box(sx, sy, sz):
    """8 corners and 12 outward triangles of a box centred on the origin."""
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    v = [(x, y, z) for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]
    # Corner k has bits (x, y, z) = (k >> 2, k >> 1, k) & 1.
    t = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5),  # -x, +x
         (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),  # -y, +y
         (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # -z, +z
    return v, t


def document(meshes, nodes, roots, uri_of):
    """A glTF document of `meshes` (lists of (vertices, triangles)) in one
    buffer, and the buffer's bytes; `uri_of(bytes)` gives the buffer's URI
    (None: the GLB BIN chunk)."""
    data = b""
    views, accessors, out_meshes = [], [], []
    for vertices, triangles in meshes:
        pos = b"".join(struct.pack("<3f", *p) for p in vertices)
        idx = b"".join(struct.pack("<3H", *t) for t in triangles)
        idx += b"\0" * (-len(idx) % 4)
        for body, count, kind, ctype, extra in (
            (pos, len(vertices), "VEC3", FLOAT, {
                "min": [min(p[i] for p in vertices) for i in range(3)],
                "max": [max(p[i] for p in vertices) for i in range(3)],
            }),
            (idx, 3 * len(triangles), "SCALAR", USHORT, {}),
        ):
            views.append({"buffer": 0, "byteOffset": len(data), "byteLength": len(body)})
            accessors.append(dict(bufferView=len(views) - 1, componentType=ctype,
                                  count=count, type=kind, **extra))
            data += body
        out_meshes.append({"primitives": [{
            "attributes": {"POSITION": len(accessors) - 2},
            "indices": len(accessors) - 1,
        }]})
    buffer = {"byteLength": len(data)}
    uri = uri_of(data)
    if uri is not None:
        buffer["uri"] = uri
    doc = {
        "asset": {"version": "2.0", "generator": "tools/make_gltf_fixtures.py"},
        "scene": 0,
        "scenes": [{"nodes": roots}],
        "nodes": nodes,
        "meshes": out_meshes,
        "buffers": [buffer],
        "bufferViews": views,
        "accessors": accessors,
    }
    return doc, data


def dump(doc):
    return json.dumps(doc, indent=1, sort_keys=True).encode() + b"\n"


def glb(doc, data):
    js = json.dumps(doc, sort_keys=True).encode()
    js += b" " * (-len(js) % 4)
    data += b"\0" * (-len(data) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    body += struct.pack("<II", len(data), 0x004E4942) + data
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def write(path, content):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(content)


def main(root):
    gltf_dir = os.path.join(root, "tests", "fixtures", "gltf")
    check_meshes = os.path.join(root, "tests", "fixtures", "check", "meshes")

    doc, data = document(
        [box(0.02, 0.01, 0.04)],
        [{"name": "root", "translation": [0, 0.01, 0], "children": [1]},
         {"name": "box", "mesh": 0}],
        [0], lambda _: "box.bin")
    write(os.path.join(gltf_dir, "box.gltf"), dump(doc))
    write(os.path.join(gltf_dir, "box.bin"), data)

    doc, data = document(
        [box(0.1, 0.02, 0.04), box(0.04, 0.04, 0.01)],
        [{"name": "car", "translation": [0.1, 0, 0], "children": [1, 2]},
         {"name": "body", "mesh": 0},
         {"name": "wheel", "mesh": 1, "translation": [0, 0, 0.03]}],
        [0], lambda _: None)
    for d in (gltf_dir, check_meshes):
        write(os.path.join(d, "car.glb"), glb(doc, data))

    triangle = ([(0, 0, 0), (0.01, 0, 0), (0, 0.01, 0)], [(0, 1, 2)])
    doc, _ = document(
        [triangle], [{"name": "tri", "mesh": 0}], [0],
        lambda b: "data:application/octet-stream;base64," + base64.b64encode(b).decode())
    write(os.path.join(gltf_dir, "embedded.gltf"), dump(doc))

    doc, _ = document([triangle], [{"name": "tri", "mesh": 0}], [0], lambda _: "lost.bin")
    write(os.path.join(check_meshes, "lost.gltf"), dump(doc))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else
         os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
