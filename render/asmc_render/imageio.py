"""Pixels: backgrounds, compositing and PNG output, in numpy.

Blender renders the parts on a transparent film in scene-linear light; the
background is laid under them here and the result encoded to sRGB once, so
the PNG bytes depend only on the render and the seed.
"""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np

from .sampling import stream

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".tga", ".exr", ".hdr", ".webp")


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def to_uint8(srgb: np.ndarray) -> np.ndarray:
    return np.floor(np.clip(srgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_png(path: Path, pixels: np.ndarray) -> None:
    """PNG of an HxWx3 uint8 (RGB), HxW uint8 or HxW uint16 (grey) array, rows top to bottom.

    Written to a temporary name and renamed, so a killed render leaves no half file.
    """
    if pixels.ndim == 3 and pixels.shape[2] == 3 and pixels.dtype == np.uint8:
        colour_type, depth = 2, 8
    elif pixels.ndim == 2 and pixels.dtype in (np.uint8, np.uint16):
        colour_type, depth = 0, 8 * pixels.dtype.itemsize
    else:
        raise ValueError(f"write_png: unsupported array {pixels.shape} {pixels.dtype}")
    h, w = pixels.shape[:2]
    rows = pixels.astype(pixels.dtype.newbyteorder(">"), copy=False)  # PNG samples are big-endian
    raw = b"".join(b"\x00" + rows[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, colour_type, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    write_atomic(path, png)


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary name in the same folder, then rename: a reader, or a
    rerun after a kill, sees the old file or the new one, never half of one.
    The temporary name is the process's own, so two renderers writing the same
    file (a retried cluster task) do not write into each other's."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def list_backgrounds(folder: Path | None) -> list[Path]:
    if folder is None or not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def resize_bilinear(img: np.ndarray, out_w: int, out_h: int) -> np.ndarray:
    h, w = img.shape[:2]
    ys = np.clip((np.arange(out_h) + 0.5) * h / out_h - 0.5, 0, h - 1)
    xs = np.clip((np.arange(out_w) + 0.5) * w / out_w - 0.5, 0, w - 1)
    y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
    y1, x1 = np.minimum(y0 + 1, h - 1), np.minimum(x0 + 1, w - 1)
    fy, fx = (ys - y0)[:, None, None], (xs - x0)[None, :, None]
    top = img[y0][:, x0] * (1 - fx) + img[y0][:, x1] * fx
    bot = img[y1][:, x0] * (1 - fx) + img[y1][:, x1] * fx
    return top * (1 - fy) + bot * fy


def crop_to_aspect(img: np.ndarray, out_w: int, out_h: int, seed: int) -> np.ndarray:
    """The largest window of the output's aspect, at a seeded place, with a seeded zoom."""
    rng = stream(seed, "background-crop")
    h, w = img.shape[:2]
    target = out_w / out_h
    cw, ch = (w, w / target) if w / h < target else (h * target, h)
    zoom = rng.uniform(0.6, 1.0)
    cw, ch = max(1, int(cw * zoom)), max(1, int(ch * zoom))
    x0 = int(rng.uniform(0, w - cw)) if w > cw else 0
    y0 = int(rng.uniform(0, h - ch)) if h > ch else 0
    return img[y0 : y0 + ch, x0 : x0 + cw]


def colour_background(seed: int, width: int, height: int) -> tuple[np.ndarray, str]:
    """A solid colour or a two-colour gradient in sRGB, chosen by the seed."""
    rng = stream(seed, "background")
    c0 = np.array([rng.random() for _ in range(3)])
    if rng.random() < 0.4:
        return np.broadcast_to(c0, (height, width, 3)).copy(), "solid"
    c1 = np.array([rng.random() for _ in range(3)])
    angle = rng.uniform(0.0, 2 * np.pi)
    ys, xs = np.mgrid[0:height, 0:width]
    t = (np.cos(angle) * (xs / max(width - 1, 1) - 0.5) + np.sin(angle) * (ys / max(height - 1, 1) - 0.5)) + 0.5
    t = np.clip(t, 0.0, 1.0)[..., None]
    return c0 * (1 - t) + c1 * t, "gradient"


def composite(rgba_linear: np.ndarray, background_srgb: np.ndarray) -> np.ndarray:
    """Premultiplied render over the background; returns 8-bit sRGB."""
    fg, alpha = rgba_linear[..., :3], np.clip(rgba_linear[..., 3:4], 0.0, 1.0)
    out = fg + (1.0 - alpha) * srgb_to_linear(background_srgb)
    return to_uint8(linear_to_srgb(out))
