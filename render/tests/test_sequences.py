"""`asmc-render --sequences`: the sequences file (docs/formats.md#sequence-jobs) and its rendered frames.

Without Blender: the reader's errors with their line numbers, sequences of another build refused, the options
that do not apply refused, `keep_classes` on a hand-written file, and the camera's path (smooth, in the
renderer's ranges, deterministic). With Blender and $ASMC: a drawer build's sequence of 6 frames over 4
segments rendered at 64x64, 2 samples, no shadows: its frames and truth.json exactly, the same bytes rendered
into another folder, a rerun that skips it, other settings that render it again, and a folder of another build
refused; and `asmc build --sequences`' own sequences, cut to four states by keep_classes, rendered.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
from test_render import BUILD_ID, have_blender, write_build

from asmc_render import sampling
from asmc_render.jobs import JobError
from asmc_render.sequences import (
    Segment,
    SequenceError,
    keep_classes,
    kept_segments,
    read_sequences,
    scenes_for,
)

REPO = Path(__file__).resolve().parents[2]
SETTINGS = ["--size", "64x64", "--samples", "2", "--no-shadows"]


def cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "asmc_render", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=cwd)


def header(build_id=BUILD_ID, fps=30, fmt="asmc-render-sequence/1") -> str:
    return json.dumps({"format": fmt, "build_id": build_id, "fps": fps})


def sequence(name: str, seed: int, *segments: tuple[str, int, int]) -> str:
    segs = [{"state": s, "class": c, "frames": n} for s, c, n in segments]
    return json.dumps({"sequence": name, "seed": seed, "segments": segs})


def write(path: Path, *lines: str) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


class Reader(unittest.TestCase):
    """The file alone, and against the hand-written jobs of test_render (states S1, S0, S2 of classes 1, 0, 2)."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = Path(self.tmp.name)
        self.build = self.root / "build"
        write_build(self.build)
        self.jobs = self.build / "render" / "jobs.jsonl"
        self.seqs = self.build / "render" / "sequences.jsonl"

    def tearDown(self):
        self.tmp.cleanup()

    def error(self, *lines: str) -> str:
        write(self.seqs, *lines)
        with self.assertRaises(SequenceError) as e:
            head, seqs = read_sequences(self.seqs)
            scenes_for(head, seqs, self.jobs, self.build)
        return str(e.exception)

    def test_reads_the_file(self):
        write(self.seqs, header(), sequence("seq-0000", 7, ("S0", 0, 3), ("S1", 1, 2)), "", sequence("seq-1", 8))
        with self.assertRaises(SequenceError) as e:  # the last one has no segment
            read_sequences(self.seqs)
        self.assertEqual(str(e.exception), "sequences line 4: segments must be a non-empty list")
        write(self.seqs, header(fps=25), sequence("seq-0000", 7, ("S0", 0, 3), ("S1", 1, 2)))
        head, seqs = read_sequences(self.seqs)
        self.assertEqual((head.build_id, head.fps), (BUILD_ID, 25))
        self.assertEqual([(q.name, q.seed, q.line, q.frames) for q in seqs], [("seq-0000", 7, 2, 5)])
        self.assertEqual(seqs[0].segments, (Segment("S0", 0, 3), Segment("S1", 1, 2)))
        scenes = scenes_for(head, seqs, self.jobs, self.build, (32, 24))
        self.assertEqual(sorted(scenes), ["S0", "S1"])  # only the states the sequences visit
        self.assertEqual((scenes["S0"].width, scenes["S0"].height), (32, 24))

    def test_errors_name_the_line(self):
        seq = sequence("seq-0000", 7, ("S0", 0, 3))
        cases = [
            (
                (header(fmt="asmc-render-job/2"), seq),
                "sequences line 1: format is 'asmc-render-job/2', this renderer "
                "reads 'asmc-render-sequence/1' (the first line is the header)",
            ),
            ((header(fps=0), seq), "sequences line 1: header.fps must be >= 1, got 0"),
            ((header(), "{not json"), "sequences line 2: not JSON"),
            ((header(), seq, "[1]"), "sequences line 3: must be a JSON object"),
            (
                (header(), seq, sequence("../x", 1, ("S0", 0, 1))),
                "sequences line 3: sequence '../x' must be a plain name",
            ),
            ((header(), seq, sequence("seq-1", -1, ("S0", 0, 1))), "sequences line 3: seed must be >= 0, got -1"),
            (
                (header(), seq, sequence("seq-1", 1, ("S0", 0, 0))),
                "sequences line 3: segments[0].frames must be >= 1, got 0",
            ),
            ((header(), seq, seq), "sequences line 3: sequence 'seq-0000' again (first on line 2)"),
            (
                (header(), '{"sequence":"s","seed":1,"segments":[{"state":"S0","frames":1}]}'),
                "sequences line 2: segments[0] has no `class`",
            ),
            (
                (header(), seq, sequence("seq-1", 1, ("S0", 0, 2), ("S9", 9, 1))),
                "sequences line 3: segments[1]: state 'S9' has no scene in",
            ),
            (
                (header(), sequence("seq-1", 1, ("S1", 0, 2))),
                f"sequences line 2: segments[0]: state 'S1' has class 1 in {self.jobs} (line 2), not 0",
            ),
            (
                (header(build_id="c" * 64), seq),
                f"sequences line 1: build_id cccccccccccc is not that of the jobs {self.jobs} (bbbbbbbbbbbb)",
            ),
        ]
        for lines, message in cases:
            with self.subTest(message=message):
                self.assertTrue(self.error(*lines).startswith(message), self.error(*lines))
        self.assertTrue(issubclass(SequenceError, JobError))  # the CLI reports both alike, exit 2

    def test_cli_refuses_bad_files_and_other_builds_with_status_2(self):
        out = self.root / "seqs"
        write(self.seqs, header(), sequence("seq-0000", 7, ("S0", 0, 0)))
        r = cli("--sequences", str(self.seqs), "--out", str(out))  # --jobs: the jobs.jsonl beside it
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertEqual(
            r.stderr, f"asmc-render: error: {self.seqs}: sequences line 2: segments[0].frames must be >= 1, got 0\n"
        )
        write(self.seqs, header(build_id="c" * 64), sequence("seq-0000", 7, ("S0", 0, 1)))
        r = cli("--sequences", str(self.seqs), "--out", str(out))
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn("sequences line 1: build_id cccccccccccc is not that of the jobs", r.stderr)
        r = cli("--sequences", str(self.seqs), "--jobs", str(self.root / "none.jsonl"), "--out", str(out))
        self.assertEqual(
            (r.returncode, r.stderr.strip()), (2, f"asmc-render: error: jobs file not found: {self.root}/none.jsonl")
        )
        self.assertFalse(out.exists())

    def test_options_that_do_not_apply_are_refused(self):
        write(self.seqs, header(), sequence("seq-0000", 7, ("S0", 0, 1)))
        for extra in (
            ["--shard", "0/2"],
            ["--ray"],
            ["--limit", "1"],
            ["--no-prescreen"],
            ["--draws", "3"],
            ["--masks"],
            ["--report", "r.json"],
            ["--scene-per-image"],
        ):
            with self.subTest(extra=extra):
                r = cli("--sequences", str(self.seqs), "--out", str(self.root / "o"), *extra)
                self.assertEqual(r.returncode, 2, r.stderr)
                self.assertIn(f"{extra[0]}", r.stderr.splitlines()[-1])
                self.assertIn("not for --sequences", r.stderr)
        r = cli("--out", str(self.root / "o"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("--jobs (or --sequences)", r.stderr)
        r = cli("--help")
        self.assertIn("--sequences FILE", r.stdout)
        self.assertIn("--shard, --limit, --ray and its options", " ".join(r.stdout.split()))

    def test_keep_classes(self):
        # S<n> correct, E<n> error; classes: S0 0, S1 1, S2 2, E0 10, E1 11.
        src = write(
            self.root / "all.jsonl",
            header(),
            # E1 dropped, the two S1 around it merged; cut at S2.
            sequence("a", 1, ("S0", 0, 3), ("S1", 1, 4), ("E1", 11, 2), ("S1", 1, 5), ("S2", 2, 6), ("S1", 1, 9)),
            # E0 kept.
            sequence("b", 2, ("S0", 0, 1), ("E0", 10, 2), ("S0", 0, 3)),
            # Cut at once: left empty, left out.
            sequence("c", 3, ("S2", 2, 7), ("S0", 0, 1)),
            # Only an error segment not kept before the end.
            sequence("d", 4, ("E1", 11, 2), ("S0", 0, 1), ("E1", 11, 1)),
        )
        dst = self.root / "some.jsonl"
        self.assertEqual(keep_classes(src, dst, {0, 1, 10}), 3 + 9 + 6 + 1)
        lines = dst.read_text(encoding="utf-8").splitlines()
        self.assertEqual(lines[0], header())
        self.assertEqual(
            [json.loads(x) for x in lines[1:]],
            [
                {
                    "sequence": "a",
                    "seed": 1,
                    "segments": [{"state": "S0", "class": 0, "frames": 3}, {"state": "S1", "class": 1, "frames": 9}],
                },
                {
                    "sequence": "b",
                    "seed": 2,
                    "segments": [
                        {"state": "S0", "class": 0, "frames": 1},
                        {"state": "E0", "class": 10, "frames": 2},
                        {"state": "S0", "class": 0, "frames": 3},
                    ],
                },
                {"sequence": "d", "seed": 4, "segments": [{"state": "S0", "class": 0, "frames": 1}]},
            ],
        )
        self.assertEqual(kept_segments((Segment("S0", 0, 2),), set()), ())


class CameraPath(unittest.TestCase):
    FPS = 30

    def test_smooth_and_in_range(self):
        for seed in range(40):
            for jitter in (True, False):
                path = sampling.camera_path(seed, 600, self.FPS, jitter)  # 20 s
                az = np.unwrap(np.radians([p.azimuth_deg for p in path]))
                el = np.array([p.elevation_deg for p in path])
                fill = np.array([p.fill for p in path])
                roll = np.degrees([p.roll for p in path])
                self.assertTrue(np.all((el >= sampling.ELEVATION_DEG[0]) & (el <= sampling.ELEVATION_DEG[1])))
                if jitter:
                    self.assertTrue(np.all((fill >= sampling.FILL_RANGE[0]) & (fill <= sampling.FILL_RANGE[1])))
                    self.assertTrue(np.all(np.abs(roll) <= sampling.ROLL_MAX_DEG + 1e-9))
                else:
                    self.assertTrue(np.all(fill == sampling.FILL_FIXED) and np.all(roll == 0))
                # No frame jumps: at 30 fps a step of at most 1.5 degrees, and no kink (second differences small).
                self.assertLess(np.degrees(np.abs(np.diff(az))).max(), 1.5)
                self.assertLess(np.abs(np.diff(el)).max(), 1.0)
                self.assertLess(np.abs(np.diff(fill)).max(), 0.01)
                self.assertLess(np.abs(np.diff(roll)).max(), 0.5)
                self.assertLess(np.degrees(np.abs(np.diff(az, 2))).max(), 0.05)
                # It does move: over 20 s the camera goes some way round.
                self.assertGreater(np.degrees(abs(az[-1] - az[0])), 20)

    def test_deterministic_and_per_seed(self):
        self.assertEqual(sampling.camera_path(5, 50, 30, True), sampling.camera_path(5, 50, 30, True))
        self.assertEqual(sampling.camera_path(5, 50, 30, True)[:20], sampling.camera_path(5, 20, 30, True))
        self.assertNotEqual(sampling.camera_path(5, 50, 30, True), sampling.camera_path(6, 50, 30, True))

    def test_the_aim_follows_a_new_state_without_a_jump(self):
        a = sampling.Sphere(np.zeros(3), 0.1)
        b = sampling.Sphere(np.array([0.2, 0.0, 0.0]), 0.3)
        aims = sampling.follow([a] * 10 + [b] * 90, self.FPS)
        centres = np.array([s.center for s in aims])
        radii = np.array([s.radius for s in aims])
        np.testing.assert_array_equal(centres[:10], 0)
        self.assertLess(np.linalg.norm(np.diff(centres, axis=0), axis=1).max(), 0.2 / 15)
        self.assertLess(np.abs(np.diff(radii)).max(), 0.2 / 15)
        self.assertLess(abs(radii[-1] - 0.3), 0.2 * 0.01)  # within 1% after 3 s (5 time constants)
        self.assertTrue(np.all(np.diff(radii) >= 0))


def setUpModule():
    """A drawer build of one image per state, with asmc's own sequences (each state held for one frame), and a
    hand-written sequence beside them: the user at the start, an error made in it and repaired, then the first
    step."""
    global DRAWER
    DRAWER = None
    if not os.environ.get("ASMC"):
        return
    DRAWER = tempfile.TemporaryDirectory()
    build = Path(DRAWER.name) / "build"
    cmd = [os.environ["ASMC"], "build", str(REPO / "examples/drawer/drawer.asm"), "-o", str(build), "--samples", "1"]
    cmd += ["--sequences", "1", "--hold", "1..1"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        raise AssertionError(f"asmc build failed:\n{r.stderr}")
    build_id = json.loads((build / "render" / "jobs.jsonl").read_text().splitlines()[0])["build_id"]
    write(
        build / "render" / "hand.jsonl",
        header(build_id),
        sequence("seq-0000", 1234567890123, ("S0", 0, 2), ("E0", 42, 1), ("S0", 0, 1), ("S1", 1, 2)),
    )


def tearDownModule():
    if DRAWER is not None:
        DRAWER.cleanup()


def frames_of(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "frames").iterdir())}


@unittest.skipUnless(os.environ.get("ASMC"), "needs $ASMC (the asmc binary) to build the drawer")
@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class DrawerSequence(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.root = Path(cls.tmp.name)
        cls.seqs = Path(DRAWER.name) / "build" / "render" / "hand.jsonl"
        cls.build_id = json.loads(cls.seqs.read_text().splitlines()[0])["build_id"]
        cls.first = cls.render(cls.root / "a")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    @classmethod
    def render(cls, out: Path, *extra: str) -> subprocess.CompletedProcess:
        return cli("--sequences", str(cls.seqs), "--out", str(out), *SETTINGS, *extra, cwd=cls.root)

    def expected_truth(self, samples=2) -> dict:
        return {
            "format": "asmc-sequence-truth/1",
            "build_id": self.build_id,
            "sequence": "seq-0000",
            "seed": 1234567890123,
            "fps": 30,
            "frames": 6,
            "width": 64,
            "height": 64,
            "segments": [
                {"state": "S0", "class": 0, "first": 0, "frames": 2},
                {"state": "E0", "class": 42, "first": 2, "frames": 1},
                {"state": "S0", "class": 0, "first": 3, "frames": 1},
                {"state": "S1", "class": 1, "first": 4, "frames": 2},
            ],
            "settings": {
                "samples": samples,
                "shadows": False,
                "denoise": True,
                "adaptive_threshold": 0.0,
                "device": "cpu",
            },
        }

    def test_frames_and_truth(self):
        self.assertEqual(self.first.returncode, 0, self.first.stderr)
        folder = self.root / "a" / "seq-0000"
        frames = frames_of(folder)
        self.assertEqual(list(frames), [f"{i:06d}.png" for i in range(6)])
        self.assertTrue(all(b.startswith(b"\x89PNG") for b in frames.values()))
        self.assertEqual(len(set(frames.values())), 6)  # the camera moves: no two frames alike
        self.assertEqual(json.loads((folder / "truth.json").read_text()), self.expected_truth())
        self.assertEqual(sorted(p.name for p in (self.root / "a").iterdir()), ["asmc-build.json", "seq-0000"])
        self.assertIn("6/6 frames", self.first.stderr)
        self.assertIn("frames/s", self.first.stderr)

    def test_same_bytes_in_another_folder(self):
        r = self.render(self.root / "b", "--threads", "1")
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(frames_of(self.root / "b" / "seq-0000"), frames_of(self.root / "a" / "seq-0000"))
        truth = "seq-0000/truth.json"
        self.assertEqual((self.root / "b" / truth).read_bytes(), (self.root / "a" / truth).read_bytes())

    def test_rerun_skips_and_other_settings_render_again(self):
        out = self.root / "c"
        self.assertEqual(self.render(out).returncode, 0)
        stamps = {p: p.stat().st_mtime_ns for p in (out / "seq-0000" / "frames").iterdir()}
        r = self.render(out)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertIn("seq-0000: already done (6 frames)", r.stderr)
        self.assertIn("rendered 0 sequence(s), 0 frames (1 sequence(s) done before)", r.stderr)
        self.assertEqual({p: p.stat().st_mtime_ns for p in stamps}, stamps)
        # A frame gone: the sequence is rendered again.
        (out / "seq-0000" / "frames" / "000003.png").unlink()
        r = self.render(out)
        self.assertIn("rendered 1 sequence(s), 6 frames", r.stderr)
        self.assertEqual(frames_of(out / "seq-0000"), frames_of(self.root / "a" / "seq-0000"))
        # Other samples: rendered again, and said so in truth.json.
        r = cli("--sequences", str(self.seqs), "--out", str(out), "--size", "64x64", "--samples", "1", "--no-shadows")
        self.assertIn("rendered 1 sequence(s), 6 frames", r.stderr)
        self.assertEqual(json.loads((out / "seq-0000" / "truth.json").read_text()), self.expected_truth(samples=1))

    def test_folder_of_another_build_refused(self):
        out = self.root / "d"
        (out / "seq-0000").mkdir(parents=True)
        (out / "seq-0000" / "truth.json").write_text(json.dumps(dict(self.expected_truth(), build_id="c" * 64)))
        r = self.render(out)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(f"{out} holds sequences but no asmc-build.json saying which build they come from", r.stderr)
        (out / "asmc-build.json").write_text(json.dumps({"format": "asmc-dataset-stamp/1", "build_id": "c" * 64}))
        r = self.render(out)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(
            f"{out} holds the images of build cccccccccccc, and these jobs are of build {self.build_id[:12]}", r.stderr
        )
        self.assertFalse((out / "seq-0000" / "frames").exists())


if __name__ == "__main__":
    unittest.main()


@unittest.skipUnless(os.environ.get("ASMC"), "needs $ASMC (the asmc binary) to build the drawer")
@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class AsmcSequences(unittest.TestCase):
    """`asmc build --sequences` for real: its file read, cut down to four states by keep_classes, rendered."""

    KEEP = {0, 1, 42, 43}  # S0, S1, E0, E1

    def test_render_a_subset_of_asmc_sequences(self):
        render_dir = Path(DRAWER.name) / "build" / "render"
        jobs_id = json.loads((render_dir / "jobs.jsonl").read_text().splitlines()[0])["build_id"]
        head, everything = read_sequences(render_dir / "sequences.jsonl")
        self.assertEqual((head.build_id, head.fps), (jobs_id, 30))
        self.assertTrue(all(s.frames == 1 for q in everything for s in q.segments))  # --hold 1..1
        kept_path = render_dir / "kept.jsonl"
        frames = keep_classes(render_dir / "sequences.jsonl", kept_path, self.KEEP)
        _, kept = read_sequences(kept_path)
        self.assertEqual(frames, sum(q.frames for q in kept))
        self.assertGreater(len(kept), 0)
        for q in kept:
            original = next(o for o in everything if o.name == q.name)
            self.assertEqual(q.segments, kept_segments(original.segments, self.KEEP))
            self.assertTrue({s.cls for s in q.segments} <= self.KEEP)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "seqs"
            r = cli("--sequences", str(kept_path), "--out", str(out), *SETTINGS)  # --jobs: jobs.jsonl beside it
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertEqual(
                sorted(p.name for p in out.iterdir()), sorted(["asmc-build.json", *(q.name for q in kept)])
            )
            for q in kept:
                truth = json.loads((out / q.name / "truth.json").read_text())
                self.assertEqual((truth["build_id"], truth["frames"], truth["seed"]), (jobs_id, q.frames, q.seed))
                firsts = [sum(s.frames for s in q.segments[:i]) for i in range(len(q.segments))]
                self.assertEqual(
                    truth["segments"],
                    [
                        {"state": s.state, "class": s.cls, "first": f, "frames": s.frames}
                        for s, f in zip(q.segments, firsts)
                    ],
                )
                self.assertEqual(list(frames_of(out / q.name)), [f"{i:06d}.png" for i in range(q.frames)])
