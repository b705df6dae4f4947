"""Seeded scene randomisation: everything random about a frame is decided here.

Each aspect (viewpoint, assembly pose, spares, hands, lights, background)
draws from its own stream derived from the job's seed and the aspect's name,
so adding, say, a hand does not move the camera of the same job. Python's
`random.Random` seeded with a string is stable across Python versions.
"""

from __future__ import annotations

import hashlib
import math
import random
from dataclasses import dataclass

import numpy as np

# Camera elevation above the table, degrees: a person looks down at the work.
ELEVATION_DEG = (15.0, 75.0)
# Fraction of the half field of view the assembly's bounding sphere fills.
FILL_FIXED = 0.6
FILL_RANGE = (0.4, 0.85)
TILT_MAX_DEG = 8.0
ROLL_MAX_DEG = 6.0


def stream(seed: int, aspect: str) -> random.Random:
    return random.Random(f"asmc-render:{seed}:{aspect}")


def draw_seed(seed: int, draw: int) -> int:
    """The seed of an image's `draw`-th try: its own seed first, then a fixed sequence derived from it.

    A draw whose newest part does not show is replaced by the next one, with everything random about the
    frame drawn anew; the same job always tries the same sequence.
    """
    if draw == 0:
        return seed
    return derived_seed(seed, f"draw:{draw}")


def derived_seed(seed: int, what: str) -> int:
    """A seed of its own for `what` of `seed`: the first 8 bytes (little-endian) of SHA-256(asmc-render:SEED:WHAT)."""
    digest = hashlib.sha256(f"asmc-render:{seed}:{what}".encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little")


@dataclass(frozen=True)
class Sphere:
    center: np.ndarray
    radius: float


def bounding_sphere(points: np.ndarray) -> Sphere:
    """Centre of the axis-aligned box and the farthest point from it (cheap, tight enough)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    c = (lo + hi) / 2
    r = float(np.sqrt(((points - c) ** 2).sum(axis=1)).max())
    return Sphere(c, max(r, 1e-4))


def transform(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:3, :3].T + m[:3, 3]


def rotation(axis, angle: float) -> np.ndarray:
    """4x4 rotation about a unit axis through the origin (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    x, y, z = a
    c, s, t = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    m = np.eye(4)
    m[:3, :3] = [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
    return m


def translation(v) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = v
    return m


def up_alignment(up) -> np.ndarray:
    """Rotation taking the job's `up` to +z, the vertical of the render scene."""
    u = np.asarray(up, float)
    u = u / np.linalg.norm(u)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    if np.linalg.norm(axis) < 1e-12:
        return np.eye(4) if u[2] > 0 else rotation([1.0, 0.0, 0.0], math.pi)
    return rotation(axis, math.acos(float(np.clip(u @ z, -1.0, 1.0))))


def assembly_motion(seed: int, center: np.ndarray, enabled: bool) -> np.ndarray:
    """Random turn of the whole assembly about the vertical through its centre, plus a small tilt."""
    if not enabled:
        return np.eye(4)
    rng = stream(seed, "object_pose")
    yaw = rng.uniform(0.0, 2 * math.pi)
    tilt = math.radians(rng.uniform(0.0, TILT_MAX_DEG))
    tilt_dir = rng.uniform(0.0, 2 * math.pi)
    tilt_axis = [math.cos(tilt_dir), math.sin(tilt_dir), 0.0]
    r = rotation(tilt_axis, tilt) @ rotation([0.0, 0.0, 1.0], yaw)
    return translation(center) @ r @ translation(-center)


@dataclass(frozen=True)
class Viewpoint:
    eye: np.ndarray
    target: np.ndarray
    roll: float
    azimuth_deg: float
    elevation_deg: float
    distance: float


def viewpoint(seed: int, sphere: Sphere, half_fov: float, jitter: bool) -> Viewpoint:
    """A point on the upper hemisphere around the assembly, far enough to frame it.

    The bounding sphere subtends `fill` of the half field of view, so the
    assembly is whole in the image whatever the direction.
    """
    rng = stream(seed, "viewpoint")
    az = rng.uniform(0.0, 360.0)
    el = rng.uniform(*ELEVATION_DEG)
    fill = rng.uniform(*FILL_RANGE) if jitter else FILL_FIXED
    roll = math.radians(rng.uniform(-ROLL_MAX_DEG, ROLL_MAX_DEG)) if jitter else 0.0
    return view_from(sphere, half_fov, CameraPose(az, el, fill, roll))


@dataclass(frozen=True)
class CameraPose:
    """Where a camera is around the assembly, before the assembly's size says how far that is."""

    azimuth_deg: float
    elevation_deg: float
    fill: float  # of the half field of view, by the assembly's bounding sphere
    roll: float  # radians, about the optical axis


def view_from(sphere: Sphere, half_fov: float, pose: CameraPose) -> Viewpoint:
    """The viewpoint of `pose`: on the sphere's centre's upper hemisphere, far enough that it fills `pose.fill`."""
    d = sphere.radius / math.sin(pose.fill * half_fov)
    a, e = math.radians(pose.azimuth_deg), math.radians(pose.elevation_deg)
    direction = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    return Viewpoint(
        sphere.center + d * direction, sphere.center.copy(), pose.roll, pose.azimuth_deg, pose.elevation_deg, d
    )


# A sequence's camera (camera_path): a person's head drifting round the work and bobbing slowly. Periods of its
# sinusoids in seconds, and the largest swings and drift: at 30 fps a frame moves the camera by at most a degree
# or so, and never jumps.
PATH_PERIOD_S = (4.0, 14.0)
PATH_DRIFT_DEG_S = (2.0, 8.0)  # azimuth drift, either way
PATH_AZ_SWING_DEG = 20.0
PATH_EL_SWING_DEG = 15.0
PATH_FILL_SWING = 0.12


# How fast a sequence's camera turns to the state's parts when they change (sampling.follow): a time constant.
FOLLOW_S = 0.6


def follow(spheres: list[Sphere], fps: float, tau_s: float = FOLLOW_S) -> list[Sphere]:
    """What a sequence's camera looks at in each frame: the sphere of the frame's state, followed with a lag.

    A first-order lag (time constant `tau_s`) from the first frame's sphere: when a state adds or moves parts,
    the camera's aim and distance move over to the new sphere in a fraction of a second instead of jumping.
    """
    if not spheres:
        return []
    a = 1.0 - math.exp(-1.0 / (fps * tau_s))
    centre, radius = spheres[0].center.astype(float), spheres[0].radius
    out = []
    for s in spheres:
        centre = centre + a * (s.center - centre)
        radius = radius + a * (s.radius - radius)
        out.append(Sphere(centre, radius))
    return out


def camera_path(seed: int, frames: int, fps: float, jitter: bool) -> list[CameraPose]:
    """The camera of each of a sequence's `frames`: a deterministic, smooth path from `seed`.

    Azimuth drifts at a constant rate plus a low-frequency sinusoid; elevation, fill and roll are each a sum of
    two low-frequency sinusoids about a centre drawn from `seed`, with swings that keep them inside
    ELEVATION_DEG, FILL_RANGE and +-ROLL_MAX_DEG (without `jitter`, as `viewpoint`: fill FILL_FIXED, no roll).
    Everything is a smooth function of time, so no frame jumps from the one before.
    """
    rng = stream(seed, "camera-path")

    def wave(lo: float, hi: float, swing: float):
        """A centre in [lo, hi] and two sinusoids whose amplitudes sum to at most the room left on either side."""
        centre = rng.uniform(lo, hi)
        room = min(centre - lo, hi - centre, swing)
        a1 = room * rng.uniform(0.3, 0.7)
        a2 = room - a1
        terms = [(a, 2 * math.pi / rng.uniform(*PATH_PERIOD_S), rng.uniform(0.0, 2 * math.pi)) for a in (a1, a2)]
        return lambda t: centre + sum(a * math.sin(w * t + p) for a, w, p in terms)

    az0 = rng.uniform(0.0, 360.0)
    drift = rng.uniform(*PATH_DRIFT_DEG_S) * rng.choice((-1.0, 1.0))
    az_wave = wave(-PATH_AZ_SWING_DEG, PATH_AZ_SWING_DEG, PATH_AZ_SWING_DEG)
    el_wave = wave(*ELEVATION_DEG, PATH_EL_SWING_DEG)
    fill_wave = wave(*FILL_RANGE, PATH_FILL_SWING)
    roll_wave = wave(-ROLL_MAX_DEG, ROLL_MAX_DEG, ROLL_MAX_DEG)
    out = []
    for f in range(frames):
        t = f / fps
        out.append(
            CameraPose(
                azimuth_deg=(az0 + drift * t + az_wave(t)) % 360.0,
                elevation_deg=el_wave(t),
                fill=fill_wave(t) if jitter else FILL_FIXED,
                roll=math.radians(roll_wave(t)) if jitter else 0.0,
            )
        )
    return out


def place_spares(
    seed: int, assembly: Sphere, ground_z: float, spares: list[tuple[np.ndarray, np.ndarray]]
) -> list[np.ndarray]:
    """World poses for the spare parts, lying on the table around the assembly.

    `spares` holds (pose from the job, mesh vertices) per part. Each keeps its
    job orientation turned about the vertical, rests on the table plane at
    `ground_z`, and sits on a ring outside the assembly; a few tries keep the
    spares from overlapping one another.
    """
    rng = stream(seed, "spares")
    placed: list[tuple[np.ndarray, float]] = []
    poses = []
    for pose, verts in spares:
        yaw = rotation([0.0, 0.0, 1.0], rng.uniform(0.0, 2 * math.pi))
        turn = np.eye(4)
        turn[:3, :3] = pose[:3, :3]
        rot = yaw @ turn
        local = transform(rot, verts)
        s = bounding_sphere(local)
        lo = local.min(axis=0)
        best = None
        for _ in range(12):
            theta = rng.uniform(0.0, 2 * math.pi)
            rho = assembly.radius + s.radius * rng.uniform(1.05, 2.0) + assembly.radius * rng.uniform(0.0, 0.5)
            xy = assembly.center[:2] + rho * np.array([math.cos(theta), math.sin(theta)])
            gap = min((np.linalg.norm(xy - c) - (s.radius + r) for c, r in placed), default=math.inf)
            if best is None or gap > best[0]:
                best = (gap, xy)
            if gap > 0:
                break
        xy = best[1]
        offset = np.array([xy[0] - s.center[0], xy[1] - s.center[1], ground_z - lo[2]])
        poses.append(translation(offset) @ rot)
        placed.append((xy, s.radius))
    return poses


# Colours of hands in linear RGB: skin tones from light to dark, and work gloves.
HAND_COLOURS = [
    (0.80, 0.55, 0.45),
    (0.68, 0.43, 0.33),
    (0.50, 0.30, 0.20),
    (0.30, 0.17, 0.11),
    (0.16, 0.09, 0.06),
    (0.05, 0.10, 0.35),
    (0.03, 0.03, 0.03),
    (0.45, 0.45, 0.42),
]


@dataclass(frozen=True)
class HandSpec:
    world_from_hand: np.ndarray
    scale: float
    colour: tuple[float, float, float]
    finger_curl: tuple[float, ...]  # radians per finger, index to little, then thumb


def hands(seed: int, assembly: Sphere, ground_z: float, enabled: bool) -> list[HandSpec]:
    """Zero to two hands reaching towards the assembly from outside it.

    A hand's local frame has the fingers along +x; it is put on a ring just
    outside the assembly, pointing at its centre, so fingertips overlap the
    edge of the assembly at most, as a hand about to grab a part does.
    """
    if not enabled:
        return []
    rng = stream(seed, "hands")
    n = rng.choices([0, 1, 2], weights=[0.25, 0.5, 0.25])[0]
    out = []
    for _ in range(n):
        scale = rng.uniform(0.85, 1.15)
        theta = rng.uniform(0.0, 2 * math.pi)
        rho = assembly.radius + scale * 0.10 * rng.uniform(0.6, 1.4)
        lift = rng.uniform(0.2, 1.0) * assembly.radius
        pos = np.array(
            [
                assembly.center[0] + rho * math.cos(theta),
                assembly.center[1] + rho * math.sin(theta),
                max(ground_z + 0.02 * scale, assembly.center[2] + lift - 0.5 * assembly.radius),
            ]
        )
        toward = math.atan2(assembly.center[1] - pos[1], assembly.center[0] - pos[0])
        pitch = math.radians(rng.uniform(-10.0, 40.0))  # fingers tipped down towards the part
        roll = math.radians(rng.uniform(-60.0, 60.0))
        m = translation(pos) @ rotation([0, 0, 1], toward) @ rotation([0, 1, 0], pitch) @ rotation([1, 0, 0], roll)
        colour = rng.choice(HAND_COLOURS)
        curl = tuple(math.radians(rng.uniform(0.0, 70.0)) for _ in range(5))
        out.append(HandSpec(m, scale, colour, curl))
    return out


@dataclass(frozen=True)
class Light:
    direction: np.ndarray  # towards the light, unit
    colour: tuple[float, float, float]
    strength: float
    angle_deg: float  # apparent size: soft or hard shadows


@dataclass(frozen=True)
class Lighting:
    key: Light
    fill: Light
    ambient: tuple[float, float, float]


def _direction(az: float, el: float) -> np.ndarray:
    a, e = math.radians(az), math.radians(el)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def lighting(seed: int, light_range) -> Lighting:
    """A key and a fill sun and an ambient world, tinted within the job's colour range."""
    rng = stream(seed, "lights")
    lo, hi = light_range

    def tint() -> tuple[float, float, float]:
        return tuple(rng.uniform(a, b) for a, b in zip(lo, hi))

    az = rng.uniform(0.0, 360.0)
    key = Light(_direction(az, rng.uniform(30.0, 80.0)), tint(), rng.uniform(2.5, 4.5), rng.uniform(2.0, 15.0))
    fill = Light(
        _direction(az + 180.0 + rng.uniform(-40, 40), rng.uniform(20.0, 60.0)), tint(), rng.uniform(0.4, 1.2), 30.0
    )
    amb = rng.uniform(0.15, 0.4)
    return Lighting(key, fill, tuple(amb * c for c in tint()))


def roughness(drawn: float, given: float | None) -> float:
    """A part's roughness in one draw: `drawn` (0.3 to 0.8) when the part gives none, else the given one
    moved by at most 0.05, so that the detector still sees some variation of gloss around the author's."""
    if given is None:
        return drawn
    return min(1.0, max(0.0, given + (drawn - 0.55) * 0.2))


def part_colour(look_key: str) -> tuple[float, float, float]:
    """A fixed colour per part type (linear RGB): the same part looks the same in every frame."""
    h = hashlib.sha256(look_key.encode("utf-8")).digest()
    hue, sat, val = h[0] / 255.0, 0.35 + 0.5 * h[1] / 255.0, 0.35 + 0.55 * h[2] / 255.0
    i = int(hue * 6) % 6
    f = hue * 6 - int(hue * 6)
    p, q, t = val * (1 - sat), val * (1 - f * sat), val * (1 - (1 - f) * sat)
    rgb = [(val, t, p), (q, val, p), (p, val, t), (p, q, val), (t, p, val), (val, p, q)][i]
    return tuple(c**2.2 for c in rgb)  # sRGB-ish picked colour → linear
