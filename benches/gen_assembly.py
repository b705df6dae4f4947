#!/usr/bin/env python3
"""Writes a generated assembly of N parts for the compile benchmarks.

The assembly is a row of plates, each mounted on the east edge of the one
before, every plate with a 4 x 4 grid of holes carrying a pin (or a long
pin on every other plate), and a bracket with a screw in it. Per plate the
pin and the bracket may go in either order, the screw after the bracket,
and the next plate after both: six correct states and eight correct edges
per plate, so the correct graph grows linearly with the parts.

Every part is a mesh of about 5,000 triangles (binary STL, closed,
written here; nothing is downloaded), so the geometry tests (collision,
distinguishability, similarity) work on realistic triangle counts.

The error rules are the standard pack with absolute lengths (radius 30 mm,
symmetry tolerance 2 mm): with the default fractions of the extent, the
number of candidate sites would grow with the length of the row, and the
output with the square of the parts.

Usage: gen_assembly.py PARTS OUT_DIR [--distinct] [--shapes] [--json FILE]
(writes OUT_DIR/plates_PARTS.asm and
OUT_DIR/meshes/*.stl). The same arguments give byte-identical files.
"""

import math
import struct
import sys
from pathlib import Path

PLATE = (120.0, 120.0, 6.0)  # mm
PITCH = 25.0                  # hole grid
GRID = 4                      # 4 x 4 holes per plate
SEGMENTS = 64                 # around a surface of revolution


def box(size, cells):
    """A closed box centred on the origin, each face a grid of cells
    (cells = (nx, ny, nz) divisions per axis, shared by the faces that meet
    at an edge, so the mesh is watertight). Triangles wound outward."""
    verts, index, tris = [], {}, []

    def vertex(p):
        key = tuple(round(c, 9) for c in p)
        if key not in index:
            index[key] = len(verts)
            verts.append(key)
        return index[key]

    half = [s / 2 for s in size]
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1.0, 1.0):
            nu, nv = cells[u], cells[v]
            for i in range(nu):
                for j in range(nv):
                    quad = []
                    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0.0, 0.0, 0.0]
                        p[axis] = sign * half[axis]
                        p[u] = -half[u] + size[u] * (i + di) / nu
                        p[v] = -half[v] + size[v] * (j + dj) / nv
                        quad.append(vertex(p))
                    a, b, c, d = quad
                    # (u, v, axis) is right-handed: counter-clockwise seen
                    # from +axis; reversed on the negative face.
                    if sign > 0:
                        tris += [(a, b, c), (a, c, d)]
                    else:
                        tris += [(a, c, b), (a, d, c)]
    return verts, tris


def revolve(profile, segments=SEGMENTS):
    """A closed surface of revolution about +z. `profile` runs from a point
    on the axis at the bottom to one on the axis at the top, as (r, z)."""
    verts, tris = [], []
    rings = []
    for r, z in profile:
        if r == 0.0:
            rings.append([len(verts)])
            verts.append((0.0, 0.0, z))
            continue
        ring = []
        for k in range(segments):
            t = 2 * math.pi * k / segments
            ring.append(len(verts))
            verts.append((r * math.cos(t), r * math.sin(t), z))
        rings.append(ring)
    for lower, upper in zip(rings, rings[1:]):
        for k in range(segments):
            k1 = (k + 1) % segments
            if len(lower) == 1:
                tris.append((lower[0], upper[k1], upper[k]))
            elif len(upper) == 1:
                tris.append((lower[k], lower[k1], upper[0]))
            else:
                tris.append((lower[k], lower[k1], upper[k1]))
                tris.append((lower[k], upper[k1], upper[k]))
    return verts, tris


def subdivide(profile, pieces):
    """Each segment of the profile cut into `pieces`, for the triangle count."""
    out = [profile[0]]
    for (r0, z0), (r1, z1) in zip(profile, profile[1:]):
        for i in range(1, pieces + 1):
            f = i / pieces
            out.append((r0 + (r1 - r0) * f, z0 + (z1 - z0) * f))
    return out


def write_stl(path, mesh):
    verts, tris = mesh
    with open(path, "wb") as f:
        f.write(b"asmc bench mesh".ljust(80, b"\0"))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            a, b, c = (verts[i] for i in t)
            u = [b[k] - a[k] for k in range(3)]
            v = [c[k] - a[k] for k in range(3)]
            n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
            length = math.sqrt(sum(x * x for x in n)) or 1.0
            f.write(struct.pack("<3f", *(x / length for x in n)))
            for p in (a, b, c):
                f.write(struct.pack("<3f", *p))
            f.write(b"\0\0")


def meshes():
    """(file name, mesh) of every part type: about 5,000 triangles each."""
    pin = subdivide([(0.0, -8.0), (2.5, -8.0), (2.5, 8.0), (0.0, 8.0)], 13)
    long_pin = subdivide([(0.0, -10.0), (2.5, -10.0), (2.5, 10.0), (0.0, 10.0)], 13)
    screw = subdivide(
        [(0.0, -10.0), (2.0, -10.0), (2.0, 6.0), (4.0, 6.0), (4.0, 10.0), (0.0, 10.0)], 8
    )
    return [
        ("plate.stl", box(PLATE, (34, 34, 1))),
        ("bracket.stl", box((40.0, 20.0, 20.0), (30, 16, 16))),
        ("pin.stl", revolve(pin)),
        ("long_pin.stl", revolve(long_pin)),
        ("screw.stl", revolve(screw)),
    ]


def holes():
    """(name, x, y) of the plate's grid, row by row."""
    offset = (GRID - 1) * PITCH / 2
    return [
        (f"h{i}{j}", -offset + i * PITCH, -offset + j * PITCH)
        for i in range(GRID)
        for j in range(GRID)
    ]


# Part kinds: (mesh file, primitive shape of about its size, mounts).
KINDS = {
    "plate": (
        "plate.stl",
        ("box", list(PLATE)),
        [("west", "edge", (-PLATE[0] / 2, 0, 0), "-x"), ("east", "socket", (PLATE[0] / 2, 0, 0), "+x")]
        + [(name, "hole", (x, y, PLATE[2] / 2), "+z") for name, x, y in holes()],
    ),
    "pin": ("pin.stl", ("cylinder", [2.5, 16]), [("end", "peg", (0, 0, -8), "-z")]),
    "long_pin": ("long_pin.stl", ("cylinder", [2.5, 20]), [("end", "peg", (0, 0, -10), "-z")]),
    "bracket": (
        "bracket.stl",
        ("box", [40, 20, 20]),
        [("seat", "foot", (-10, 0, -10), "-z"), ("top", "hole", (10, 0, 10), "+z")],
    ),
    "screw": ("screw.stl", ("cylinder", [2, 20]), [("tip", "tip", (0, 0, -10), "-z")]),
}


def model(parts, distinct=False, shapes=False):
    """The assembly with exactly `parts` part instances, as plain data (the
    .asm and the JSON are both written from it).

    Module k holds plate[k] (the start for k = 0), then a pin (a long pin
    for odd k), a bracket and a screw; the last module may be cut short.
    `distinct` declares every instance as a part of its own (a longer file,
    for the parse benchmark); `shapes` uses primitive shapes for meshes."""
    order = []
    k = 0
    while len(order) < parts:
        for kind in ("plate", "pin", "bracket", "screw"):
            if len(order) < parts:
                order.append((k, "long_pin" if kind == "pin" and k % 2 else kind))
        k += 1
    modules = k
    # Instance of (module, kind) -> its name, and the part declarations.
    names, counts = {}, {}
    for m, kind in order:
        i = counts.get(kind, 0)
        counts[kind] = i + 1
        names[(m, kind)] = f"{kind}{m}" if distinct else f"{kind}[{i}]"

    def part(name, kind, count):
        mesh, shape, mounts = KINDS[kind]
        return {
            "name": name,
            "count": count,
            "type": kind if distinct else None,
            "shape": {shape[0]: shape[1]} if shapes else None,
            "mesh": None if shapes else f"meshes/{mesh}",
            "mounts": [
                {"id": i, "kind": c, "at": list(at), "facing": f} for i, c, at, f in mounts
            ],
        }

    if distinct:
        declared = [part(names[(m, kind)], kind, None) for m, kind in order]
    else:
        declared = [part(kind, kind, n) for kind, n in counts.items()]
    grid = holes()
    steps, last = [], []  # `last`: the steps the next plate waits for
    for m, kind in order:
        name = names[(m, kind)]
        # A different hole on each plate, so the wrong-location sites vary.
        pin_hole = grid[(5 + m) % len(grid)][0]
        bracket_hole = grid[(10 + 3 * m) % len(grid)][0]
        if bracket_hole == pin_hole:
            bracket_hole = grid[(11 + 3 * m) % len(grid)][0]
        plate = names[(m, "plate")]
        if kind == "plate":
            if m == 0:
                continue
            step = (f"plate{m}", last, f"{name}.west", f"{names[(m - 1, 'plate')]}.east")
            last = [f"plate{m}"]
        elif kind in ("pin", "long_pin"):
            after = [f"plate{m}"] if m > 0 else ["start"]
            step = (f"pin{m}", after, f"{name}.end", f"{plate}.{pin_hole}")
            last = [f"pin{m}"]
        elif kind == "bracket":
            after = [f"plate{m}"] if m > 0 else ["start"]
            step = (f"bracket{m}", after, f"{name}.seat", f"{plate}.{bracket_hole}")
            last = [f"pin{m}", f"bracket{m}"]
        else:
            step = (f"screw{m}", [f"bracket{m}"], f"{name}.tip", f"{names[(m, 'bracket')]}.top")
            last = [f"pin{m}", f"screw{m}"]
        sid, after, moving, target = step
        steps.append({"id": sid, "after": after, "mount": [{"moving": moving, "target": target}]})
    return {
        "name": f"plates_{parts}",
        "title": f"{parts} parts on {modules} plates",
        "units": "mm",
        "connectors": [["edge", "socket"], ["peg", "hole"], ["foot", "hole"], ["tip", "hole"]],
        "parts": declared,
        "start": names[(0, "plate")],
        "steps": steps,
        "errors": [
            {"rule": "std.wrong_location", "with": {"radius": "30mm"}},
            {"rule": "std.wrong_orientation", "with": {}},
            {"rule": "std.omission", "with": {}},
            {"rule": "std.similar_part", "with": {}},
            {"rule": "std.symmetric_location", "with": {"tolerance": "2mm"}},
        ],
    }


def number(x):
    return f"{x:g}"


def asm_text(a):
    """The model as an .asm file."""
    out = [
        "// Generated by benches/gen_assembly.py: do not edit.",
        "use std",
        "",
        f"assembly {a['name']} {{",
        f'  title "{a["title"]}"',
        f"  units {a['units']}",
        "",
    ]
    out += [f"  connector {x} fits {y}" for x, y in a["connectors"]]
    for p in a["parts"]:
        count = f"[{p['count']}]" if p["count"] else ""
        out.append(f"  part {p['name']}{count} {{")
        if p["mesh"]:
            out.append(f'    mesh "{p["mesh"]}"')
        else:
            (kind, size), = p["shape"].items()
            args = ", ".join(map(number, size)) if kind == "box" else (
                f"r: {number(size[0])}, h: {number(size[1])}"
            )
            out.append(f"    shape {kind}({args})")
        if p["type"]:
            out.append(f"    type {p['type']}")
        for m in p["mounts"]:
            at = ", ".join(map(number, m["at"]))
            out.append(f"    mount {m['id']}: {m['kind']} at ({at}) facing {m['facing']}")
        out.append("  }")
    out += ["", f"  start {a['start']}", ""]
    for s in a["steps"]:
        after = f" after {', '.join(s['after'])}" if s["after"] else ""
        matings = "; ".join(f"mount {m['moving']} on {m['target']}" for m in s["mount"])
        out.append(f"  step {s['id']}{after} {{ {matings} }}")
    out += ["", "  errors {"]
    for e in a["errors"]:
        tuning = ", ".join(f"{k} = {v}" for k, v in e["with"].items())
        out.append(f"    use {e['rule']}" + (f" with {tuning}" if tuning else ""))
    out += ["  }", "}", ""]
    return "\n".join(out)


def without_nulls(x):
    """Fields that do not apply are left out of the JSON, as in the .asm."""
    if isinstance(x, dict):
        return {k: without_nulls(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [without_nulls(v) for v in x]
    return x


def main():
    import argparse
    import json

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("parts", type=int)
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--distinct", action="store_true",
                    help="one part declaration per instance (a longer file)")
    ap.add_argument("--shapes", action="store_true",
                    help="primitive shapes instead of meshes")
    ap.add_argument("--json", type=Path, help="also write the model as JSON here")
    args = ap.parse_args()
    if args.parts < 1:
        sys.exit("PARTS must be at least 1")
    a = model(args.parts, args.distinct, args.shapes)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    if not args.shapes:
        (args.out_dir / "meshes").mkdir(exist_ok=True)
        for name, mesh in meshes():
            path = args.out_dir / "meshes" / name
            if not path.exists():
                write_stl(path, mesh)
    suffix = ("_distinct" if args.distinct else "") + ("_shapes" if args.shapes else "")
    asm = args.out_dir / f"plates_{args.parts}{suffix}.asm"
    asm.write_text(asm_text(a))
    if args.json:
        args.json.write_text(json.dumps(without_nulls(a)) + "\n")
    print(asm)


if __name__ == "__main__":
    main()
