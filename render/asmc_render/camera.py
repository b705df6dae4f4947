"""Pinhole camera maths: K at the output size, Blender intrinsics, look-at poses.

Conventions: K follows OpenCV (x right, y down, pixel edges at integers, so
the centre of a 1280x720 image is (640, 360)). Camera poses are stored as
`world_from_cam` 4x4 matrices in the OpenCV camera frame (z forward, y down);
Blender's camera looks down its -z with +y up, which `blender_matrix` converts to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SENSOR_WIDTH_MM = 36.0


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def K(self) -> list[list[float]]:
        return [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]

    def half_fov(self) -> float:
        """Smallest angle from the optical axis to an image edge: what fits for sure."""
        return min(
            math.atan(self.cx / self.fx),
            math.atan((self.width - self.cx) / self.fx),
            math.atan(self.cy / self.fy),
            math.atan((self.height - self.cy) / self.fy),
        )


def scale_intrinsics(K, cam_w: int, cam_h: int, out_w: int, out_h: int) -> Intrinsics:
    """K of the native camera, re-expressed for an output of another size.

    One scale for both axes keeps pixels square, and the smaller of the two
    ratios makes the whole native view fit: 1280x720 → 512x512 keeps the
    native horizontal field and the pixel scale of a 1280x720 frame
    letterboxed to 512x512, which is what the detector sees at run time.
    The principal point keeps its offset from the image centre, scaled.
    """
    s = min(out_w / cam_w, out_h / cam_h)
    fx, fy, cx, cy = K[0][0], K[1][1], K[0][2], K[1][2]
    return Intrinsics(
        fx=fx * s,
        fy=fy * s,
        cx=out_w / 2 + (cx - cam_w / 2) * s,
        cy=out_h / 2 + (cy - cam_h / 2) * s,
        width=out_w,
        height=out_h,
    )


@dataclass(frozen=True)
class BlenderIntrinsics:
    sensor_fit: str
    sensor_width: float
    lens: float
    shift_x: float
    shift_y: float
    pixel_aspect_x: float
    pixel_aspect_y: float


def blender_intrinsics(k: Intrinsics) -> BlenderIntrinsics:
    """Blender camera data that reproduces K exactly.

    With a horizontal sensor fit Blender maps the sensor width to the image
    width, so lens = fx * sensor / width; the vertical focal length is fx
    divided by pixel_aspect_y / pixel_aspect_x, and shifts are in units of the
    image width (vertical ones also stretched by that aspect).
    """
    ycor = k.fx / k.fy  # = pixel_aspect_y / pixel_aspect_x
    if ycor >= 1.0:
        pax, pay = 1.0, ycor
    else:
        pax, pay = 1.0 / ycor, 1.0
    return BlenderIntrinsics(
        sensor_fit="HORIZONTAL",
        sensor_width=SENSOR_WIDTH_MM,
        lens=k.fx * SENSOR_WIDTH_MM / k.width,
        shift_x=(k.width / 2 - k.cx) / k.width,
        shift_y=(k.cy - k.height / 2) * ycor / k.width,
        pixel_aspect_x=pax,
        pixel_aspect_y=pay,
    )


def look_at(eye, target, up, roll: float = 0.0) -> np.ndarray:
    """world_from_cam (OpenCV frame) for a camera at `eye` looking at `target`.

    `roll` turns the camera about its optical axis (radians). Raises when the
    view direction is parallel to `up`, where "upright" means nothing.
    """
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    up = np.asarray(up, float)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:
        raise ValueError("camera looks along the up axis")
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    c, s = math.cos(roll), math.sin(roll)
    r, u = c * r + s * u, -s * r + c * u
    m = np.eye(4)
    m[:3, 0] = r  # x right
    m[:3, 1] = -u  # y down
    m[:3, 2] = f  # z forward
    m[:3, 3] = eye
    return m


# OpenCV camera axes (x right, y down, z forward) → Blender's (x right, y up, z back).
CV_TO_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])


def blender_matrix(world_from_cam_cv: np.ndarray) -> np.ndarray:
    return world_from_cam_cv @ CV_TO_BLENDER


def project(k: Intrinsics, world_from_cam_cv, points) -> np.ndarray:
    """Pixel coordinates (u, v) of world points; rows with z <= 0 give nan."""
    pts = np.atleast_2d(np.asarray(points, float))
    cam_from_world = np.linalg.inv(np.asarray(world_from_cam_cv, float))
    pc = pts @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(z > 0, k.fx * pc[:, 0] / z + k.cx, np.nan)
        v = np.where(z > 0, k.fy * pc[:, 1] / z + k.cy, np.nan)
    return np.stack([u, v], axis=1)
