"""`asmc-render --ray [ADDRESS]`: the images as Ray tasks, one per chunk, on a cluster or on this machine.

The driver (this process) streams the jobs file and keeps at most `IN_FLIGHT_PER_WORKER` chunks per worker
submitted, so it holds those chunks, not the file. A chunk is a list of consecutive jobs: its images share
their state's scene object, which pickle sends once per chunk, not once per image. Each task renders its chunk
with `pipeline.render_each` in a Ray worker, so it writes the files and done records the plain run writes. A
task whose worker dies or that raises is run again (`retries`); the new try skips, by their done records, the
images an earlier try finished. The driver puts the tasks' entries back in file order: the report is the plain
run's, at the same path.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import logging
import os
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

from . import pipeline
from .jobs import Job
from .report import ReportWriter, Tally

# Two chunks per worker: one rendering, one queued, so a worker never waits for the driver.
IN_FLIGHT_PER_WORKER = 2
# A progress line at most this often when stderr is not a terminal (a log).
LOG_EVERY_S = 10.0
# The driver asks the progress actor, redraws the bar and rewrites the report at most this often.
POLL_S = 1.0
CONNECT_TIMEOUT_S = 5.0
AUTH_HINT = (
    " (if the cluster uses token authentication: RAY_AUTH_MODE=token, the token in ~/.ray/auth_token or RAY_AUTH_TOKEN)"
)
# The local cluster's shared-memory object store: chunks of job records, not images, go through it.
LOCAL_OBJECT_STORE_BYTES = 128 * 2**20


class ClusterError(RuntimeError):
    """A cluster that cannot be reached or a task that failed past its retries; the message is one line."""


@dataclasses.dataclass(frozen=True)
class RayOptions:
    address: str | None  # None: start a local cluster
    workers: int  # local cluster: how many tasks render at once
    chunk: int  # images per task
    retries: int  # tries of a task after its first


def chunks(jobs: Iterable[Job], size: int) -> Iterator[list[Job]]:
    it = iter(jobs)
    while chunk := list(itertools.islice(it, size)):
        yield chunk


def check_reachable(address: str) -> None:
    """Fail in seconds, not Ray's minutes of retrying, when nothing listens at HOST:PORT (or ray://HOST:PORT)."""
    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ClusterError(
            f"--ray {address}: want HOST:PORT of the head node (its GCS port, 6379 unless changed), "
            "ray://HOST:PORT (Ray Client, 10001), or auto"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise ClusterError(f"cannot reach the Ray cluster at {address}: {e.strerror or e}") from None


def task_threads(opts: pipeline.Options, ray_opts: RayOptions) -> int:
    """Blender's threads in each task, which is also how many CPUs of Ray's the task holds.

    --threads wins; else a local cluster splits this machine's cores between its workers, and on a cluster,
    whose nodes' cores the driver does not know, each task takes one CPU (Ray runs as many as a node has).
    """
    if opts.threads:
        return opts.threads
    if ray_opts.address is None:
        return max(1, (os.cpu_count() or 1) // ray_opts.workers)
    return 1


def _render_chunk(chunk: list[Job], opts: pipeline.Options, build_id: str, progress, index: int) -> list:
    done = []
    for n, (_, entry, resumed) in enumerate(pipeline.render_each(chunk, opts, build_id), start=1):
        done.append((entry, resumed))
        progress.set.remote(index, n)
    return done


class _Progress:
    """Images done per chunk, as the tasks say: a retried chunk counts again from 0, so none is counted twice."""

    def __init__(self) -> None:
        self.done: dict[int, int] = {}

    def set(self, chunk: int, n: int) -> None:
        self.done[chunk] = n

    def total(self) -> int:
        return sum(self.done.values())


class ProgressBar:
    """done/total, images (or `unit`) per second and the ETA on one line of stderr: redrawn on a terminal, every
    LOG_EVERY_S in a log."""

    WIDTH = 30

    def __init__(self, total: int, stream=None, unit: str = "images") -> None:
        self.total = total
        self.unit = unit
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.monotonic()
        self.last_log = -LOG_EVERY_S
        self.shown = -1

    def line(self, done: int, elapsed: float) -> str:
        filled = self.WIDTH * done // self.total if self.total else self.WIDTH
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = f"{_clock((self.total - done) / rate)}" if rate > 0 else "?"
        bar = "#" * filled + "-" * (self.WIDTH - filled)
        return f"asmc-render: [{bar}] {done}/{self.total} {self.unit}, {rate:.2f} {self.unit}/s, ETA {eta}"

    def show(self, done: int, final: bool = False) -> None:
        now = time.monotonic()
        if not final and (done == self.shown or (not self.tty and now - self.last_log < LOG_EVERY_S)):
            return
        self.shown, self.last_log = done, now
        text = self.line(done, now - self.t0)
        if self.tty:
            self.stream.write("\r" + text + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02}:{s % 60:02}" if s >= 3600 else f"{s // 60}:{s % 60:02}"


def _why(error: Exception) -> str:
    """A failed task's cause in one line: the exception the task raised, else Ray's first line (a dead worker)."""
    cause = getattr(error, "cause", None)
    if isinstance(cause, Exception) and type(cause).__module__.split(".")[0] != "ray":
        return f"{type(cause).__name__}: {cause}".splitlines()[0]
    return next((line.strip() for line in str(error).splitlines() if line.strip()), type(error).__name__)


def _images_done(ray, progress, finished: int, planned: int) -> int:
    """The finished chunks' images, and those the running tasks have told the progress actor of."""
    try:
        return min(planned, max(finished, ray.get(progress.total.remote(), timeout=POLL_S)))
    except ray.exceptions.RayError:
        # A lost actor costs the bar its in-chunk steps, not the run.
        return finished


def _connect(ray, ray_opts: RayOptions, cpus_per_task: int) -> None:
    quiet = {"logging_level": logging.ERROR, "include_dashboard": False}
    # A renderer that downloads nothing does not report its use either; RAY_USAGE_STATS_ENABLED=1 still does.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    if ray_opts.address is None:
        try:
            # "local": a new cluster even where another run's, or `ray start`'s, is already up on this machine
            # (without an address Ray would join that one).
            ray.init(
                address="local",
                num_cpus=ray_opts.workers * cpus_per_task,
                object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                **quiet,
            )
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise ClusterError(f"cannot start a local Ray cluster: {_why(e)}") from None
        return
    check_reachable(ray_opts.address)
    try:
        ray.init(address=ray_opts.address, **quiet)
    except (ConnectionError, RuntimeError, TimeoutError) as e:
        # `ray start` turns on token authentication, and Ray reads the token for an explicit address only when
        # told to: a reachable head that refuses the driver is most often that.
        hint = "" if os.environ.get("RAY_AUTH_MODE") else AUTH_HINT
        raise ClusterError(f"cannot join the Ray cluster at {ray_opts.address}: {_why(e)}{hint}") from None


def run(
    jobs: Iterable[Job],
    planned: int,
    opts: pipeline.Options,
    meta: dict,
    report_path: Path,
    build_id: str,
    ray_opts: RayOptions,
) -> dict:
    """`pipeline.run` with the chunks of `jobs` rendered by Ray tasks; the same files and report."""
    import ray

    bpy = pipeline.import_bpy()
    threads = task_threads(opts, ray_opts)
    # A worker's folder is not the driver's: it gets the paths it writes to and runs as absolute ones (a bare
    # command name stays one, for the worker's PATH).
    asmc = opts.asmc.resolve() if opts.asmc is not None and len(opts.asmc.parts) > 1 else opts.asmc
    opts = dataclasses.replace(opts, threads=threads, out=opts.out.resolve(), asmc=asmc)
    t0 = time.monotonic()
    _connect(ray, ray_opts, threads)
    with contextlib.ExitStack() as stack:
        stack.callback(ray.shutdown)
        task = ray.remote(_render_chunk).options(num_cpus=threads, max_retries=ray_opts.retries, retry_exceptions=True)
        progress = ray.remote(num_cpus=0)(_Progress).remote()
        if ray_opts.address is None:
            workers = ray_opts.workers
        else:
            workers = max(1, int(ray.cluster_resources().get("CPU", 0)) // threads)
        print(
            f"asmc-render: Ray {'local cluster' if ray_opts.address is None else ray_opts.address}: "
            f"{workers} task(s) at once, {ray_opts.chunk} image(s) each, {threads} Blender thread(s) per task",
            file=sys.stderr,
        )
        head = pipeline.report_head(opts, meta, bpy.app.version_string)
        spool = stack.enter_context(tempfile.TemporaryDirectory(prefix="asmc-render-report-"))
        tally = stack.enter_context(Tally(Path(spool)))
        # Chunks that finished before one ahead of them in the file: the report takes entries in file order.
        waiting: dict[int, list] = {}
        next_chunk = 0

        def take_in_order() -> None:
            nonlocal next_chunk
            while next_chunk in waiting:
                for entry, resumed in waiting.pop(next_chunk):
                    tally.add(entry, resumed)
                next_chunk += 1

        def report() -> dict:
            return tally.report(head, time.monotonic() - t0, planned)

        bar = ProgressBar(planned)
        pending: dict = {}
        source = enumerate(chunks(jobs, ray_opts.chunk))
        writer = ReportWriter(report_path)
        while True:
            while len(pending) < IN_FLIGHT_PER_WORKER * workers and (nxt := next(source, None)) is not None:
                i, chunk = nxt
                pending[task.remote(chunk, opts, build_id, progress, i)] = (i, chunk)
            if not pending:
                break
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=POLL_S)
            for ref in ready:
                i, chunk = pending.pop(ref)
                try:
                    waiting[i] = ray.get(ref)
                except ray.exceptions.RayError as e:
                    writer.write(report())
                    names = chunk[0].job if len(chunk) == 1 else f"{chunk[0].job} .. {chunk[-1].job}"
                    raise ClusterError(
                        f"the task of {len(chunk)} image(s) {names} failed after {ray_opts.retries} "
                        f"retries: {_why(e)} (a rerun renders only the images not done)"
                    ) from None
            take_in_order()
            bar.show(_images_done(ray, progress, len(tally) + sum(len(r) for r in waiting.values()), planned))
            writer.maybe(report)
        bar.show(len(tally), final=True)
        final = report()
        writer.write(final)
        return pipeline.totals(final)
