#!/usr/bin/env python3
"""Writes a deterministic sequence of synthetic camera frames (1280x720 JPEG by
default): a shaded background with a few coloured boxes that drift from frame
to frame, so that consecutive frames differ as a camera's would.

  python benches/runtime_frames.py OUT_DIR [--frames 60] [--width 1280 --height 720] [--png]
"""

import argparse
from pathlib import Path

import cv2
import numpy as np


def frame(i, w, h, rng_seed=3):
    rng = np.random.default_rng(rng_seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.empty((h, w, 3), np.float32)
    img[..., 0] = 60 + 80 * xx / w
    img[..., 1] = 70 + 60 * yy / h
    img[..., 2] = 90 + 40 * np.sin((xx + yy + 7 * i) / 90.0)
    boxes = rng.uniform(0, 1, size=(6, 4))
    colours = rng.integers(0, 256, size=(6, 3))
    for (x, y, bw, bh), c in zip(boxes, colours):
        x0 = int((x * 0.7 + 0.01 * i) % 0.8 * w)
        y0 = int(y * 0.7 * h)
        x1, y1 = x0 + int((0.08 + 0.2 * bw) * w), y0 + int((0.08 + 0.2 * bh) * h)
        img[y0:y1, x0:x1] = c
    # Sensor-like noise, seeded per frame.
    img += np.random.default_rng(1000 + i).normal(0, 4, size=img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--png", action="store_true", help="PNG instead of JPEG (quality 90)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for i in range(args.frames):
        rgb = frame(i, args.width, args.height)
        bgr = rgb[..., ::-1]
        if args.png:
            cv2.imwrite(str(args.out / f"frame_{i:05d}.png"), bgr)
        else:
            cv2.imwrite(str(args.out / f"frame_{i:05d}.jpg"), bgr, [cv2.IMWRITE_JPEG_QUALITY, 90])


if __name__ == "__main__":
    main()
