"""The render settings that trade samples for denoising (issue 24), checked once before the first frame."""

from __future__ import annotations

import dataclasses
import sys

from .blender import DEVICES, denoiser_available, import_bpy, use_device


def render_settings(opts, denoise: bool, adaptive_threshold: float, device: str):
    """`opts` (a pipeline.Options) with the denoiser, adaptive threshold and device this Blender can do.

    A Blender without OpenImageDenoise renders without it, with a warning, and the settings (and so the
    resume records and the report) say so. A GPU device that is not there is an error (RuntimeError).
    """
    if device not in DEVICES:
        raise RuntimeError(f"unknown device {device!r} (one of {', '.join(DEVICES)})")
    if adaptive_threshold < 0:
        raise RuntimeError("the adaptive threshold must be >= 0 (0: off)")
    if denoise and not denoiser_available():
        print(
            "asmc-render: warning: this Blender has no OpenImageDenoise: rendering without denoising "
            "(use more --samples, or --no-denoise to silence this)",
            file=sys.stderr,
        )
        denoise = False
    if device != "cpu":
        use_device(import_bpy(), device)  # raises if there is no such GPU
    return dataclasses.replace(opts, denoise=denoise, adaptive_threshold=adaptive_threshold, device=device)
