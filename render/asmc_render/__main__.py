"""asmc-render (or python -m asmc_render) --jobs BUILD/render/jobs.jsonl --out dataset/ [--shard I/N] [--ray] ...

or --sequences BUILD/render/sequences.jsonl --out SEQDIR: the frames of synthetic sequences."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .deps import EXIT_MISSING_DEPENDENCY, RAY_INSTALL, missing_dependency
from .jobs import JobError, count_images, default_build_dir, iter_jobs, parse_shard, parse_size, read_header
from .sequences import default_jobs

EPILOG = (
    "Exit status: 0 done (dropped frames included), 1 rendering failed, 2 usage error or bad jobs or sequences file, "
    f"{EXIT_MISSING_DEPENDENCY} bpy, OpenEXR or numpy is missing or cannot be imported (ray, with --ray). "
    "On a cluster: --ray ADDRESS (Ray), or one --shard per Slurm array task (tools/render/slurm.sbatch)."
)

# --ray: a task of 32 images amortises its start (a few seconds: a Blender scene, the pre-screen's asmc) over
# minutes of rendering, and a retry re-renders at most the one image its worker was on.
CHUNK = 32
RETRIES = 3
DRAWS = 50
MAX_RENDERS = 3
# What the image run has and a sequence does not: a sequence is rendered whole, in this process, every frame kept.
NOT_FOR_SEQUENCES = (
    "--shard",
    "--limit",
    "--ray and its options",
    "--report",
    "--masks",
    "the pre-screen and its re-draws (--prescreen, --draws, --max-renders)",
    "--scene-per-image",
)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="asmc-render",
        description="Render asmc render jobs (render/jobs.jsonl) into a YOLO dataset with Blender Cycles on the CPU, "
        "or with --sequences the frames of synthetic sequences (render/sequences.jsonl).",
        epilog=EPILOG,
    )
    p.add_argument(
        "--jobs",
        type=Path,
        help="jobs file written by `asmc build` (BUILD/render/jobs.jsonl), or a shard of it; with --sequences, "
        "the jobs.jsonl beside the sequences file by default",
    )
    p.add_argument(
        "--sequences",
        type=Path,
        metavar="FILE",
        help="render the sequences of FILE (BUILD/render/sequences.jsonl, from asmc build --sequences N) instead "
        "of the jobs' images: OUT/SEQ/frames/NNNNNN.png and OUT/SEQ/truth.json per sequence, every frame kept. "
        f"--size, --samples, --shadows, --threads, --build-dir, --verbose, --denoise, --adaptive-threshold and "
        f"--device apply; {', '.join(NOT_FOR_SEQUENCES)} do not",
    )
    p.add_argument(
        "--out",
        required=True,
        type=Path,
        help="dataset folder: images/SPLIT/JOB.png, labels/SPLIT/JOB.txt, done/SPLIT/JOB.json, render_report.json; "
        "a rerun into it skips the jobs already done with the same build, seed and settings "
        "(with --sequences: the folder of the sequences)",
    )
    p.add_argument(
        "--build-dir",
        type=Path,
        help="folder the job's mesh and background paths are relative to (default: the folder above render/)",
    )
    p.add_argument(
        "--shard", help="I/N: render only the images whose 0-based index in the file is I modulo N (0 <= I < N)"
    )
    p.add_argument("--limit", type=int, help="render at most K jobs (after sharding)")
    p.add_argument(
        "--size",
        help="WxH: render at this size, not the jobs' image size (smoke tests); min_visible_px scales with the area",
    )
    p.add_argument("--samples", type=int, default=2, help="Cycles samples per pixel (default 2; see --denoise)")
    p.add_argument("--threads", type=int, default=0, help="Cycles CPU threads (default 0: all cores)")
    p.add_argument(
        "--report",
        type=Path,
        help="report path (default OUT/render_report.json, or render_report-I-of-N.json with --shard)",
    )
    p.add_argument(
        "--shadows",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="cast the parts' shadows onto the background (default; --no-shadows renders about 4x faster)",
    )
    p.add_argument(
        "--masks",
        action="store_true",
        help="also write each kept frame's object-index pass as masks/SPLIT/JOB.png (ids in the report's pass_index)",
    )
    p.add_argument(
        "--asmc",
        type=Path,
        help="the asmc binary whose rasteriser pre-screens each viewpoint (default: $ASMC, else asmc on the PATH)",
    )
    p.add_argument(
        "--prescreen",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="draw each viewpoint's object ids with `asmc visibility` first and re-draw it, without rendering, "
        "while the newest part shows fewer than min_visible_px (default; --no-prescreen renders every draw)",
    )
    p.add_argument(
        "--draws",
        type=int,
        help=f"viewpoints tried per image before it is dropped and reported short (default {DRAWS}; "
        "pre-screened ones cost milliseconds)",
    )
    p.add_argument(
        "--max-renders",
        type=int,
        help="of those, at most this many rendered by Cycles: a render the Blender check drops is re-drawn "
        f"(default {MAX_RENDERS})",
    )
    p.add_argument("--verbose", action="store_true", help="let Blender's own log through to stdout")
    ray = p.add_argument_group(
        "Ray",
        "--ray renders the images as Ray tasks, one per --chunk images, in Ray's worker processes: every node "
        "needs this venv, and --out, --jobs and the build's meshes at the same paths (a shared file system). "
        "A task that fails is tried again and skips the images done before; the report is the plain run's.",
    )
    ray.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="HOST:PORT of a running cluster's head (ray start --head; its GCS port, 6379 by default), "
        "ray://HOST:PORT (Ray Client), or auto; without ADDRESS, start a local cluster of --ray-workers",
    )
    ray.add_argument(
        "--ray-workers",
        type=int,
        metavar="N",
        help="local cluster: tasks that render at once (default: one per core), each with cores/N Blender "
        "threads unless --threads says",
    )
    ray.add_argument("--chunk", type=int, metavar="N", help=f"images per Ray task (default {CHUNK})")
    ray.add_argument(
        "--retries",
        type=int,
        metavar="R",
        help=f"times a task is run again after its worker died or it raised (default {RETRIES})",
    )
    # Issue 24: cheaper pixels at the same labels (render/README.md, "Quality and cost").
    p.add_argument(
        "--denoise",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="OpenImageDenoise on the colour pass (default; the object-index pass the labels come from is not touched)",
    )
    p.add_argument(
        "--adaptive-threshold",
        type=float,
        default=0.0,
        metavar="X",
        help="Cycles adaptive sampling: a pixel stops at this noise level, --samples is the most (default 0: off)",
    )
    p.add_argument(
        "--device",
        choices=("cpu", "cuda", "optix"),
        default="cpu",
        help="Cycles compute device (default cpu; cuda/optix fail if Blender finds no such GPU)",
    )
    # Issue 18: the renderer as it was, one Blender scene per image: the reference its throughput is measured by.
    p.add_argument(
        "--scene-per-image",
        action="store_true",
        help="set Blender up anew for every image instead of reusing one scene "
        "(slower; the reference of benches/render_throughput.sh)",
    )
    a = p.parse_args(argv)
    if a.sequences is not None:
        given = [
            flag
            for flag, value in (
                ("--shard", a.shard),
                ("--limit", a.limit),
                ("--ray", a.ray),
                ("--ray-workers", a.ray_workers),
                ("--chunk", a.chunk),
                ("--retries", a.retries),
                ("--report", a.report),
                ("--masks", a.masks or None),
                ("--prescreen/--no-prescreen", a.prescreen),
                ("--draws", a.draws),
                ("--max-renders", a.max_renders),
                ("--scene-per-image", a.scene_per_image or None),
            )
            if value is not None
        ]
        if given:
            p.error(
                f"{', '.join(given)}: not for --sequences (every frame of a sequence is rendered and kept, "
                "in this process; a sequence is what a camera sees)"
            )
        a.jobs = a.jobs or default_jobs(a.sequences)
    elif a.jobs is None:
        p.error("the following arguments are required: --jobs (or --sequences)")
    a.prescreen = True if a.prescreen is None else a.prescreen
    a.draws = DRAWS if a.draws is None else a.draws
    a.max_renders = MAX_RENDERS if a.max_renders is None else a.max_renders
    if a.adaptive_threshold < 0:
        p.error("--adaptive-threshold must be >= 0 (0: off)")
    if a.samples < 1:
        p.error("--samples must be at least 1")
    if a.limit is not None and a.limit < 0:
        p.error("--limit must be >= 0")
    if a.threads < 0:
        p.error("--threads must be >= 0")
    if a.draws < 1 or a.max_renders < 1:
        p.error("--draws and --max-renders must be at least 1")
    if a.ray is None and (a.ray_workers, a.chunk, a.retries) != (None, None, None):
        p.error("--ray-workers, --chunk and --retries need --ray")
    if a.ray and a.ray_workers is not None:
        p.error("--ray-workers sizes the local cluster: with --ray ADDRESS the cluster has its own workers")
    a.chunk = CHUNK if a.chunk is None else a.chunk
    a.retries = RETRIES if a.retries is None else a.retries
    if a.chunk < 1 or a.retries < 0 or (a.ray_workers is not None and a.ray_workers < 1):
        p.error("--chunk and --ray-workers must be at least 1, --retries at least 0")
    try:
        a.shard = parse_shard(a.shard) if a.shard else None
        a.size = parse_size(a.size) if a.size else None
    except ValueError as e:
        p.error(str(e))
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    if a.sequences is not None:
        return render_sequences(a)
    if not a.jobs.is_file():
        print(f"asmc-render: error: jobs file not found: {a.jobs}", file=sys.stderr)
        return 2
    build_dir = a.build_dir or default_build_dir(a.jobs)
    try:
        # The header and the number of images only: the images themselves are
        # read as they are rendered, so memory stays that of one scene.
        header = read_header(a.jobs)
        planned = count_images(a.jobs, a.shard, a.limit)
    except JobError as e:
        print(f"asmc-render: error: {a.jobs}: {e}", file=sys.stderr)
        return 2
    except (OSError, UnicodeDecodeError) as e:
        print(f"asmc-render: error: cannot read {a.jobs}: {e}", file=sys.stderr)
        return 2

    missing = missing_dependency() or (a.ray is not None and missing_dependency(("ray",), RAY_INSTALL))
    if missing:
        print(f"asmc-render: error: {missing}", file=sys.stderr)
        return EXIT_MISSING_DEPENDENCY
    from .pipeline import Options
    from .prescreen import find_asmc
    from .stamp import claim

    asmc = find_asmc(a.asmc) if a.prescreen else None
    if a.prescreen and asmc is None:
        print(
            "asmc-render: error: the pre-screen needs the asmc binary: pass --asmc PATH, set ASMC, put asmc on the "
            "PATH, or render every draw with --no-prescreen",
            file=sys.stderr,
        )
        return 2

    if a.report:
        report_path = a.report
    elif a.shard:
        report_path = a.out / f"render_report-{a.shard[0]}-of-{a.shard[1]}.json"
    else:
        report_path = a.out / "render_report.json"
    meta = {
        "jobs_file": str(a.jobs),
        "build_id": header.build_id,
        "build_dir": str(build_dir),
        "shard": f"{a.shard[0]}/{a.shard[1]}" if a.shard else None,
        "limit": a.limit,
        "size": f"{a.size[0]}x{a.size[1]}" if a.size else None,
    }
    shard = f" (shard {meta['shard']})" if a.shard else ""
    print(f"asmc-render: {planned} job(s){shard} from {a.jobs} → {a.out}", file=sys.stderr)
    # Ray's workers run in folders of their own: they get the meshes' paths as absolute ones.
    mesh_root = build_dir.resolve() if a.ray is not None else build_dir
    jobs = iter_jobs(a.jobs, mesh_root, a.shard, a.limit, a.size)
    opts = Options(
        out=a.out,
        samples=a.samples,
        threads=a.threads,
        quiet=not a.verbose,
        shadows=a.shadows,
        masks=a.masks,
        asmc=asmc,
        draws=a.draws,
        max_renders=a.max_renders,
        scene_per_image=a.scene_per_image,
    )
    opts = settle(a, opts, header.build_id, claim)
    if isinstance(opts, int):
        return opts
    try:
        report = render(a, jobs, planned, opts, meta, report_path, header.build_id)
    except JobError as e:
        print(f"asmc-render: error: {a.jobs}: {e}", file=sys.stderr)
        return 2
    except (OSError, RuntimeError, UnicodeDecodeError) as e:
        # RuntimeError includes cluster.ClusterError: an unreachable cluster, a task failed past its retries.
        print(f"asmc-render: error: {e}", file=sys.stderr)
        return 1
    print(
        f"asmc-render: rendered {report['rendered']}, dropped {report['dropped']} "
        f"({report['jobs_resumed']} done before) in {report['timing']['total_s']:.1f}s; report {report_path}",
        file=sys.stderr,
    )
    for split, n in sorted(report["splits"].items()):
        print(f"  {split}: {n['rendered']} rendered, {n['dropped']} dropped", file=sys.stderr)
    for reason, n in sorted(report["drop_reasons"].items()):
        print(f"  dropped as {reason}: {n}", file=sys.stderr)
    if report["prescreen"]:
        print(f"  pre-screen: {report['draws_screened_out']} hidden viewpoint(s) re-drawn unrendered", file=sys.stderr)
    if report["renders_dropped"]:
        print(
            f"  Cycles renders dropped after all: {report['renders_dropped']} of {report['renders']}",
            file=sys.stderr,
        )
    for state, s in report["short_states"].items():
        print(f"  state {state}: {s['kept']} of {s['wanted']} image(s), {s['short']} short", file=sys.stderr)
    return 0


def settle(a: argparse.Namespace, opts, build_id: str, claim):
    """The options with the render settings checked against this Blender, after `claim` stamped --out for
    the build: or, when either failed (said on stderr), the exit status."""
    from .quality import render_settings
    from .stamp import OtherBuild

    try:
        opts = render_settings(opts, a.denoise, a.adaptive_threshold, a.device)
    except RuntimeError as e:
        print(f"asmc-render: error: {e}", file=sys.stderr)
        return 1
    try:
        claim(a.out, build_id)
    except OtherBuild as e:
        print(f"asmc-render: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"asmc-render: error: cannot stamp {a.out}: {e}", file=sys.stderr)
        return 1
    return opts


def render_sequences(a: argparse.Namespace) -> int:
    """--sequences: every frame of every sequence into OUT/SEQ/ (docs/formats.md#rendered-sequences)."""
    from .sequences import read_sequences, scenes_for

    for what, path in (("sequences", a.sequences), ("jobs", a.jobs)):
        if not path.is_file():
            print(f"asmc-render: error: {what} file not found: {path}", file=sys.stderr)
            return 2
    build_dir = a.build_dir or default_build_dir(a.jobs)
    try:
        header, sequences = read_sequences(a.sequences)
        specs = scenes_for(header, sequences, a.jobs, build_dir, a.size)
    except JobError as e:
        # A jobs line the scenes fail on names the jobs file; the sequences' own lines name theirs.
        where = a.sequences if str(e).startswith("sequences line") else a.jobs
        print(f"asmc-render: error: {where}: {e}", file=sys.stderr)
        return 2
    except (OSError, UnicodeDecodeError) as e:
        print(f"asmc-render: error: cannot read {e.filename or a.sequences}: {e}", file=sys.stderr)
        return 2
    missing = missing_dependency()
    if missing:
        print(f"asmc-render: error: {missing}", file=sys.stderr)
        return EXIT_MISSING_DEPENDENCY
    from .pipeline import Options
    from .seqrender import run
    from .stamp import claim_sequences

    opts = Options(out=a.out, samples=a.samples, threads=a.threads, quiet=not a.verbose, shadows=a.shadows)
    opts = settle(a, opts, header.build_id, claim_sequences)
    if isinstance(opts, int):
        return opts
    frames = sum(q.frames for q in sequences)
    print(f"asmc-render: {len(sequences)} sequence(s), {frames} frames, from {a.sequences} → {a.out}", file=sys.stderr)
    try:
        done = run(header, sequences, specs, opts)
    except (OSError, RuntimeError) as e:
        print(f"asmc-render: error: {e}", file=sys.stderr)
        return 1
    print(
        f"asmc-render: rendered {done['sequences']} sequence(s), {done['frames']} frames "
        f"({done['skipped']} sequence(s) done before) in {done['seconds']:.1f}s",
        file=sys.stderr,
    )
    return 0


def render(a: argparse.Namespace, jobs, planned: int, opts, meta: dict, report_path: Path, build_id: str) -> dict:
    """The plain run in this process, or with --ray the same jobs as Ray tasks."""
    if a.ray is None:
        from .pipeline import run

        return run(jobs, planned, opts, meta, report_path, build_id)
    from . import cluster

    ray_opts = cluster.RayOptions(
        address=a.ray or None,
        workers=a.ray_workers or os.cpu_count() or 1,
        chunk=a.chunk,
        retries=a.retries,
    )
    return cluster.run(jobs, planned, opts, meta, report_path, build_id, ray_opts)


if __name__ == "__main__":
    sys.exit(main())
