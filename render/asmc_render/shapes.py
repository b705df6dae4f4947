"""Triangle meshes of the hand distractors, as plain vertex and face arrays."""

from __future__ import annotations

import math

import numpy as np

from .sampling import HandSpec, rotation, transform, translation


def box(sx: float, sy: float, sz: float) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    v = np.array([[x, y, z] for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (-sz / 2, sz / 2)])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, faces


def capsule(
    radius: float, length: float, segments: int = 10, rings: int = 4
) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """A capsule along +x from its base at the origin to `length`, rounded at both ends."""
    lats = [(-math.pi / 2 + math.pi / 2 * i / rings, 0.0) for i in range(rings + 1)]
    lats += [(math.pi / 2 * i / rings, length) for i in range(rings + 1)]
    verts = []
    for lat, x0 in lats:
        for j in range(segments):
            a = 2 * math.pi * j / segments
            r = radius * math.cos(lat)
            verts.append((x0 + radius * math.sin(lat), r * math.cos(a), r * math.sin(a)))
    faces = []
    for i in range(len(lats) - 1):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            faces.append((a, b, b + segments, a + segments))
    return np.array(verts), faces


# Hand at scale 1, metres: palm centred at the origin, fingers along +x,
# the back of the hand towards +z.
PALM = (0.09, 0.085, 0.028)
FINGERS = [  # (y offset, length, radius), index to little finger
    (-0.030, 0.075, 0.0090),
    (-0.010, 0.085, 0.0092),
    (0.010, 0.080, 0.0088),
    (0.030, 0.065, 0.0080),
]
THUMB = ((0.005, -0.045, -0.004), 0.060, 0.0105, math.radians(-55))


def hand_mesh(spec: HandSpec) -> tuple[np.ndarray, list[tuple[int, ...]]]:
    """Palm box, four finger capsules and a thumb, curled per `spec`, in world coordinates."""
    parts: list[tuple[np.ndarray, list[tuple[int, ...]]]] = [box(*PALM)]
    for (y, length, r), curl in zip(FINGERS, spec.finger_curl):
        v, f = capsule(r, length)
        m = translation([PALM[0] / 2 - r, y, 0.0]) @ rotation([0, 1, 0], curl)
        parts.append((transform(m, v), f))
    (tx, ty, tz), length, r, spread = THUMB
    v, f = capsule(r, length)
    m = translation([tx, ty, tz]) @ rotation([0, 0, 1], spread) @ rotation([0, 1, 0], spec.finger_curl[4] * 0.6)
    parts.append((transform(m, v), f))
    world = spec.world_from_hand @ np.diag([spec.scale, spec.scale, spec.scale, 1.0])
    verts, faces, base = [], [], 0
    for v, f in parts:
        verts.append(transform(world, v))
        faces.extend(tuple(i + base for i in face) for face in f)
        base += len(v)
    return np.concatenate(verts), faces
