"""One job from its record to an image, a label, a record of it being done and an entry of the report."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from . import __version__, sampling
from .blender import import_bpy
from .camera import Intrinsics, look_at, project, scale_intrinsics
from .imageio import (
    colour_background,
    composite,
    crop_to_aspect,
    list_backgrounds,
    resize_bilinear,
    write_atomic,
    write_png,
)
from .jobs import Job
from .labels import judge, union_box, visible_counts, yolo_line

REPORT_FORMAT = "asmc-render-report/1"


@dataclass(frozen=True)
class Options:
    out: Path
    samples: int = 4
    threads: int = 0  # 0: Blender picks (all cores)
    quiet: bool = True
    shadows: bool = True  # the shadow-catching table costs about 4x the render time
    masks: bool = False  # also write the object-index pass as masks/SPLIT/JOB.png
    # Issue 24: fewer samples at the same labels (render/README.md#quality-and-cost says how these were chosen).
    denoise: bool = True  # OpenImageDenoise on the Combined pass (never on the object-index pass)
    adaptive_threshold: float = 0.0  # Cycles adaptive sampling's noise threshold; 0: off
    device: str = "cpu"  # cpu, cuda or optix


def image_path(out: Path, job: Job) -> Path:
    return out / "images" / job.split / f"{job.job}.png"


def label_path(out: Path, job: Job) -> Path:
    return out / "labels" / job.split / f"{job.job}.txt"


def mask_path(out: Path, job: Job) -> Path:
    return out / "masks" / job.split / f"{job.job}.png"


def done_path(out: Path, job: Job) -> Path:
    """The record that a job is done (kept or dropped), written after its image and label."""
    return out / "done" / job.split / f"{job.job}.json"


def _settings(job: Job, opts: Options) -> dict:
    """What besides the build and the seed decides a job's files: a rerun with other settings renders again."""
    return {
        "width": job.scene.width,
        "height": job.scene.height,
        "samples": opts.samples,
        "shadows": opts.shadows,
        "masks": opts.masks,
        "denoise": opts.denoise,
        "adaptive_threshold": opts.adaptive_threshold,
        "device": opts.device,
    }


def _record(job: Job, opts: Options, build_id: str) -> dict:
    return {"build_id": build_id, "seed": job.seed, "settings": _settings(job, opts)}


def already_done(job: Job, opts: Options, build_id: str) -> dict | None:
    """The report entry of a job an earlier run finished with this build, seed and settings, if its files are there."""
    try:
        done = json.loads(done_path(opts.out, job).read_text(encoding="utf-8"))
        entry = done.pop("entry")
    except (OSError, ValueError, KeyError, AttributeError):
        return None
    if done != _record(job, opts, build_id):
        return None
    files = [entry.get(key) for key in ("image", "label", "mask") if key in entry]
    if entry.get("kept") and not all(isinstance(f, str) and (opts.out / f).is_file() for f in files):
        return None
    return entry


def mark_done(job: Job, opts: Options, build_id: str, entry: dict) -> None:
    record = {**_record(job, opts, build_id), "entry": entry}
    write_atomic(done_path(opts.out, job), (json.dumps(record) + "\n").encode("utf-8"))


def index_image(index: np.ndarray) -> np.ndarray:
    """The object-index pass as integers: 8-bit while the ids fit, else 16-bit."""
    ids = np.rint(index).astype(np.int64)
    return ids.astype(np.uint8 if ids.max(initial=0) < 256 else np.uint16)


def _np(m) -> np.ndarray:
    return np.array(m, dtype=float)


def _round(m: np.ndarray) -> list:
    return np.round(m, 9).tolist()


@dataclass
class Layout:
    """Where everything of one frame is, in the render scene's frame (z up)."""

    world: dict[str, np.ndarray]  # instance → world pose
    pass_index: dict[str, int]  # instance → object index in the EXR pass
    sphere: sampling.Sphere  # around the assembly (roles assembly and newest)
    intrinsics: Intrinsics
    world_from_cam: np.ndarray  # OpenCV camera axes
    hands: int


def lay_out(job: Job, scene, shadows: bool) -> Layout:
    """Place the parts, spares, hands, camera, lights and table of a job in the Blender scene."""
    align = sampling.up_alignment(job.scene.up)
    labelled = job.scene.by_role("assembly", "newest")
    verts = {o.instance: scene.mesh_vertices(o.mesh) for o in job.scene.objects}

    world = {o.instance: align @ _np(o.pose) for o in labelled}
    pts = np.concatenate([sampling.transform(world[o.instance], verts[o.instance]) for o in labelled])
    motion = sampling.assembly_motion(job.seed, sampling.bounding_sphere(pts).center, job.scene.randomize.object_pose)
    world = {name: motion @ m for name, m in world.items()}
    pts = sampling.transform(motion, pts)
    sphere = sampling.bounding_sphere(pts)
    ground_z = float(pts[:, 2].min())

    spares = job.scene.by_role("spare")
    placed = sampling.place_spares(
        job.seed, sphere, ground_z, [(align @ _np(o.pose), verts[o.instance]) for o in spares]
    )
    world.update({o.instance: pose for o, pose in zip(spares, placed)})

    rough = sampling.stream(job.seed, "materials")
    pass_index = {o.instance: i + 1 for i, o in enumerate(job.scene.objects)}
    for o in job.scene.objects:
        scene.add_part(
            o.instance, o.mesh, world[o.instance], pass_index[o.instance], o.look_key, rough.uniform(0.3, 0.8)
        )
    hands = sampling.hands(job.seed, sphere, ground_z, job.scene.randomize.hands)
    for i, h in enumerate(hands):
        scene.add_hand(f"hand{i}", h, len(job.scene.objects) + 1 + i)

    k = scale_intrinsics(job.scene.K, job.scene.cam_width, job.scene.cam_height, job.scene.width, job.scene.height)
    view = sampling.viewpoint(job.seed, sphere, k.half_fov(), job.scene.randomize.object_pose)
    world_from_cam = look_at(view.eye, view.target, [0.0, 0.0, 1.0], view.roll)
    extent = max(sphere.radius * 6, 1.0)
    scene.set_camera(k, world_from_cam, clip_start=min(0.01, view.distance / 100), clip_end=view.distance + extent)
    scene.set_lighting(sampling.lighting(job.seed, job.scene.randomize.light_color))
    if shadows:
        scene.add_table(sphere.center, ground_z, extent * 2)
    return Layout(world, pass_index, sphere, k, world_from_cam, len(hands))


def render_job(job: Job, opts: Options, tmp: Path) -> dict:
    """Render one job and write its files; returns its entry of the report."""
    from .blender import Scene

    t0 = time.monotonic()
    scene = Scene(
        width=job.scene.width,
        height=job.scene.height,
        samples=opts.samples,
        seed=job.seed,
        threads=opts.threads,
        quiet=opts.quiet,
        denoise=opts.denoise,
        adaptive_threshold=opts.adaptive_threshold,
        device=opts.device,
    )
    lay = lay_out(job, scene, opts.shadows)
    background, bg_kind = _background(scene, job)

    t_render = time.monotonic()
    exr = tmp / f"{job.job}.exr"
    rgba, index = scene.render(exr)
    render_s = time.monotonic() - t_render
    exr.unlink(missing_ok=True)

    counts = visible_counts(index, lay.pass_index)
    labelled = [o.instance for o in job.scene.by_role("assembly", "newest")]
    verdict = judge(counts, [o.instance for o in job.scene.by_role("newest")], labelled, job.scene.min_visible_px)
    k = lay.intrinsics
    entry = {
        "job": job.job,
        "state": job.scene.state,
        "class": job.scene.cls,
        "split": job.split,
        "seed": job.seed,
        "visible_px": counts,
        "pass_index": lay.pass_index,
        "hands": lay.hands,
        "background": bg_kind,
        "camera": {
            "K": _round(np.array(k.K())),
            "width": k.width,
            "height": k.height,
            "world_from_cam": _round(lay.world_from_cam),
        },
        "poses": {name: _round(lay.world[name]) for name in sorted(lay.world)},
        "projected_center": _round(project(k, lay.world_from_cam, lay.sphere.center)[0]),
        "render_s": round(render_s, 3),
    }
    img, lbl, msk = image_path(opts.out, job), label_path(opts.out, job), mask_path(opts.out, job)
    if not verdict.keep:
        # A rerun that now drops the frame must not leave the old files behind.
        for path in (img, lbl, msk):
            path.unlink(missing_ok=True)
        entry.update(reason=verdict.reason, detail=verdict.detail)
    else:
        box = union_box(index, [lay.pass_index[n] for n in labelled])
        write_png(img, composite(rgba, background))
        line = yolo_line(job.scene.cls, box, job.scene.width, job.scene.height)
        write_atomic(lbl, line.encode("ascii"))
        entry.update(
            image=str(img.relative_to(opts.out)),
            label=str(lbl.relative_to(opts.out)),
            box_px=[box.x0, box.y0, box.x1, box.y1],
            yolo=[float(x) for x in line.split()[1:]],
        )
        if opts.masks:
            write_png(msk, index_image(index))
            entry["mask"] = str(msk.relative_to(opts.out))
    entry["seconds"] = round(time.monotonic() - t0, 3)
    entry["kept"] = verdict.keep
    return entry


def _background(scene, job: Job) -> tuple[np.ndarray, str]:
    files = list_backgrounds(job.scene.randomize.background)
    if files:
        pick = files[sampling.stream(job.seed, "background-file").randrange(len(files))]
        try:
            img = scene.load_image(pick)
        except RuntimeError as e:
            # One unreadable photo in a folder of thousands should cost a background, not the shard.
            print(f"asmc-render: warning: {job.job}: {e}: using a colour", file=sys.stderr)
        else:
            w, h = job.scene.width, job.scene.height
            img = resize_bilinear(crop_to_aspect(img, w, h, job.seed), w, h)
            return img, f"image:{pick.name}"
    return colour_background(job.seed, job.scene.width, job.scene.height)


# The report is rewritten at most this often (and at the end): a killed shard
# still says how far it got, and a resumed one skipping thousands of done
# jobs does not rewrite it thousands of times.
REPORT_EVERY_S = 1.0


def run(jobs: Iterable[Job], planned: int, opts: Options, meta: dict, report_path: Path, build_id: str) -> dict:
    """Render the jobs one after another, skipping those already done (see `already_done`).

    `jobs` is consumed as it comes (a generator from `iter_jobs`); `planned` is how many it yields.
    """
    bpy = import_bpy()
    t0 = time.monotonic()
    rendered, dropped = [], []
    resumed = 0
    warned: set[Path] = set()

    def report() -> dict:
        return _report(rendered, dropped, resumed, opts, meta, bpy.app.version_string, time.monotonic() - t0, planned)

    last_write = t0
    with tempfile.TemporaryDirectory(prefix="asmc-render-") as tmp:
        for n, job in enumerate(jobs, start=1):
            entry = already_done(job, opts, build_id)
            if entry is not None:
                resumed += 1
                what = "already done"
            else:
                bg = job.scene.randomize.background
                if bg is not None and bg not in warned and not list_backgrounds(bg):
                    warned.add(bg)
                    print(
                        f"asmc-render: background folder {bg} is missing or has no images: using colours",
                        file=sys.stderr,
                    )
                entry = render_job(job, opts, Path(tmp))
                mark_done(job, opts, build_id, entry)
                what = "kept" if entry.get("image") else f"dropped ({entry['reason']})"
                what += f" in {entry['seconds']:.2f}s"
            entry = dict(entry)
            (rendered if entry.pop("kept") else dropped).append(entry)
            print(f"[{n}/{planned}] {job.job} {job.split}: {what}", file=sys.stderr, flush=True)
            if time.monotonic() - last_write >= REPORT_EVERY_S:
                _write_report(report_path, report())
                last_write = time.monotonic()
    final = report()
    _write_report(report_path, final)
    return final


def _write_report(path: Path, report: dict) -> None:
    write_atomic(path, (json.dumps(report, indent=2, sort_keys=True) + "\n").encode("utf-8"))


def _report(
    rendered: list, dropped: list, resumed: int, opts: Options, meta: dict, blender: str, total_s: float, planned: int
) -> dict:
    splits: dict[str, dict] = {}
    for e in rendered:
        s = splits.setdefault(e["split"], {"rendered": 0, "dropped": 0, "per_class": {}})
        s["rendered"] += 1
        s["per_class"][str(e["class"])] = s["per_class"].get(str(e["class"]), 0) + 1
    for e in dropped:
        splits.setdefault(e["split"], {"rendered": 0, "dropped": 0, "per_class": {}})["dropped"] += 1
    reasons: dict[str, int] = {}
    for e in dropped:
        reasons[e["reason"]] = reasons.get(e["reason"], 0) + 1
    done = rendered + dropped
    return {
        "format": REPORT_FORMAT,
        "renderer": f"asmc_render {__version__}, Blender {blender}, Cycles {opts.device.upper()}",
        **meta,
        "samples": opts.samples,
        "shadows": opts.shadows,
        "masks": opts.masks,
        "denoise": opts.denoise,
        "adaptive_threshold": opts.adaptive_threshold,
        "device": opts.device,
        "jobs_planned": planned,
        "jobs_done": len(done),
        "jobs_resumed": resumed,
        "rendered": rendered,
        "dropped": dropped,
        "drop_reasons": reasons,
        "splits": splits,
        "timing": {
            "total_s": round(total_s, 3),
            "mean_job_s": round(sum(e["seconds"] for e in done) / len(done), 3) if done else 0.0,
            "mean_render_s": round(sum(e["render_s"] for e in done) / len(done), 3) if done else 0.0,
        },
    }
