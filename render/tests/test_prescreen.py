"""The pre-screen (`asmc visibility`): a viewpoint that hides the newest part is re-drawn before Cycles renders it.

The fixture is a peg at the bottom of a square tube: from most of the renderer's viewpoints (15-75 degrees
above the table) the walls hide it, so without the pre-screen most rendered frames are dropped, and with it
every image of the state is kept. Needs the asmc binary ($ASMC, set by tools/test-all.sh) and, for the
rendering tests, the render venv.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
from test_render import box_corners, have_blender, header_line, image_line, pose, scene_line, write_stl

from asmc_render import pipeline, sampling
from asmc_render.jobs import iter_jobs
from asmc_render.labels import judge
from asmc_render.prescreen import Prescreen, PrescreenError, triangles

ASMC = str(Path(os.environ["ASMC"]).resolve()) if os.environ.get("ASMC") else shutil.which("asmc")
NEEDS_ASMC = unittest.skipUnless(ASMC or os.environ.get("CI"), "asmc not found (set ASMC=target/debug/asmc)")

PLATE = (0.16, 0.16, 0.01)
LONG_WALL, SHORT_WALL = (0.07, 0.01, 0.06), (0.01, 0.05, 0.06)
PEG = (0.03, 0.03, 0.03)
IMAGES = 6
MIN_VISIBLE = 30


def write_tube(build: Path) -> None:
    """One state of IMAGES images: a plate, four walls, and the newest part, a peg inside them."""
    (build / "meshes").mkdir(parents=True)
    (build / "render").mkdir()
    for name, size in (("plate", PLATE), ("long", LONG_WALL), ("short", SHORT_WALL), ("peg", PEG)):
        write_stl(build / "meshes" / f"{name}.stl", size)
    top = PLATE[2]
    wall_z = top + LONG_WALL[2] / 2
    objects = [{"instance": "plate", "mesh": "meshes/plate.stl", "pose": pose(tz=top / 2), "role": "assembly"}]
    for i, y in enumerate((-0.03, 0.03)):
        objects.append(
            {"instance": f"long[{i}]", "mesh": "meshes/long.stl", "pose": pose(ty=y, tz=wall_z), "role": "assembly"}
        )
    for i, x in enumerate((-0.03, 0.03)):
        objects.append(
            {"instance": f"short[{i}]", "mesh": "meshes/short.stl", "pose": pose(tx=x, tz=wall_z), "role": "assembly"}
        )
    objects.append({"instance": "peg", "mesh": "meshes/peg.stl", "pose": pose(tz=top + PEG[2] / 2), "role": "newest"})
    randomize = {"object_pose": True, "background": None, "light_color": [[1, 1, 1], [1, 1, 1]], "hands": True}
    scene = json.loads(scene_line("T", 0, objects, randomize, MIN_VISIBLE))["scene"]
    scene["image"] = {"width": 128, "height": 128}
    lines = [header_line(), json.dumps({"scene": scene}, separators=(",", ":"))]
    lines += [image_line(f"T-{n:04}", "T", "train", 100 + n) for n in range(IMAGES)]
    (build / "render" / "jobs.jsonl").write_text("\n".join(lines) + "\n")


def box_vertices(job) -> dict[str, np.ndarray]:
    size = {"plate": PLATE, "peg": PEG}
    return {
        o.instance: np.array(box_corners(*size.get(o.instance, LONG_WALL if "long" in o.instance else SHORT_WALL)))
        for o in job.scene.objects
    }


class PureTests(unittest.TestCase):
    def test_draw_seeds_start_at_the_jobs_own_and_are_fixed(self):
        self.assertEqual(sampling.draw_seed(7, 0), 7)
        seq = [sampling.draw_seed(7, d) for d in range(1, 20)]
        self.assertEqual(seq, [sampling.draw_seed(7, d) for d in range(1, 20)])
        self.assertEqual(len(set(seq)), len(seq))
        self.assertNotEqual(seq, [sampling.draw_seed(8, d) for d in range(1, 20)])

    def test_quads_become_triangle_fans(self):
        self.assertEqual(triangles([(0, 1, 2, 3), (4, 5, 6)]), [[0, 1, 2], [0, 2, 3], [4, 5, 6]])


@NEEDS_ASMC
class PrescreenTests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.build = Path(cls.tmp.name) / "build"
        write_tube(cls.build)
        cls.jobs = list(iter_jobs(cls.build / "render" / "jobs.jsonl", cls.build))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_the_peg_is_hidden_from_most_viewpoints(self):
        """The fixture is what it claims: of 60 draws, the rasteriser sees the peg well in a minority."""
        job = self.jobs[0]
        verts = box_vertices(job)
        with Prescreen(Path(ASMC)) as screen:
            shown = []
            for d in range(60):
                plan = pipeline.plan_frame(job, sampling.draw_seed(job.seed, d), verts)
                counts = pipeline.screen_counts(screen, job, plan)
                self.assertGreater(counts["plate"] + counts["long[0]"] + counts["long[1]"], 0, "the tube is in view")
                shown.append(judge(counts, ["peg"], [o.instance for o in job.scene.objects], MIN_VISIBLE).keep)
        self.assertGreater(sum(shown), 0)
        self.assertLess(sum(shown), 30, f"peg shown in {sum(shown)} of 60 draws")

    def test_a_bad_request_is_an_error_naming_the_object(self):
        with Prescreen(Path(ASMC)) as screen:
            with self.assertRaisesRegex(PrescreenError, "object 3: .*missing.stl"):
                screen.count(8, 8, np.eye(3), np.eye(4), [{"id": 3, "mesh": "/no/such/missing.stl"}])
            # The process goes on after an error.
            counts = screen.count(8, 8, [[8, 0, 4], [0, 8, 4], [0, 0, 1]], np.eye(4), [])
            self.assertEqual(counts, {})

    def test_a_missing_binary_is_a_clear_error(self):
        with self.assertRaisesRegex(PrescreenError, "cannot start"):
            Prescreen(Path(self.tmp.name) / "no-asmc-here")


@NEEDS_ASMC
@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class RenderWithPrescreenTests(unittest.TestCase):
    def render(self, out: Path, *extra: str) -> dict:
        jobs = self.build / "render" / "jobs.jsonl"
        cmd = [sys.executable, "-m", "asmc_render", "--jobs", str(jobs), "--out", str(out), "--samples", "2"]
        r = subprocess.run([*cmd, "--no-shadows", *extra], capture_output=True, text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stderr)
        return json.loads((out / "render_report.json").read_text())

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.build = Path(cls.tmp.name) / "build"
        write_tube(cls.build)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_a_mostly_hidden_part_still_gets_its_sample_count(self):
        report = self.render(Path(self.tmp.name) / "screened", "--asmc", ASMC)
        self.assertEqual(len(report["rendered"]), IMAGES, report["short_states"])
        self.assertEqual(report["short_states"], {})
        self.assertGreater(report["draws_screened_out"], 0)
        for e in report["rendered"]:
            self.assertGreaterEqual(e["visible_px"]["peg"], MIN_VISIBLE, e["job"])
            self.assertGreaterEqual(e["prescreen_px"]["peg"], MIN_VISIBLE, e["job"])
        # Cycles and the rasteriser disagree at the edges only: few renders are thrown away.
        self.assertLessEqual(report["renders_dropped"], 1, report["renders_dropped"])

        # Without the pre-screen and with one render per image, the same images are mostly dropped, and the
        # report says by how much the state fell short and why.
        plain = self.render(Path(self.tmp.name) / "plain", "--no-prescreen", "--max-renders", "1")
        short = plain["short_states"]["T"]
        self.assertGreater(short["short"], IMAGES // 2, short)
        self.assertEqual(short["wanted"], IMAGES)
        self.assertEqual(set(short["reasons"]), {"newest_occluded"})


if __name__ == "__main__":
    unittest.main()
