"""Cheaper pixels at the same labels (issue 24): the denoised defaults against the settings before them.

The three 64x64 jobs of test_render.py (a box on a box: one plain, one with a
spare part and hands, one that must be dropped) are rendered through the CLI
four times: with the settings before issue 24 (16 samples, no denoiser, no
adaptive sampling), with today's defaults, with the defaults but no denoiser,
and as a reference at 256 samples without denoising. Labels come from the object-index pass, which Cycles
writes from each pixel's first sample and the denoiser never sees, so the
labels, masks and visible-pixel counts must be identical byte for byte; the
colour images may differ only by render noise, both must be close to the
reference, and the denoiser must bring the defaults closer to it than the
same samples without it. The resume records and the report carry the new settings.
Without Blender only the resume and command-line parts run. ASMC_QUALITY_PRINT=1 prints the image measures.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import struct
import sys
import tempfile
import unittest
import zlib
from pathlib import Path
from unittest import mock

import numpy as np
from test_render import BUILD_ID, have_blender, run_renderer, stand_in_render, write_build, write_many

from asmc_render import pipeline
from asmc_render.__main__ import parse_args
from asmc_render.jobs import count_images, iter_jobs

OLD = ("--samples", "16", "--no-denoise", "--adaptive-threshold", "0")  # the settings before issue 24
REFERENCE = ("--samples", "256", "--no-denoise", "--adaptive-threshold", "0")

# What "differ only by noise" allows, in 8-bit sRGB levels of the composited 64x64 PNGs. Measured with bpy 4.2.0
# on x86-64 (ASMC_QUALITY_PRINT=1 prints them), old / defaults / defaults without the denoiser, against 256 samples:
#   S1-0000 (plain):            channel mean shift 0.06, MAD 0.78, PSNR 46.2 / 38.8 / 36.7 dB
#   S0-0001 (spare and hands):  channel mean shift 0.12, MAD 2.36, PSNR 39.0 / 33.5 / 30.7 dB
# and the old image moved by one pixel: MAD 3.1 and 6.0, PSNR 27.5 and 23.4 dB. The bounds sit between the two:
# noise passes them with room, a part drawn one pixel off, or a colour or brightness change, does not.
# (those figures are for 4 denoised samples; the 2 of today's defaults pass the same bounds). At 64x64 (a part
# is a few hundred pixels, mostly edges) denoised samples are noisier than 16 plain ones; at the 512x512 of a
# real dataset they are about as close to the reference (render/README.md, "Quality and cost").
MEAN_LEVELS = 1.0  # per channel
MAD_LEVELS = 3.0  # mean absolute difference, old vs defaults
MIN_PSNR = 30.0  # each against the reference
DENOISE_GAIN_DB = 1.0  # the denoiser's gain over the same samples without it


def defaults() -> tuple[str, ...]:
    """Today's defaults, spelled out (run_renderer passes its own --samples)."""
    a = parse_args(["--jobs", "j", "--out", "o"])
    denoise = "--denoise" if a.denoise else "--no-denoise"
    return ("--samples", str(a.samples), denoise, "--adaptive-threshold", str(a.adaptive_threshold))


def read_png(path: Path) -> np.ndarray:
    """The PNGs imageio.write_png writes (8-bit RGB or grey, one IDAT, filter 0 on every row)."""
    data = path.read_bytes()
    at, idat = 8, b""
    while at < len(data):
        (n,) = struct.unpack(">I", data[at : at + 4])
        tag, body = data[at + 4 : at + 8], data[at + 8 : at + 8 + n]
        if tag == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
        elif tag == b"IDAT":
            idat += body
        at += 12 + n
    channels = {2: 3, 0: 1}[colour]
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * channels * depth // 8)
    assert not rows[:, 0].any(), "a row filter other than 0"
    return rows[:, 1:].reshape(h, w, -1)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(((a.astype(float) - b.astype(float)) ** 2).mean())
    return 10 * np.log10(255.0**2 / max(mse, 1e-12))


class ResumeTests(unittest.TestCase):
    """The denoiser, adaptive threshold and device are settings: a rerun that changes one renders again."""

    def run_stand_in(self, build: Path, out: Path, calls: list, **settings) -> dict:
        path = build / "render" / "jobs.jsonl"
        fake_bpy = mock.Mock()
        fake_bpy.app.version_string = "stand-in"
        opts = pipeline.Options(out=out, samples=4, **settings)
        with (
            mock.patch.object(pipeline, "render_job", stand_in_render(calls)),
            mock.patch.object(pipeline, "import_bpy", return_value=fake_bpy),
            contextlib.redirect_stderr(io.StringIO()),
        ):
            pipeline.run(iter_jobs(path, build), count_images(path), opts, {}, out / "report.json", BUILD_ID)
        return json.loads((out / "report.json").read_text())

    def test_changed_quality_settings_render_again(self):
        with tempfile.TemporaryDirectory() as d:
            build, out = Path(d) / "build", Path(d) / "out"
            every = [image[0] for image in write_many(build, 2, 3)]
            first: list = []
            report = self.run_stand_in(build, out, first)
            self.assertEqual(first, every)
            defaults = pipeline.Options(out=out)
            self.assertEqual(
                (report["denoise"], report["adaptive_threshold"], report["device"]),
                (defaults.denoise, defaults.adaptive_threshold, defaults.device),
            )
            again: list = []
            self.run_stand_in(build, out, again)
            self.assertEqual(again, [], "same settings: every job is done")
            for changed in (
                {"denoise": not defaults.denoise},
                {"adaptive_threshold": 0.0 if defaults.adaptive_threshold else 0.01},
                {"device": "cuda"},
            ):
                calls: list = []
                report = self.run_stand_in(build, out, calls, **changed)
                self.assertEqual(calls, every, changed)
                key, value = next(iter(changed.items()))
                self.assertEqual(report[key], value)


class SettingsTests(unittest.TestCase):
    def test_no_denoiser_renders_without_it_and_says_so(self):
        from asmc_render import quality

        opts = pipeline.Options(out=Path("out"))
        err = io.StringIO()
        with mock.patch.object(quality, "denoiser_available", return_value=False), contextlib.redirect_stderr(err):
            got = quality.render_settings(opts, True, 0.0, "cpu")
        self.assertFalse(got.denoise, "the settings (resume records, report) say what was rendered")
        self.assertIn("warning: this Blender has no OpenImageDenoise", err.getvalue())
        with mock.patch.object(quality, "denoiser_available", return_value=True):
            got = quality.render_settings(opts, True, 0.02, "cpu")
        self.assertEqual((got.denoise, got.adaptive_threshold, got.device), (True, 0.02, "cpu"))


class CliTests(unittest.TestCase):
    def test_bad_adaptive_threshold_is_a_usage_error(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d) / "build"
            write_build(build)
            r = run_renderer(build, Path(d) / "out", "--adaptive-threshold", "-0.1")
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn("--adaptive-threshold must be >= 0", r.stderr)
            r = run_renderer(build, Path(d) / "out", "--device", "metal")
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn("invalid choice: 'metal'", r.stderr)

    @unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
    def test_a_missing_gpu_is_an_error_before_any_frame(self):
        """CI renders on the CPU; asking for a GPU that Blender does not find fails with what to do."""
        import bpy

        from asmc_render.blender import use_device

        for device in ("cuda", "optix"):
            with self.subTest(device):
                try:
                    use_device(bpy, device)
                except RuntimeError:
                    pass
                else:
                    self.skipTest(f"this machine has a {device} device")
                with tempfile.TemporaryDirectory() as d:
                    build, out = Path(d) / "build", Path(d) / "out"
                    write_build(build)
                    r = run_renderer(build, out, "--device", device)
                    self.assertEqual(r.returncode, 1, r.stderr)
                    self.assertIn(f"asmc-render: error: --device {device}: ", r.stderr)
                    self.assertIn("use --device cpu", r.stderr)
                    self.assertFalse((out / "done").exists(), "no frame is rendered")


@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class SameLabelsTests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        root = Path(cls.tmp.name)
        build = root / "build"
        write_build(build)
        cls.outs, cls.reports = {}, {}
        noisy = tuple("--no-denoise" if x == "--denoise" else x for x in defaults())
        for name, args in (("old", OLD), ("new", defaults()), ("noisy", noisy), ("reference", REFERENCE)):
            out = cls.outs[name] = root / name
            r = run_renderer(build, out, "--masks", *args)
            if r.returncode != 0:
                raise AssertionError(f"renderer ({name}: {' '.join(args)}) failed ({r.returncode}):\n{r.stderr}")
            cls.reports[name] = json.loads((out / "render_report.json").read_text())

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def entries(self, name: str) -> dict:
        return {e["job"]: e for e in self.reports[name]["rendered"]}

    def test_the_report_names_the_settings(self):
        old, new = self.reports["old"], self.reports["new"]
        self.assertEqual(
            (old["samples"], old["denoise"], old["adaptive_threshold"], old["device"]), (16, False, 0.0, "cpu")
        )
        a = parse_args(["--jobs", "j", "--out", "o"])
        self.assertEqual(
            (new["samples"], new["denoise"], new["adaptive_threshold"]), (a.samples, a.denoise, a.adaptive_threshold)
        )
        self.assertIn("Cycles CPU", new["renderer"])

    def test_labels_masks_and_visible_pixels_are_identical(self):
        """The same frames are kept and dropped, with the same label files, masks, boxes and pixel counts."""
        old = self.entries("old")
        self.assertEqual(sorted(old), ["S0-0001", "S1-0000"])
        for name in ("new", "noisy", "reference"):
            other = self.entries(name)
            self.assertEqual(sorted(other), sorted(old), name)
            self.assertEqual(
                [(e["job"], e["reason"]) for e in self.reports[name]["dropped"]],
                [(e["job"], e["reason"]) for e in self.reports["old"]["dropped"]],
            )
            for job, e in old.items():
                for key in ("visible_px", "pass_index", "box_px", "yolo", "camera", "poses"):
                    self.assertEqual(other[job][key], e[key], f"{name} {job}: {key}")
                for key in ("label", "mask"):
                    a, b = self.outs["old"] / e[key], self.outs[name] / other[job][key]
                    self.assertEqual(a.read_bytes(), b.read_bytes(), f"{name}: {e[key]} differs")

    def test_images_differ_only_by_noise(self):
        """Old and new images agree up to render noise, and the denoiser removes noise rather than adding it.

        In 8-bit levels of the composited PNGs: no channel's mean moves by MEAN_LEVELS or more (no shift of
        brightness or colour); the mean absolute difference is under MAD_LEVELS; both are within MIN_PSNR of
        the reference; and the defaults are closer to it than the same samples without the denoiser. As a
        check that these bounds see a real change, the old image moved by one pixel fails them.
        """
        old, new, noisy = self.entries("old"), self.entries("new"), self.entries("noisy")
        for job, e in old.items():
            a = read_png(self.outs["old"] / e["image"]).astype(float)
            b = read_png(self.outs["new"] / new[job]["image"]).astype(float)
            n = read_png(self.outs["noisy"] / noisy[job]["image"]).astype(float)
            ref = read_png(self.outs["reference"] / e["image"]).astype(float)
            moved = np.roll(a, 1, axis=1)
            if os.environ.get("ASMC_QUALITY_PRINT"):
                print(
                    f"{job}: mean shift {np.abs(a.mean(axis=(0, 1)) - b.mean(axis=(0, 1))).max():.2f}, "
                    f"MAD old/new {np.abs(a - b).mean():.2f}, PSNR to the reference: old {psnr(a, ref):.1f}, "
                    f"new {psnr(b, ref):.1f}, new without denoiser {psnr(n, ref):.1f}, "
                    f"old moved by a pixel {psnr(moved, ref):.1f} dB (MAD {np.abs(moved - a).mean():.2f})",
                    file=sys.stderr,
                )
            with self.subTest(job):
                np.testing.assert_array_less(np.abs(a.mean(axis=(0, 1)) - b.mean(axis=(0, 1))), MEAN_LEVELS)
                self.assertLess(np.abs(a - b).mean(), MAD_LEVELS, "old and new differ by more than noise")
                for name, img in (("old", a), ("new", b)):
                    self.assertGreater(psnr(img, ref), MIN_PSNR, f"{name} vs reference")
                self.assertGreater(psnr(b, ref), psnr(n, ref) + DENOISE_GAIN_DB, "the denoiser does not help")
                self.assertFalse(
                    np.abs(moved - a).mean() < MAD_LEVELS and psnr(moved, ref) > MIN_PSNR,
                    "the bounds do not even see a one-pixel shift",
                )
