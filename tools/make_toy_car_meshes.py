#!/usr/bin/env python3
"""Writes the STEMFIE-style meshes of examples/toy_car/meshes/.

The toy car of IndustReal is built from STEMFIE parts: beams and braces on a
12.5 mm hole grid, pins, a screw and two pre-assembled wheel units. These
meshes are simplified stand-ins (no chamfers, no side holes that no step
uses) with the real grid, real through-holes and the dimensions that
examples/toy_car/toy_car.asm mounts them by; every dimension below is also
written in that file's mount coordinates. Units are millimetres; each mesh is
centred on its bounding box except pins and the screw, whose origin is the
shoulder under the head (the point that sits on the hole).

Usage: python3 tools/make_toy_car_meshes.py [OUTPUT_DIR]
(default: examples/toy_car/meshes next to this tools/ folder). Standard
library only; the output is byte-for-byte deterministic.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import meshgen  # noqa: E402

PITCH = 12.5      # STEMFIE hole grid
HOLE_R = 3.3      # hole radius: pins and axles (r = 3.1) slide in freely
PIN_R = 3.1
BASE_T = PITCH / 2  # the base brace is half a pitch thick


def beam(cells, transverse=()):
    """A 12.5 x 12.5 beam `cells` holes long along x: vertical holes in every
    cell except those in `transverse`, which carry an axle hole along y."""
    holes = []
    for k in range(cells):
        axis = "y" if k in transverse else "z"
        holes.append({"axis": axis, "cell": (k, 0, 0), "r": HOLE_R})
    return meshgen.holed_box((cells * PITCH, PITCH, PITCH), (cells, 1, 1), holes)


def base():
    """The base brace: 12 x 3 holes, half a pitch thick."""
    holes = [{"axis": "z", "cell": (i, j, 0), "r": HOLE_R} for i in range(12) for j in range(3)]
    return meshgen.holed_box((12 * PITCH, 3 * PITCH, BASE_T), (12, 3, 1), holes)


def bracket():
    """The front bracket: a 2-hole brace, half a pitch thick; the rear hole
    takes the screw, the front hole the stub of the front wheel unit."""
    holes = [{"axis": "z", "cell": (i, 0, 0), "r": HOLE_R} for i in range(2)]
    return meshgen.holed_box((2 * PITCH, PITCH, BASE_T), (2, 1, 1), holes)


def pin():
    """A chassis pin: the shank goes through a beam and the base
    (12.5 + 6.25 mm), the head stays on top. Origin: the shoulder."""
    shank = PITCH + BASE_T
    return meshgen.lathe([(-shank, 0), (-shank, PIN_R), (0, PIN_R), (0, 5.0), (2.5, 5.0), (2.5, 0)])


def screw():
    """The front bracket screw: through bracket, beam and base
    (6.25 + 12.5 + 6.25 mm), a wider and taller head. Origin: the shoulder."""
    shank = BASE_T + PITCH + BASE_T
    return meshgen.lathe([(-shank, 0), (-shank, 2.9), (0, 2.9), (0, 5.5), (3.0, 5.5), (3.0, 0)])


WHEEL_R = 12.5
HALF_BEAM = PITCH / 2


def wheel_side(sign):
    """Collar, wheel and hub cap on one side of a wheel unit, from the beam
    face (|y| = 6.25) outwards, as one solid of revolution about y."""
    prof = [(HALF_BEAM, 0), (HALF_BEAM, 5.0), (20.0, 5.0), (20.0, WHEEL_R),
            (30.0, WHEEL_R), (30.0, PIN_R), (32.0, PIN_R), (32.0, 0)]
    m = meshgen.lathe(prof, axis="y")
    if sign > 0:
        return m
    # mirror through y = 0 as a rotation of 180 degrees about z, which keeps
    # the triangles' orientation (a reflection would turn them inside out)
    return m.transformed(lambda p: (-p[0], -p[1], p[2]))


def rear_wheel_assembly():
    """Axle through the rear chassis' cross hole, collars, two wheels.
    Centre: the axle centre. The axle between the collars is the part of the
    profile with r = 3.1 (it sits in the beam's hole)."""
    prof = [(-32.0, 0), (-32.0, PIN_R), (-30.0, PIN_R), (-30.0, WHEEL_R), (-20.0, WHEEL_R),
            (-20.0, 5.0), (-HALF_BEAM, 5.0), (-HALF_BEAM, PIN_R), (HALF_BEAM, PIN_R),
            (HALF_BEAM, 5.0), (20.0, 5.0), (20.0, WHEEL_R), (30.0, WHEEL_R), (30.0, PIN_R),
            (32.0, PIN_R), (32.0, 0)]
    return meshgen.lathe(prof, axis="y")


def front_wheel_assembly():
    """A one-pitch holder block carrying the axle, with a stub on top that
    goes up into the bracket's front hole. Centre: the holder's centre (the
    axle centre)."""
    m = meshgen.box((PITCH, PITCH, PITCH))
    m.extend(wheel_side(+1))
    m.extend(wheel_side(-1))
    stub = meshgen.lathe([(HALF_BEAM, 0), (HALF_BEAM, PIN_R), (HALF_BEAM + BASE_T, PIN_R),
                          (HALF_BEAM + BASE_T, 0)], axis="z")
    m.extend(stub)
    return m


MESHES = {
    "base.stl": base,
    "front_chassis.stl": lambda: beam(5),
    "rear_chassis.stl": lambda: beam(7, transverse=(1,)),
    "short_rear_chassis.stl": lambda: beam(5, transverse=(1,)),
    "pin.stl": pin,
    "front_bracket.stl": bracket,
    "front_bracket_screw.stl": screw,
    "front_wheel_assembly.stl": front_wheel_assembly,
    "rear_wheel_assembly.stl": rear_wheel_assembly,
}


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "examples", "toy_car", "meshes")
    os.makedirs(out, exist_ok=True)
    for name, build in sorted(MESHES.items()):
        mesh = build()
        if name != "front_wheel_assembly.stl" and meshgen.check_closed(mesh):
            # the wheel unit is several touching solids; the others are one
            raise SystemExit(f"{name}: mesh is not closed")
        path = os.path.join(out, name)
        mesh.write_stl(path, name)
        print(f"{path}: {len(mesh.tris)} triangles, {os.path.getsize(path)} bytes")


if __name__ == "__main__":
    main()
