"""End-to-end test of the Blender renderer on a hand-written jobs file (docs/formats.md#render-jobs, asmc-render-job/2).

Runs the real CLI (`python -m asmc_render`) twice on three 64x64 jobs of a
box on a box: one kept plain, one kept with a spare part and hands, one
whose `min_visible_px` cannot be met; then once more into the first
dataset, which finds every job done. The reader's streaming, sharding and
resuming after a kill are tested without Blender, with a stand-in render. Needs the render venv (render/setup.sh):
the tests import the installed package, and check it is this checkout's.
"""

from __future__ import annotations

import contextlib
import inspect
import io
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path
from unittest import mock

import numpy as np

from asmc_render import pipeline
from asmc_render import report as report_module
from asmc_render.camera import Intrinsics, blender_intrinsics, look_at, project, scale_intrinsics
from asmc_render.imageio import write_atomic
from asmc_render.jobs import JobError, count_images, iter_jobs, keep_classes, parse_scene, read_header, resized
from asmc_render.labels import Box, judge, union_box, yolo_line
from asmc_render.sampling import (
    Sphere,
    bounding_sphere,
    hands,
    place_spares,
    transform,
    up_alignment,
    viewpoint,
)

SOURCE = Path(__file__).resolve().parents[1] / "asmc_render"
SCRIPT = str(Path(sys.executable).with_name("asmc-render"))  # the installed console script
HEAVY = ("bpy", "OpenEXR", "numpy")
INSTALL = "pip install -c render/constraints.txt ./render, Python 3.11"

# tools/run_without.py runs an entry point (`-m MODULE`, or a script's path) with the named modules refused
# by the import system, as if they were not installed.
RUN_WITHOUT = str(Path(__file__).resolve().parents[2] / "tools" / "run_without.py")


def run_without(refused, *entry_and_args: str, cwd=None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, RUN_WITHOUT, ",".join(refused), *entry_and_args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)


HOLO_K = [[1010.6, 0, 640], [0, 1010.6, 360], [0, 0, 1]]
OFF_CENTRE_K = [[1010.6, 0, 400], [0, 1010.6, 250], [0, 0, 1]]


def box_corners(sx, sy, sz):
    return [(x, y, z) for x in (-sx / 2, sx / 2) for y in (-sy / 2, sy / 2) for z in (-sz / 2, sz / 2)]


BOX_QUADS = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def box_triangles(sx, sy, sz):
    v = box_corners(sx, sy, sz)
    return [(v[a], v[b], v[c]) for q in BOX_QUADS for a, b, c in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]


def write_stl(path: Path, size):
    tris = box_triangles(*size)
    data = bytearray(b"asmc test box".ljust(80, b" ") + struct.pack("<I", len(tris)))
    for t in tris:
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *p) for p in t) + b"\0\0"
    path.write_bytes(bytes(data))


def write_obj(path: Path, size):
    lines = [f"v {x} {y} {z}" for x, y, z in box_corners(*size)]
    lines += ["f " + " ".join(str(i + 1) for i in q) for q in BOX_QUADS]
    path.write_text("\n".join(lines) + "\n")


def write_ply(path: Path, size):
    v = box_corners(*size)
    head = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(v)}",
        "property float x",
        "property float y",
        "property float z",
        f"element face {len(BOX_QUADS)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    body = [f"{x} {y} {z}" for x, y, z in v] + ["4 " + " ".join(map(str, q)) for q in BOX_QUADS]
    path.write_text("\n".join(head + body) + "\n")


def pose(tx=0.0, ty=0.0, tz=0.0, yaw_deg=0.0):
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return [[c, -s, 0, tx], [s, c, 0, ty], [0, 0, 1, tz], [0, 0, 0, 1]]


BASE, TOP, SPARE = (0.12, 0.08, 0.04), (0.06, 0.05, 0.03), (0.03, 0.03, 0.03)


BUILD_ID = "b" * 64


def header_line(build_id=BUILD_ID, fmt="asmc-render-job/2"):
    return json.dumps({"format": fmt, "build_id": build_id})


def scene_line(state, cls, objects, randomize, min_visible, K=HOLO_K):
    scene = {
        "state": state,
        "class": cls,
        "image": {"width": 64, "height": 64},
        "camera": {"K": K, "width": 1280, "height": 720},
        "objects": objects,
        "randomize": randomize,
        "min_visible_px": min_visible,
    }
    # As asmc writes it: no space after the first brace (jobs.SCENE_START).
    return json.dumps({"scene": scene}, separators=(",", ":"))


def image_line(job, state, split, seed):
    return json.dumps({"job": job, "state": state, "split": split, "seed": seed})


def read_jobs(path: Path, build: Path, shard=None, limit=None) -> list:
    return list(iter_jobs(path, build, shard, limit))


def write_build(build: Path) -> None:
    """A build directory as `asmc build` lays it out: meshes/ and render/jobs.jsonl."""
    (build / "meshes").mkdir(parents=True)
    (build / "render").mkdir()
    write_stl(build / "meshes" / "base.stl", BASE)
    write_obj(build / "meshes" / "top.obj", TOP)
    write_ply(build / "meshes" / "peg.ply", SPARE)
    base = {"instance": "base", "mesh": "meshes/base.stl", "pose": pose(tz=BASE[2] / 2), "role": "assembly"}
    top = {
        "instance": "top",
        "mesh": "meshes/top.obj",
        "pose": pose(0.02, 0.0, BASE[2] + TOP[2] / 2, 30),
        "role": "newest",
    }
    peg = {"instance": "peg[0]", "mesh": "meshes/peg.ply", "pose": pose(), "role": "spare"}
    plain = {"object_pose": False, "background": None, "light_color": [[1, 1, 1], [1, 1, 1]], "hands": False}
    busy = {
        "object_pose": True,
        "background": "backgrounds/",
        "light_color": [[0.5, 0.5, 0.5], [1, 1, 1]],
        "hands": True,
    }
    lines = [
        header_line(),
        # The principal point off the centre puts the assembly in the upper left.
        scene_line("S1", 1, [base, top], plain, 20, K=OFF_CENTRE_K),
        image_line("S1-0000", "S1", "train", 11),
        scene_line("S0", 0, [base, dict(top, role="spare"), peg], busy, 20),
        image_line("S0-0001", "S0", "val", 22),
        # 64x64 has 4096 pixels: no frame can show more, so this one must be dropped.
        scene_line("S2", 2, [base, top], plain, 64 * 64 + 1),
        image_line("S2-0002", "S2", "test", 33),
    ]
    (build / "render" / "jobs.jsonl").write_text("\n".join(lines) + "\n")


def write_many(build: Path, states: int, per_state: int) -> list[tuple]:
    """A jobs file of `states` scenes of `per_state` images each, as asmc lays it out; returns what each image is."""
    (build / "meshes").mkdir(parents=True)
    (build / "render").mkdir()
    write_stl(build / "meshes" / "base.stl", BASE)
    base = {"instance": "base", "mesh": "meshes/base.stl", "pose": pose(), "role": "newest"}
    lines, images = [header_line()], []
    for c in range(states):
        state = f"S{c}"
        lines.append(scene_line(state, c, [base], None, c))
        for n in range(per_state):
            image = (f"{state}-{n:04}", state, c, ("train", "val", "test")[n % 3], 1000 * c + n)
            images.append(image)
            lines.append(image_line(image[0], state, image[3], image[4]))
    (build / "render" / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    return images


def run_renderer(build: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """The installed CLI, run from another folder than the checkout's, pre-screening with $ASMC when set."""
    jobs = build / "render" / "jobs.jsonl"
    screen = ["--asmc", str(Path(os.environ["ASMC"]).resolve())] if os.environ.get("ASMC") else ["--no-prescreen"]
    cmd = [sys.executable, "-m", "asmc_render", "--jobs", str(jobs), "--out", str(out), "--samples", "4", *screen]
    cmd += extra
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=build)


def have_blender() -> bool:
    try:
        import bpy  # noqa: F401
        import OpenEXR  # noqa: F401
    except ImportError:
        return False
    return True


class PureTests(unittest.TestCase):
    """Parts that need no Blender."""

    def test_scaled_intrinsics_keep_square_pixels_and_native_view(self):
        k = scale_intrinsics(HOLO_K, 1280, 720, 512, 512)
        self.assertAlmostEqual(k.fx, 1010.6 * 0.4)
        self.assertAlmostEqual(k.fy, k.fx)
        self.assertAlmostEqual(k.cx, 256.0)
        self.assertAlmostEqual(k.cy, 256.0)
        off = scale_intrinsics([[1000, 0, 700], [0, 1000, 300], [0, 0, 1]], 1280, 720, 640, 360)
        self.assertAlmostEqual(off.cx, 350.0)
        self.assertAlmostEqual(off.cy, 150.0)

    def test_blender_intrinsics(self):
        b = blender_intrinsics(Intrinsics(1000, 1000, 640, 360, 1280, 720))
        self.assertAlmostEqual(b.lens, 1000 * 36 / 1280)
        self.assertAlmostEqual(b.shift_x, 0.0)
        self.assertAlmostEqual(b.shift_y, 0.0)
        b = blender_intrinsics(Intrinsics(1000, 1000, 600, 400, 1280, 720))
        self.assertGreater(b.shift_x, 0)  # principal point left of centre: the view moves right
        self.assertGreater(b.shift_y, 0)  # principal point low: the view moves up

    def test_look_at_projects_target_to_principal_point(self):
        k = Intrinsics(100, 100, 30, 40, 64, 64)
        m = look_at([0.3, -0.2, 0.4], [0.0, 0.0, 0.05], [0, 0, 1])
        u, v = project(k, m, [0.0, 0.0, 0.05])[0]
        self.assertAlmostEqual(u, 30)
        self.assertAlmostEqual(v, 40)
        # World up appears up in the image (smaller v).
        _, v_up = project(k, m, [0.0, 0.0, 0.1])[0]
        self.assertLess(v_up, v)

    def test_viewpoint_frames_the_assembly(self):
        """From any seeded viewpoint the whole bounding sphere projects inside the image."""
        k = scale_intrinsics([[1010.6, 0, 400], [0, 1010.6, 250], [0, 0, 1]], 1280, 720, 64, 48)
        sphere = Sphere(np.array([0.1, -0.2, 0.05]), 0.08)
        rng = np.random.default_rng(0)
        surface = rng.normal(size=(500, 3))
        surface = sphere.center + sphere.radius * surface / np.linalg.norm(surface, axis=1, keepdims=True)
        for seed in range(40):
            for jitter in (False, True):
                view = viewpoint(seed, sphere, k.half_fov(), jitter)
                self.assertGreater(view.eye[2], sphere.center[2])  # from above the table
                uv = project(k, look_at(view.eye, view.target, [0, 0, 1], view.roll), surface)
                self.assertTrue(np.all((uv >= 0) & (uv <= [k.width, k.height])), f"seed {seed}")
        a, b = viewpoint(5, sphere, 0.5, True), viewpoint(5, sphere, 0.5, True)
        np.testing.assert_array_equal(a.eye, b.eye)
        self.assertFalse(np.allclose(viewpoint(6, sphere, 0.5, True).eye, a.eye))

    def test_spares_rest_on_the_table_outside_the_assembly(self):
        cube = np.array(box_corners(0.03, 0.03, 0.03))
        assembly = Sphere(np.array([0.0, 0.0, 0.04]), 0.07)
        for seed in range(20):
            poses = place_spares(seed, assembly, 0.0, [(np.eye(4), cube), (np.eye(4), cube)])
            placed = [transform(m, cube) for m in poses]
            for pts in placed:
                self.assertAlmostEqual(pts[:, 2].min(), 0.0)
                s = bounding_sphere(pts)
                self.assertGreater(np.linalg.norm((s.center - assembly.center)[:2]), assembly.radius + s.radius)
            a, b = (bounding_sphere(p) for p in placed)
            self.assertGreater(np.linalg.norm(a.center - b.center), a.radius + b.radius, f"seed {seed}")

    def test_hands_come_from_outside(self):
        assembly = Sphere(np.array([0.0, 0.0, 0.04]), 0.07)
        counts = set()
        for seed in range(30):
            hs = hands(seed, assembly, 0.0, True)
            counts.add(len(hs))
            for h in hs:
                palm = h.world_from_hand[:3, 3]
                self.assertGreater(np.linalg.norm((palm - assembly.center)[:2]), assembly.radius)
                self.assertGreaterEqual(palm[2], 0.0)
        self.assertEqual(counts, {0, 1, 2})
        self.assertEqual(hands(3, assembly, 0.0, False), [])

    def test_up_alignment(self):
        for up in ([0, 1, 0], [0, 0, -1], [1, 1, 0], [0, 0, 2]):
            m = up_alignment(up)
            np.testing.assert_allclose(m[:3, :3] @ (np.array(up) / np.linalg.norm(up)), [0, 0, 1], atol=1e-12)
            np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)

    def test_box_and_label(self):
        index = np.zeros((8, 10))
        index[2:5, 3:7] = 1
        index[6, 8] = 2
        index[0, 0] = 3  # not labelled (a hand)
        box = union_box(index, [1, 2])
        self.assertEqual(box, Box(3, 2, 9, 7))
        self.assertEqual(yolo_line(4, box, 10, 8), "4 0.600000 0.562500 0.600000 0.625000\n")
        self.assertIsNone(union_box(index, [5]))

    def test_judge(self):
        self.assertTrue(judge({"a": 10, "n": 5}, ["n"], ["a", "n"], 5).keep)
        v = judge({"a": 10, "n": 4}, ["n"], ["a", "n"], 5)
        self.assertEqual((v.keep, v.reason), (False, "newest_occluded"))
        self.assertEqual(judge({"a": 0}, [], ["a"], 0).reason, "assembly_not_visible")

    def test_the_report_is_rewritten_at_most_a_small_share_of_the_time(self):
        """A write that took 0.1 s waits 5 s (2%) for the next; a quick one 1 s."""
        clock = iter([0.0, 1.0, 1.1, 3.0, 6.2, 6.3, 6.31, 6.9, 7.4, 7.5, 7.6])
        asked = []

        def report():
            asked.append(1)
            return {"n": len(asked)}

        with mock.patch.object(report_module.time, "monotonic", lambda: next(clock)):
            with mock.patch.object(report_module, "write_report") as write:
                writer = report_module.ReportWriter(Path("r.json"))
                writer.write(report())  # 1.0 -> 1.1
                writer.maybe(report)  # 3.0: within 5 s
                writer.maybe(report)  # 6.2: written, 6.3 -> 6.31
                writer.maybe(report)  # 6.9: within 1 s
                writer.maybe(report)  # 7.4: written
        self.assertEqual([c.args[1] for c in write.call_args_list], [{"n": 1}, {"n": 2}, {"n": 3}])

    def test_the_report_keeps_totals_and_streams_its_entries(self):
        """The entries wait in files, not in memory, and come out in the order added, with totals to match."""

        def entry(job, state, split, kept, reason=None, rendered=1):
            e = {"job": job, "state": state, "class": int(state[1:]), "split": split, "seed": 1, "kept": kept}
            e.update(seconds=2.0, render_s=1.5, draws={"rendered": rendered, "screened_out": 3})
            return e | ({} if kept else {"reason": reason})

        entries = [
            entry("S1-0000", "S1", "train", True),
            entry("S1-0001", "S1", "train", False, "min_visible_px", rendered=2),
            entry("S2-0000", "S2", "val", True),
            entry("S2-0001", "S2", "train", False, "min_visible_px", rendered=0),
            entry("S1-0002", "S1", "test", True),
        ]
        with tempfile.TemporaryDirectory() as d:
            with report_module.Tally(Path(d)) as tally:
                for i, e in enumerate(entries):
                    tally.add(e, resumed=i == 0)
                self.assertFalse([k for k, v in vars(tally).items() if isinstance(v, list)], "no list of entries")
                report_module.write_report(Path(d) / "r.json", tally.report({"renderer": "stand-in"}, 9.0, 6))
            r = json.loads((Path(d) / "r.json").read_text())
        strip = [{k: v for k, v in e.items() if k != "kept"} for e in entries]
        self.assertEqual(r["rendered"], [strip[0], strip[2], strip[4]])
        self.assertEqual(r["dropped"], [strip[1], strip[3]])
        self.assertEqual((r["jobs_planned"], r["jobs_done"], r["jobs_resumed"], r["renderer"]), (6, 5, 1, "stand-in"))
        self.assertEqual(r["splits"]["train"], {"rendered": 1, "dropped": 2, "per_class": {"1": 1}})
        self.assertEqual(r["drop_reasons"], {"min_visible_px": 2})
        self.assertEqual(
            r["short_states"],
            {
                "S1": {"wanted": 3, "kept": 2, "reasons": {"min_visible_px": 1}, "short": 1},
                "S2": {"wanted": 2, "kept": 1, "reasons": {"min_visible_px": 1}, "short": 1},
            },
        )
        self.assertEqual((r["renders"], r["renders_dropped"], r["draws_screened_out"]), (5, 2, 15))
        self.assertEqual((r["timing"]["mean_job_s"], r["timing"]["render_s_per_kept"]), (2.0, 2.5))

    def test_job_errors_name_the_line(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            write_build(build)
            path = build / "render" / "jobs.jsonl"
            lines = path.read_text().splitlines()
            good = json.loads(lines[1])
            bad = json.loads(lines[1])
            bad["scene"]["objects"][0]["role"] = "decor"
            with self.assertRaisesRegex(JobError, "line 7: .*role"):
                parse_scene(json.dumps(bad), 7, build)
            for header, message in (
                (header_line(fmt="asmc-render-job/9"), "format"),
                (header_line(build_id=""), "build_id"),
            ):
                path.write_text("\n".join([header, *lines[1:]]) + "\n")
                with self.assertRaisesRegex(JobError, f"line 1: .*{message}"):
                    read_header(path)
            for image, message in (
                (image_line("../escape", "S1", "train", 1), "plain name"),
                (image_line("S0-0000", "S0", "train", 1), "line 3: image of state 'S0' follows the scene of 'S1'"),
                (image_line("S1-x", "S1", "train", 1), "STATE-NNNN"),
            ):
                path.write_text("\n".join([lines[0], lines[1], image]) + "\n")
                with self.assertRaisesRegex(JobError, message):
                    read_jobs(path, build)
            path.write_text("\n".join([lines[0], lines[2]]) + "\n")
            with self.assertRaisesRegex(JobError, "line 2: an image before the first scene"):
                read_jobs(path, build)
            path.write_text("\n".join([*lines[:3], json.dumps(good, separators=(",", ":")), lines[2]]) + "\n")
            with self.assertRaisesRegex(JobError, "line 4: a second scene of state 'S1'"):
                read_jobs(path, build)
            path.write_text("\n".join(lines) + "\n")
            (build / "meshes" / "top.obj").unlink()
            with self.assertRaisesRegex(JobError, "line 2: mesh of top not found"):
                read_jobs(path, build)

    def test_a_v1_file_is_refused_with_what_to_do(self):
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "jobs.jsonl"
            v1 = {"format": "asmc-render-job/1", "job": "S0-0000", "state": "S0", "class": 0, "split": "train"}
            path.write_text(json.dumps(v1) + "\n")
            with self.assertRaisesRegex(JobError, "asmc-render-job/1 .*rebuild with this asmc"):
                read_header(path)

    def test_resized_job_keeps_the_visibility_fraction(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            write_build(build)
            path = build / "render" / "jobs.jsonl"
            scene = read_jobs(path, build)[0].scene
            small = resized(scene, 32, 16)
            self.assertEqual((small.width, small.height, small.min_visible_px), (32, 16, 3))  # ceil(20 / 8)
            self.assertEqual(small.K, scene.K)
            self.assertEqual(next(iter_jobs(path, build, size=(32, 16))).scene, small)

    def test_every_image_of_every_state_is_read_back(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            written = write_many(build, 4, 5)
            path = build / "render" / "jobs.jsonl"
            jobs = read_jobs(path, build)
            self.assertEqual([(j.job, j.scene.state, j.scene.cls, j.split, j.seed) for j in jobs], written)
            self.assertEqual([j.scene.min_visible_px for j in jobs], [c for c in range(4) for _ in range(5)])
            # The images of a state share its scene's objects rather than copies of them.
            self.assertIs(jobs[0].scene, jobs[4].scene)
            self.assertEqual(read_header(path).build_id, BUILD_ID)
            self.assertEqual(count_images(path), 20)

    def test_shards_partition_the_images_exactly(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            write_many(build, 4, 5)
            path = build / "render" / "jobs.jsonl"
            every = [j.job for j in read_jobs(path, build)]
            for n in (1, 2, 3, 7, 25):
                parts = [[j.job for j in read_jobs(path, build, (i, n))] for i in range(n)]
                for i, part in enumerate(parts):
                    # Image k of the file is in shard k mod n, in file order.
                    self.assertEqual(part, every[i::n], f"shard {i}/{n}")
                    self.assertEqual(count_images(path, (i, n)), len(part))
                self.assertEqual(sorted(sum(parts, [])), sorted(every))
            self.assertEqual([j.job for j in read_jobs(path, build, (1, 3), 2)], [every[1], every[4]])
            self.assertEqual(count_images(path, (1, 3), 2), 2)

    def test_a_subset_of_classes_keeps_their_images_and_the_build(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            written = write_many(build, 4, 5)
            subset = build / "render" / "subset.jsonl"
            self.assertEqual(keep_classes(build / "render" / "jobs.jsonl", subset, {1, 3}), 10)
            jobs = [(j.job, j.scene.state, j.scene.cls, j.split, j.seed) for j in read_jobs(subset, build)]
            self.assertEqual(jobs, [w for w in written if w[2] in (1, 3)])
            self.assertEqual(read_header(subset).build_id, BUILD_ID)

    def test_the_reader_streams(self):
        """A generator that reads as it is consumed: the jobs before a broken line come out before the error."""
        with tempfile.TemporaryDirectory() as d:
            build = Path(d)
            write_many(build, 3, 2)
            path = build / "render" / "jobs.jsonl"
            self.assertTrue(inspect.isgenerator(iter_jobs(path, build)))
            with open(path, "a") as f:
                f.write("not json\n")
            jobs = iter_jobs(path, build)
            self.assertEqual([next(jobs).job for _ in range(6)][-1], "S2-0001")
            with self.assertRaisesRegex(JobError, "line 11: not JSON"):
                next(jobs)
            # A scene none of whose images a shard takes is not even parsed.
            lines = path.read_text().splitlines()
            lines[1] = '{"scene": broken'
            path.write_text("\n".join(lines[:-1]) + "\n")
            self.assertEqual([j.job for j in read_jobs(path, build, (2, 3))], ["S1-0000", "S2-0001"])


class Killed(Exception):
    """Stands for the render being killed."""


def stand_in_render(calls: list, kill_after: int | None = None):
    """A render_job that writes an image and a label as the real one does, without Blender."""

    def render(job, opts, tmp, screen=None, scenes=None):
        if kill_after is not None and len(calls) == kill_after:
            raise Killed
        calls.append(job.job)
        img, lbl = pipeline.image_path(opts.out, job), pipeline.label_path(opts.out, job)
        write_atomic(img, f"png of {job.job}".encode())
        write_atomic(lbl, f"{job.scene.cls} 0.5 0.5 0.1 0.1\n".encode())
        return {
            "job": job.job,
            "state": job.scene.state,
            "class": job.scene.cls,
            "split": job.split,
            "seed": job.seed,
            "image": str(img.relative_to(opts.out)),
            "label": str(lbl.relative_to(opts.out)),
            "seconds": 0.0,
            "render_s": 0.0,
            "kept": True,
        }

    return render


class ResumeTests(unittest.TestCase):
    def run_stand_in(self, build: Path, out: Path, render, build_id=BUILD_ID, samples=4) -> dict:
        path = build / "render" / "jobs.jsonl"
        fake_bpy = mock.Mock()
        fake_bpy.app.version_string = "stand-in"
        opts = pipeline.Options(out=out, samples=samples)
        # The progress lines go to stderr; keep them out of the test output.
        with (
            mock.patch.object(pipeline, "render_job", render),
            mock.patch.object(pipeline, "import_bpy", return_value=fake_bpy),
            contextlib.redirect_stderr(io.StringIO()),
        ):
            totals = pipeline.run(iter_jobs(path, build), count_images(path), opts, {}, out / "report.json", build_id)
        report = json.loads((out / "report.json").read_text())
        self.assertEqual((totals["rendered"], totals["dropped"]), (len(report["rendered"]), len(report["dropped"])))
        return report

    def test_a_killed_render_continues_where_it_stopped(self):
        with tempfile.TemporaryDirectory() as d:
            build, out = Path(d) / "build", Path(d) / "out"
            every = [image[0] for image in write_many(build, 3, 4)]
            first: list = []
            with self.assertRaises(Killed):
                self.run_stand_in(build, out, stand_in_render(first, kill_after=5))
            self.assertEqual(first, every[:5])
            # A file half written when the kill came is not there to be taken for done.
            self.assertEqual(list(out.rglob("*.tmp")), [])
            again: list = []
            report = self.run_stand_in(build, out, stand_in_render(again))
            self.assertEqual(again, every[5:], "only the jobs not done are rendered")
            self.assertEqual((report["jobs_resumed"], report["jobs_done"]), (5, 12))
            self.assertEqual(sorted(e["job"] for e in report["rendered"]), sorted(every))
            # An image lost since is rendered again; a job done with another build, or other settings, too.
            (out / "images" / "val" / f"{every[1]}.png").unlink()
            lost: list = []
            self.run_stand_in(build, out, stand_in_render(lost))
            self.assertEqual(lost, [every[1]])
            for changed in ({"build_id": "c" * 64}, {"samples": 8}):
                calls: list = []
                self.run_stand_in(build, out, stand_in_render(calls), **changed)
                self.assertEqual(calls, every, changed)


class CliErrorTests(unittest.TestCase):
    def test_bad_jobs_file_names_the_line(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d) / "build"
            write_build(build)
            jobs = build / "render" / "jobs.jsonl"
            lines = jobs.read_text().splitlines()
            lines[1] = lines[1].replace('"class":1', '"class":"one"')
            jobs.write_text("\n".join(lines) + "\n")
            r = run_renderer(build, Path(d) / "out")
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn("jobs line 2: class must be an integer", r.stderr)
            jobs.write_text(json.dumps({"format": "asmc-render-job/1", "job": "S0-0000"}) + "\n")
            r = run_renderer(build, Path(d) / "out")
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn("rebuild with this asmc", r.stderr)
            r = run_renderer(build, Path(d) / "out", "--shard", "2/2")
            self.assertEqual(r.returncode, 2)
            self.assertIn("0 <= I < N", r.stderr)

    def test_help_imports_no_heavy_module(self):
        with tempfile.TemporaryDirectory() as d:
            for entry in (["-m", "asmc_render"], [SCRIPT], ["-m", "asmc_render.sheet"]):
                r = run_without(HEAVY, *entry, "--help", cwd=d)
                self.assertEqual(r.returncode, 0, f"{entry}: {r.stderr}")
                self.assertRegex(" ".join(r.stdout.split()), r"Exit status: 0 .*, 3 \w")

    def test_missing_dependency_is_one_line_and_status_3(self):
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            write_build(root / "build")
            args = ("--jobs", str(root / "build" / "render" / "jobs.jsonl"), "--out", str(root / "out"))
            for name in HEAVY:
                with self.subTest(name):
                    if name == "OpenEXR" and not (have_blender() or os.environ.get("CI")):
                        self.skipTest("OpenEXR is checked after bpy, which is not installed")
                    r = run_without([name], SCRIPT, *args, cwd=d)
                    self.assertEqual(r.returncode, 3, r.stderr)
                    self.assertEqual(r.stderr, f"asmc-render: error: {name} is not installed ({INSTALL})\n")
                    self.assertFalse((root / "out").exists(), "the check comes before any output")
            r = run_without(["numpy"], "-m", "asmc_render.sheet", str(root / "out"), str(root / "sheet.png"))
            self.assertEqual(r.returncode, 3, r.stderr)
            self.assertEqual(r.stderr, f"python -m asmc_render.sheet: error: numpy is not installed ({INSTALL})\n")

    def test_unloadable_bpy_is_one_line_and_status_3(self):
        """Installed but failing to load (a system library missing, typically): the error's first line."""
        with tempfile.TemporaryDirectory() as d:
            root = Path(d)
            write_build(root / "build")
            stub = root / "stub" / "bpy"
            stub.mkdir(parents=True)
            (stub / "__init__.py").write_text("raise ImportError('libXi.so.6: cannot open shared object\\nmore')\n")
            cmd = [SCRIPT, "--jobs", str(root / "build" / "render" / "jobs.jsonl"), "--out", str(root / "out")]
            env = dict(os.environ, PYTHONPATH=str(root / "stub"))
            r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60, cwd=d)
            self.assertEqual(r.returncode, 3, r.stderr)
            self.assertEqual(
                r.stderr,
                "asmc-render: error: bpy cannot be imported: libXi.so.6: cannot open shared object\n",
            )


class InstallTests(unittest.TestCase):
    def test_installed_package_is_this_checkout(self):
        """What `python -m asmc_render` runs from any folder is this source, not an older install."""
        with tempfile.TemporaryDirectory() as d:
            where = subprocess.run(
                [sys.executable, "-c", "import asmc_render; print(asmc_render.__file__)"],
                capture_output=True,
                text=True,
                timeout=60,
                cwd=d,
            )
        self.assertEqual(where.returncode, 0, f"asmc_render is not installed (bash render/setup.sh): {where.stderr}")
        installed = Path(where.stdout.strip()).parent
        for src in sorted(SOURCE.glob("*.py")):
            copy = installed / src.name
            same = copy.is_file() and copy.read_bytes() == src.read_bytes()
            self.assertTrue(same, f"{copy} is not {src}: reinstall (bash render/setup.sh)")


@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class BlenderSceneTests(unittest.TestCase):
    def test_meshes_are_read_as_written(self):
        """No importer turns y-up into z-up or rescales: STL, OBJ and PLY keep their metres and axes."""
        from asmc_render.blender import Scene

        with tempfile.TemporaryDirectory() as d:
            scene = Scene(width=8, height=8, samples=1, seed=0, threads=1, quiet=True)
            for writer, name in ((write_stl, "a.stl"), (write_obj, "a.obj"), (write_ply, "a.ply")):
                writer(Path(d) / name, (0.1, 0.2, 0.3))
                v = scene.mesh_vertices(Path(d) / name)
                np.testing.assert_allclose(v.min(axis=0), [-0.05, -0.1, -0.15], atol=1e-6, err_msg=name)
                np.testing.assert_allclose(v.max(axis=0), [0.05, 0.1, 0.15], atol=1e-6, err_msg=name)

    def test_blender_camera_reproduces_K(self):
        """Blender's own projection of the camera we set equals K's, shifts and non-square pixels included."""
        from bpy_extras.object_utils import world_to_camera_view
        from mathutils import Vector

        from asmc_render.blender import Scene

        pts = np.array([[0.02, -0.01, 0.03], [-0.04, 0.03, 0.0], [0.0, 0.0, 0.02], [0.05, 0.05, -0.02]])
        eye, target = [0.35, -0.25, 0.3], [0.0, 0.01, 0.02]
        for k in (Intrinsics(80.0, 80.0, 30.0, 35.0, 64, 48), Intrinsics(90.0, 70.0, 33.0, 20.0, 64, 48)):
            scene = Scene(width=k.width, height=k.height, samples=1, seed=0, threads=1, quiet=True)
            world_from_cam = look_at(eye, target, [0, 0, 1], roll=0.2)
            scene.set_camera(k, world_from_cam, 0.01, 10.0)
            expected = project(k, world_from_cam, pts)
            for p, (u, v) in zip(pts, expected):
                ndc = world_to_camera_view(scene.sc, scene.sc.camera, Vector(p.tolist()))
                self.assertAlmostEqual(ndc.x * k.width, u, places=3, msg=f"{k}: u of {p}")
                self.assertAlmostEqual((1 - ndc.y) * k.height, v, places=3, msg=f"{k}: v of {p}")


@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class RenderTests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        root = Path(cls.tmp.name)
        cls.build = root / "build"
        write_build(cls.build)
        cls.outs = [root / "dataset-a", root / "dataset-b"]
        cls.runs = [run_renderer(cls.build, out, "--masks") for out in cls.outs]
        for r in cls.runs:
            if r.returncode != 0:
                raise AssertionError(f"renderer failed ({r.returncode}):\n{r.stderr}")
        cls.report = json.loads((cls.outs[0] / "render_report.json").read_text())
        cls.jobs = {j.job: j for j in read_jobs(cls.build / "render" / "jobs.jsonl", cls.build)}

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_kept_jobs_have_image_and_label(self):
        kept = sorted(e["job"] for e in self.report["rendered"])
        self.assertEqual(kept, ["S0-0001", "S1-0000"])
        for name in kept:
            job = self.jobs[name]
            png = self.outs[0] / "images" / job.split / f"{name}.png"
            self.assertEqual(png.read_bytes()[:8], b"\x89PNG\r\n\x1a\n")
            w, h = struct.unpack(">II", png.read_bytes()[16:24])
            self.assertEqual((w, h), (64, 64))
            self.assertTrue((self.outs[0] / "labels" / job.split / f"{name}.txt").is_file())

    def test_label_class_and_box(self):
        for e in self.report["rendered"]:
            job = self.jobs[e["job"]]
            lines = (self.outs[0] / "labels" / job.split / f"{job.job}.txt").read_text().splitlines()
            self.assertEqual(len(lines), 1)
            fields = lines[0].split()
            self.assertEqual(int(fields[0]), job.scene.cls)
            cx, cy, w, h = map(float, fields[1:])
            x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - h / 2, cy + h / 2
            for v in (x0, x1, y0, y1):
                self.assertGreaterEqual(v, -1e-6)
                self.assertLessEqual(v, 1 + 1e-6)
            self.assertGreater(w * h, 0)
            # The centre of the assembly, projected with the camera the report
            # records, lies inside the box of its visible pixels.
            k = Intrinsics(
                *(e["camera"]["K"][0][0], e["camera"]["K"][1][1], e["camera"]["K"][0][2], e["camera"]["K"][1][2]),
                64,
                64,
            )
            corners = []
            for o in job.scene.by_role("assembly", "newest"):
                size = BASE if o.instance == "base" else TOP
                m = np.array(e["poses"][o.instance])
                corners += [m[:3, :3] @ np.array(c) + m[:3, 3] for c in box_corners(*size)]
            corners = np.array(corners)
            center = (corners.min(axis=0) + corners.max(axis=0)) / 2
            u, v = project(k, np.array(e["camera"]["world_from_cam"]), center)[0]
            self.assertTrue(
                x0 * 64 <= u <= x1 * 64 and y0 * 64 <= v <= y1 * 64,
                f"{job.job}: centre ({u:.1f},{v:.1f}) outside {lines[0]}",
            )
            # The box hugs the projected assembly: its corners' projections span at least the box.
            uv = project(k, np.array(e["camera"]["world_from_cam"]), corners)
            lo, hi = uv.min(axis=0), uv.max(axis=0)
            self.assertLessEqual(lo[0], x0 * 64 + 1)
            self.assertGreaterEqual(hi[0], x1 * 64 - 1)
            self.assertLessEqual(lo[1], y0 * 64 + 1)
            self.assertGreaterEqual(hi[1], y1 * 64 - 1)
            if not job.scene.by_role("spare") and not job.scene.randomize.hands:
                # Nothing can hide a part: the box is the projected silhouette's, up to the pixel filter.
                np.testing.assert_allclose([x0 * 64, y0 * 64, x1 * 64, y1 * 64], [*lo, *hi], atol=1.5, err_msg=job.job)

    def test_box_covers_the_assembly_mask(self):
        """The object-index masks, read back by Blender's own PNG reader, agree with label and report."""
        import bpy

        for e in self.report["rendered"]:
            job = self.jobs[e["job"]]
            img = bpy.data.images.load(str(self.outs[0] / e["mask"]))
            w, h = img.size
            px = np.empty(w * h * 4, dtype=np.float32)
            img.pixels.foreach_get(px)
            bpy.data.images.remove(img)
            ids = np.rint(px.reshape(h, w, 4)[::-1, :, 0] * 255).astype(int)
            for name, i in e["pass_index"].items():
                self.assertEqual(int((ids == i).sum()), e["visible_px"][name], f"{job.job}: pixels of {name}")
            labelled = [e["pass_index"][o.instance] for o in job.scene.by_role("assembly", "newest")]
            ys, xs = np.nonzero(np.isin(ids, labelled))
            self.assertGreater(len(xs), 0)
            cx, cy, bw, bh = map(float, (self.outs[0] / e["label"]).read_text().split()[1:])
            self.assertAlmostEqual((cx - bw / 2) * w, xs.min(), delta=1e-3)
            self.assertAlmostEqual((cx + bw / 2) * w, xs.max() + 1, delta=1e-3)
            self.assertAlmostEqual((cy - bh / 2) * h, ys.min(), delta=1e-3)
            self.assertAlmostEqual((cy + bh / 2) * h, ys.max() + 1, delta=1e-3)

    def test_dropped_job_is_reported_with_reason(self):
        dropped = {e["job"]: e for e in self.report["dropped"]}
        self.assertEqual(list(dropped), ["S2-0002"])
        self.assertEqual(dropped["S2-0002"]["reason"], "newest_occluded")
        self.assertIn("min_visible_px 4097", dropped["S2-0002"]["detail"])
        self.assertGreater(dropped["S2-0002"]["visible_px"]["top"], 0)
        self.assertFalse((self.outs[0] / "images" / "test" / "S1-0002.png").exists())
        self.assertFalse((self.outs[0] / "labels" / "test" / "S1-0002.txt").exists())
        self.assertEqual(self.report["splits"]["test"], {"rendered": 0, "dropped": 1, "per_class": {}})

    def test_spare_is_scattered_off_the_assembly(self):
        e = next(e for e in self.report["rendered"] if e["job"] == "S0-0001")
        self.assertGreater(e["visible_px"]["base"], 0)
        spare_at = np.array(e["poses"]["peg[0]"])[:3, 3]
        base_at = np.array(e["poses"]["base"])[:3, 3]
        self.assertGreater(np.linalg.norm((spare_at - base_at)[:2]), 0.07)

    def test_a_rerun_finds_every_job_done(self):
        """Into the same dataset with the same build, seeds and settings: nothing is rendered or written again."""
        files = sorted(p for p in self.outs[0].rglob("*") if p.is_file() and p.name != "render_report.json")
        before = {p: p.stat().st_mtime_ns for p in files}
        r = run_renderer(self.build, self.outs[0], "--masks")
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads((self.outs[0] / "render_report.json").read_text())
        self.assertEqual((report["jobs_resumed"], report["jobs_done"]), (3, 3))
        self.assertEqual(report["rendered"], self.report["rendered"])
        self.assertEqual(report["dropped"], self.report["dropped"])
        self.assertEqual({p: p.stat().st_mtime_ns for p in files}, before)

    def test_a_dataset_of_another_build_is_refused(self):
        """The stamp names this build; jobs of another build (or labels with no stamp) are not added."""
        stamp = json.loads((self.outs[0] / "labels" / "asmc-build.json").read_text())
        self.assertEqual(stamp, {"format": "asmc-dataset-stamp/1", "build_id": self.report["build_id"]})
        with tempfile.TemporaryDirectory() as d:
            other = Path(d) / "build"
            shutil.copytree(self.build, other)
            jobs = other / "render" / "jobs.jsonl"
            lines = jobs.read_text().splitlines()
            lines[0] = json.dumps({**json.loads(lines[0]), "build_id": "0123456789abcdef"})
            jobs.write_text("\n".join(lines) + "\n")
            labels = sorted(p.read_bytes() for p in (self.outs[0] / "labels").rglob("*.txt"))
            r = run_renderer(other, self.outs[0], "--masks")
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn(f"holds the images of build {self.report['build_id'][:12]}", r.stderr)
            self.assertIn("these jobs are of build 0123456789ab", r.stderr)
            self.assertEqual(sorted(p.read_bytes() for p in (self.outs[0] / "labels").rglob("*.txt")), labels)
            # Labels an older renderer left, with no stamp to tell their build.
            unstamped = Path(d) / "old"
            (unstamped / "labels" / "train").mkdir(parents=True)
            (unstamped / "labels" / "train" / "S0-0000.txt").write_text("0 0.5 0.5 0.1 0.1\n")
            r = run_renderer(other, unstamped)
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn("holds labels but no asmc-build.json", r.stderr)

    def test_two_runs_give_identical_files(self):
        for e in self.report["rendered"]:
            for key in ("label", "image", "mask"):
                a, b = (out / e[key] for out in self.outs)
                self.assertEqual(a.read_bytes(), b.read_bytes(), f"{e[key]} differs between runs")

    def test_timing_splits_each_job(self):
        for e in self.report["rendered"] + self.report["dropped"]:
            self.assertEqual(set(e["timing"]), set(pipeline.TIMING_KEYS), e["job"])
            self.assertTrue(all(v >= 0 for v in e["timing"].values()), e["timing"])
            self.assertLessEqual(sum(e["timing"].values()), e["seconds"] + 0.01, e["job"])
            # A job the pre-screen drops in every draw never reaches Cycles.
            self.assertEqual(e["timing"]["sample_s"] > 0, e["draws"]["rendered"] > 0, e["job"])
        t = self.report["timing"]
        self.assertEqual(t["timed_jobs"], 3)
        self.assertEqual(set(t["stages_s"]), set(pipeline.TIMING_KEYS))
        self.assertTrue(0 < t["outside_sampling_share"] < 1, t)
        self.assertFalse(self.report["scene_per_image"])

    def test_a_scene_per_image_gives_the_same_labels(self):
        """The old way, a fresh Blender scene for every image, writes the labels and masks of the reused scene.

        The jobs follow each other through states with other parts (S0's spare peg and hands, then S2 without
        them): what one frame added must be in no pass of the next.
        """
        import bpy

        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "per-image"
            r = run_renderer(self.build, out, "--masks", "--scene-per-image")
            self.assertEqual(r.returncode, 0, r.stderr)
            report = json.loads((out / "render_report.json").read_text())
            self.assertTrue(report["scene_per_image"])
            entries = zip(self.report["rendered"] + self.report["dropped"], report["rendered"] + report["dropped"])
            for mine, theirs in entries:
                for key in ("job", "visible_px", "pass_index", "hands", "box_px", "yolo", "reason"):
                    self.assertEqual(mine.get(key), theirs.get(key), f"{mine['job']}: {key}")
            for e in self.report["rendered"]:
                for key in ("label", "mask"):
                    self.assertEqual((out / e[key]).read_bytes(), (self.outs[0] / e[key]).read_bytes(), e[key])
                # The colour may differ by Cycles' noise (its BVH is built another way when kept): not by more.
                px = []
                for path in (out / e["image"], self.outs[0] / e["image"]):
                    img = bpy.data.images.load(str(path))
                    a = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
                    img.pixels.foreach_get(a)
                    bpy.data.images.remove(img)
                    px.append(a)
                self.assertLess(float(np.abs(px[0] - px[1]).mean()), 0.01, e["image"])


@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class SceneReuseTests(unittest.TestCase):
    def test_each_frame_holds_only_its_own_objects_and_nothing_grows(self):
        """Three rounds of the same jobs through one scene: each frame links exactly its parts, hands, table, camera
        and lights, its object-index pass holds no other id, and once the first round has read every mesh,
        Blender holds as many datablocks at each job of the third round as at the same job of the second."""
        from asmc_render.blender import Scene

        with tempfile.TemporaryDirectory() as d:
            build = Path(d) / "build"
            write_build(build)
            jobs = read_jobs(build / "render" / "jobs.jsonl", build)
            opts = pipeline.Options(out=Path(d) / "out", samples=1, denoise=False, max_renders=1)
            scenes = pipeline.Scenes(opts)
            ids, counts = [], []
            real_render = Scene.render

            def render(scene, exr):
                rgba, index, timing = real_render(scene, exr)
                ids.append(set(np.unique(np.rint(index)).astype(int).tolist()))
                return rgba, index, timing

            with mock.patch.object(Scene, "render", render), contextlib.redirect_stderr(io.StringIO()):
                for job in jobs * 3:
                    e = pipeline.render_job(job, opts, Path(d), None, scenes)
                    scene = scenes.get(job)
                    linked = {o.name for o in scene.sc.collection.objects}
                    parts = {f"{o.instance}#0" for o in job.scene.objects}
                    hands = {f"hand{i}" for i in range(e["hands"])}
                    self.assertEqual(linked, parts | hands | {"camera", "key", "fill", "table"}, job.job)
                    first_hand = len(job.scene.objects) + 1
                    allowed = {0, *e["pass_index"].values(), *range(first_hand, first_hand + e["hands"])}
                    self.assertLessEqual(ids[-1], allowed, job.job)
                    counts.append(scene.counts())
            self.assertIs(scenes.get(jobs[0]), scene, "one scene for all the jobs")
            self.assertEqual(counts[len(jobs) : 2 * len(jobs)], counts[2 * len(jobs) :])


if __name__ == "__main__":
    unittest.main()
