"""`asmc-render --ray` and the Slurm template against the plain run, on six 64x64 images of a real drawer build.

`$ASMC build` makes the drawer's jobs with three images per state; two states of it (six images, two scenes) are
rendered once plainly, then on a local Ray cluster of 2 workers in chunks of 2, then by the Slurm template's
body for each task of an array of 3. Each must give the plain run's files: the same labels, and the same image
bytes, since Cycles on the CPU draws each pixel's samples from the seed alone, whatever the number of threads
or processes (the plain run uses both cores, a Ray task one). A Ray worker killed in the middle of its chunk is
retried and the retry skips the images done before; with --retries 0 the run fails with one line naming the
task's images. Needs the render venv (render/setup.sh, with the `ray` extra) and $ASMC, as in CI.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

from test_render import RUN_WITHOUT, have_blender, write_many

from asmc_render import cluster
from asmc_render.deps import RAY_INSTALL
from asmc_render.jobs import iter_jobs, keep_classes

REPO = Path(__file__).resolve().parents[2]
SLURM = REPO / "tools" / "render" / "slurm.sbatch"
# Fields of a report entry that measure time, the only ones two runs of the same jobs may differ in.
TIMES = ("seconds", "render_s", "prescreen_s", "timing")
SETTINGS = ["--size", "64x64", "--samples", "4", "--no-shadows"]


def have_ray() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def renderer(jobs: Path, out: Path, *extra: str) -> list[str]:
    asmc = str(Path(os.environ["ASMC"]).resolve())
    return [sys.executable, "-m", "asmc_render", "--jobs", str(jobs), "--out", str(out), "--asmc", asmc, *extra]


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)


def dataset_files(out: Path) -> dict[str, bytes]:
    files = [p for d in ("images", "labels") for p in (out / d).rglob("*") if p.is_file()]
    return {str(p.relative_to(out)): p.read_bytes() for p in files}


def entries(report: dict) -> dict:
    return {
        key: [{k: v for k, v in e.items() if k not in TIMES} for e in report[key]] for key in ("rendered", "dropped")
    }


def descendants(pid: int) -> list[int]:
    """The processes below `pid`: a local Ray cluster's are the renderer's children and theirs."""
    parent = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:
            continue
        parent[int(stat.parent.name)] = int(fields[1])
    below, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        below += kids
        todo += kids
    return below


def kill_a_rendering_task(proc: subprocess.Popen, out: Path) -> None:
    """SIGKILL the Ray worker rendering a chunk once the chunk's first image is done, as a crashed node would."""
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if any((out / "done").rglob("*.json")):
            for pid in descendants(proc.pid):
                try:
                    title = Path(f"/proc/{pid}/cmdline").read_bytes()
                except OSError:
                    continue
                if title.startswith(b"ray::_render_chunk"):
                    os.kill(pid, signal.SIGKILL)
                    return
        time.sleep(0.02)
    raise AssertionError("no Ray task was seen rendering")


class PureTests(unittest.TestCase):
    def test_chunks_keep_file_order_and_send_a_scene_once(self):
        with tempfile.TemporaryDirectory() as d:
            build = Path(d) / "build"
            images = write_many(build, 2, 3)
            jobs = list(iter_jobs(build / "render" / "jobs.jsonl", build))
            got = list(cluster.chunks(jobs, 4))
            names = [i[0] for i in images]
            self.assertEqual([[j.job for j in c] for c in got], [names[:4], names[4:]])
            sent = pickle.loads(pickle.dumps(got[0]))
            self.assertIs(sent[0].scene, sent[2].scene, "one scene object for a state's images in a chunk")

    def test_progress_line(self):
        bar = cluster.ProgressBar(40, stream=io.StringIO())
        self.assertEqual(
            bar.line(10, 5.0),
            "asmc-render: [#######-----------------------] 10/40 images, 2.00 images/s, ETA 0:15",
        )
        self.assertTrue(bar.line(0, 0.0).endswith("0/40 images, 0.00 images/s, ETA ?"))

    def test_threads_per_task(self):
        from asmc_render.pipeline import Options

        local = cluster.RayOptions(address=None, workers=2, chunk=1, retries=0)
        remote = cluster.RayOptions(address="head:6379", workers=1, chunk=1, retries=0)
        self.assertEqual(cluster.task_threads(Options(out=Path("."), threads=3), local), 3)
        self.assertEqual(cluster.task_threads(Options(out=Path(".")), local), max(1, (os.cpu_count() or 1) // 2))
        self.assertEqual(cluster.task_threads(Options(out=Path(".")), remote), 1)


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


BUILD: tempfile.TemporaryDirectory | None = None


def setUpModule():
    """A drawer build with three images per state, and a jobs file of two of its states beside its own."""
    global BUILD
    if not os.environ.get("ASMC"):
        return
    BUILD = tempfile.TemporaryDirectory()
    build = Path(BUILD.name) / "build"
    r = run([os.environ["ASMC"], "build", str(REPO / "examples/drawer/drawer.asm"), "-o", str(build), "--samples", "3"])
    if r.returncode != 0:
        raise AssertionError(f"asmc build failed:\n{r.stderr}")
    # Two states of three images: chunks of 2 hold images of one state and of both.
    keep_classes(build / "render" / "jobs.jsonl", build / "render" / "small.jsonl", {0, 40})


def tearDownModule():
    if BUILD is not None:
        BUILD.cleanup()


class DrawerBuild(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.jobs = Path(BUILD.name) / "build" / "render" / "small.jsonl"

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()


@unittest.skipUnless(os.environ.get("ASMC"), "needs $ASMC (the asmc binary) to build the drawer")
class CliTests(DrawerBuild):
    def test_ray_options_need_ray(self):
        r = run(renderer(self.jobs, Path(self.tmp.name) / "x", "--chunk", "4"))
        self.assertEqual(r.returncode, 2)
        self.assertIn("need --ray", r.stderr)

    def test_without_ray_installed_one_line_and_status_3(self):
        out = Path(self.tmp.name)
        r = run([sys.executable, RUN_WITHOUT, "ray", *renderer(self.jobs, out / "x", *SETTINGS, "--limit", "1")[1:]])
        self.assertEqual(r.returncode, 0, r.stderr)  # the plain run needs no Ray
        r = run([sys.executable, RUN_WITHOUT, "ray", *renderer(self.jobs, out / "y", "--ray")[1:]])
        self.assertEqual(r.returncode, 3, r.stderr)
        self.assertEqual(r.stderr.splitlines()[-1], f"asmc-render: error: ray is not installed ({RAY_INSTALL})")

    def test_unreachable_cluster_one_line_in_seconds(self):
        address = f"127.0.0.1:{closed_port()}"
        t = time.monotonic()
        r = run(renderer(self.jobs, Path(self.tmp.name) / "z", "--ray", address))
        self.assertLess(time.monotonic() - t, 60)
        self.assertEqual(r.returncode, 1, r.stderr)
        last = r.stderr.splitlines()[-1]
        self.assertRegex(last, rf"^asmc-render: error: cannot reach the Ray cluster at {address}: ")
        self.assertNotIn("Traceback", r.stderr)


@unittest.skipUnless(os.environ.get("ASMC"), "needs $ASMC (the asmc binary) to build the drawer")
@unittest.skipUnless((have_blender() and have_ray()) or os.environ.get("CI"), "bpy or ray not installed")
class RayTests(DrawerBuild):
    """The plain run, then the others against it."""

    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        root = Path(cls.tmp.name)
        cls.plain, cls.ray = root / "plain", root / "ray"
        for out, extra in ((cls.plain, []), (cls.ray, ["--ray", "--ray-workers", "2", "--chunk", "2"])):
            r = run(renderer(cls.jobs, out, *SETTINGS, *extra))
            if r.returncode != 0:
                raise AssertionError(f"renderer {extra} failed ({r.returncode}):\n{r.stderr}")
            if extra:
                cls.ray_stderr = r.stderr
                # Read now: the rerun test rewrites it.
                cls.ray_report = json.loads((out / "render_report.json").read_text())
        cls.expected = dataset_files(cls.plain)
        cls.report = json.loads((cls.plain / "render_report.json").read_text())

    def test_ray_run_equals_the_plain_run(self):
        self.assertEqual(len(self.report["rendered"]), 6, "every image kept: a test of equal files, not of drops")
        got = dataset_files(self.ray)
        self.assertEqual(sorted(got), sorted(self.expected))
        for name, data in self.expected.items():
            self.assertEqual(got[name], data, f"{name} differs from the plain run's")
        report = self.ray_report
        self.assertEqual(report.keys(), self.report.keys())
        self.assertEqual(entries(report), entries(self.report), "the same entries, in file order")
        same = {k: v for k, v in report.items() if k not in ("rendered", "dropped", "timing", "jobs_file")}
        self.assertEqual(same, {k: self.report[k] for k in same})

    def test_progress_line_counts_to_the_end(self):
        self.assertIn("asmc-render: [##############################] 6/6 images", self.ray_stderr)
        self.assertRegex(self.ray_stderr, r"6/6 images, \d+\.\d\d images/s, ETA 0:00")

    def test_a_ray_rerun_renders_nothing(self):
        files = [p for p in self.ray.rglob("*") if p.is_file() and not p.name.startswith("render_report")]
        before = {p: p.stat().st_mtime_ns for p in files}
        r = run(renderer(self.jobs, self.ray, *SETTINGS, "--ray", "--ray-workers", "2", "--chunk", "2"))
        self.assertEqual(r.returncode, 0, r.stderr)
        report = json.loads((self.ray / "render_report.json").read_text())
        self.assertEqual((report["jobs_resumed"], report["jobs_done"]), (6, 6))
        self.assertEqual({p: p.stat().st_mtime_ns for p in files}, before)

    def kill_one(self, out: Path, *extra: str) -> tuple[int, str]:
        """A Ray run of all six images as one task, whose worker is killed after its first image."""
        cmd = renderer(self.jobs, out, *SETTINGS, "--ray", "--ray-workers", "2", "--chunk", "6", *extra)
        with open(out.with_suffix(".log"), "w+") as log:
            proc = subprocess.Popen(cmd, stdout=log, stderr=log, text=True)
            try:
                kill_a_rendering_task(proc, out)
                rc = proc.wait(timeout=300)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
            log.seek(0)
            return rc, log.read()

    def test_a_killed_task_is_retried_and_skips_its_done_images(self):
        out = Path(self.tmp.name) / "killed"
        rc, stderr = self.kill_one(out)
        self.assertEqual(rc, 0, stderr)
        report = json.loads((out / "render_report.json").read_text())
        self.assertEqual(report["jobs_done"], 6)
        # The retry found the images done before the kill: at least the first, not all six.
        self.assertGreaterEqual(report["jobs_resumed"], 1)
        self.assertLess(report["jobs_resumed"], 6)
        self.assertEqual(dataset_files(out), self.expected)
        self.assertEqual(list(out.rglob("*.tmp")), [])

    def test_a_task_failed_past_its_retries_names_its_images(self):
        out = Path(self.tmp.name) / "failed"
        rc, stderr = self.kill_one(out, "--retries", "0")
        self.assertEqual(rc, 1, stderr)
        last = stderr.splitlines()[-1]
        self.assertRegex(last, r"^asmc-render: error: the task of 6 image\(s\) S0-0000 \.\. S40-0002 failed after 0 ")
        self.assertIn("a rerun renders only the images not done", last)
        self.assertNotIn("Traceback", stderr)

    def test_slurm_array_tasks_make_the_plain_dataset(self):
        out = Path(self.tmp.name) / "slurm"
        for task in range(3):
            env = dict(
                os.environ,
                SLURM_ARRAY_TASK_ID=str(10 + task),
                SLURM_ARRAY_TASK_MIN="10",
                SLURM_ARRAY_TASK_COUNT="3",
                SLURM_CPUS_PER_TASK="1",
                JOBS=str(self.jobs),
                OUT=str(out),
                RENDER=f"{sys.executable} -m asmc_render",
            )
            r = run(["bash", str(SLURM), *SETTINGS], env=env)
            self.assertEqual(r.returncode, 0, r.stderr)
            self.assertIn(f"(shard {task}/3)", r.stderr)
        self.assertEqual(dataset_files(out), self.expected)
        reports = sorted(p.name for p in out.glob("render_report*"))
        self.assertEqual(reports, [f"render_report-{i}-of-3.json" for i in range(3)])


if __name__ == "__main__":
    unittest.main()
