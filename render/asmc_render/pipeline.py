"""One job from its record to an image, a label, a record of it being done and an entry of the report."""

from __future__ import annotations

import contextlib
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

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
from .jobs import Job, JobObject
from .jobs import Scene as SceneSpec
from .labels import judge, union_box, visible_counts, yolo_line
from .prescreen import Prescreen, triangles
from .report import TIMING_KEYS, ReportWriter, Tally
from .shapes import hand_mesh


@dataclass(frozen=True)
class Options:
    out: Path
    samples: int = 2
    threads: int = 0  # 0: Blender picks (all cores)
    quiet: bool = True
    shadows: bool = True  # the shadow-catching table costs about 4x the render time
    masks: bool = False  # also write the object-index pass as masks/SPLIT/JOB.png
    asmc: Path | None = None  # the asmc binary that pre-screens each draw; None: every draw is rendered
    draws: int = 1  # viewpoints tried per image before it is dropped
    max_renders: int = 1  # of which at most this many rendered by Cycles
    # Issue 24: fewer samples at the same labels (render/README.md#quality-and-cost says how these were chosen).
    denoise: bool = True  # OpenImageDenoise on the Combined pass (never on the object-index pass)
    adaptive_threshold: float = 0.0  # Cycles adaptive sampling's noise threshold; 0: off
    device: str = "cpu"  # cpu, cuda or optix
    # Issue 18: one Blender scene for the whole run. True builds one per Cycles render, as before, which the
    # throughput benchmark measures the reuse against (render/README.md#one-scene-for-the-run).
    scene_per_image: bool = False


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
    return {"width": job.scene.width, "height": job.scene.height, **_render_options(opts)}


def _render_options(opts: Options) -> dict:
    """The options that change a job's files, as the resume records and the report name them."""
    return {
        "samples": opts.samples,
        "shadows": opts.shadows,
        "masks": opts.masks,
        "prescreen": opts.asmc is not None,
        "draws": opts.draws,
        "max_renders": opts.max_renders,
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
class Plan:
    """One draw of a frame: where everything is, in the render scene's frame (z up), decided before Blender.

    Everything comes from the draw's seed, so a plan is made, pre-screened and, if it shows the newest part,
    built in Blender; else the next draw of the image is planned instead.
    """

    seed: int  # the draw's seed: the job's own for the first draw (sampling.draw_seed)
    world: dict[str, np.ndarray]  # instance → world pose
    pass_index: dict[str, int]  # instance → object index in the EXR pass; hands follow the parts
    sphere: sampling.Sphere  # around the assembly (roles assembly and newest)
    ground_z: float
    intrinsics: Intrinsics
    view: sampling.Viewpoint
    world_from_cam: np.ndarray  # OpenCV camera axes
    hands: list[sampling.HandSpec]
    lighting: sampling.Lighting
    roughness: dict[str, float]  # instance → material roughness


def plan_frame(job: Job, seed: int, verts: dict[str, np.ndarray]) -> Plan:
    """Place the parts, spares, hands, camera and lights of one draw; `verts` are each instance's mesh vertices."""
    align = sampling.up_alignment(job.scene.up)
    labelled = job.scene.by_role("assembly", "newest")

    world = {o.instance: align @ _np(o.pose) for o in labelled}
    pts = np.concatenate([sampling.transform(world[o.instance], verts[o.instance]) for o in labelled])
    motion = sampling.assembly_motion(seed, sampling.bounding_sphere(pts).center, job.scene.randomize.object_pose)
    world = {name: motion @ m for name, m in world.items()}
    pts = sampling.transform(motion, pts)
    sphere = sampling.bounding_sphere(pts)
    ground_z = float(pts[:, 2].min())

    spares = job.scene.by_role("spare")
    placed = sampling.place_spares(seed, sphere, ground_z, [(align @ _np(o.pose), verts[o.instance]) for o in spares])
    world.update({o.instance: pose for o, pose in zip(spares, placed)})

    k = intrinsics(job.scene)
    view = sampling.viewpoint(seed, sphere, k.half_fov(), job.scene.randomize.object_pose)
    return Plan(
        seed=seed,
        world=world,
        pass_index={o.instance: i + 1 for i, o in enumerate(job.scene.objects)},
        sphere=sphere,
        ground_z=ground_z,
        intrinsics=k,
        view=view,
        world_from_cam=look_at(view.eye, view.target, [0.0, 0.0, 1.0], view.roll),
        hands=sampling.hands(seed, sphere, ground_z, job.scene.randomize.hands),
        lighting=sampling.lighting(seed, job.scene.randomize.light_color),
        roughness=draw_roughness(seed, job.scene.objects),
    )


def draw_roughness(seed: int, objects: Iterable[JobObject]) -> dict[str, float]:
    """Each object's material roughness in the draw of `seed`, in the objects' order (sampling.roughness)."""
    rough = sampling.stream(seed, "materials")
    return {o.instance: sampling.roughness(rough.uniform(0.3, 0.8), o.material.roughness) for o in objects}


def intrinsics(spec: SceneSpec) -> Intrinsics:
    """The scene's camera at its output size."""
    return scale_intrinsics(spec.K, spec.cam_width, spec.cam_height, spec.width, spec.height)


def build_scene(plan: Plan, job: Job, scene, shadows: bool) -> None:
    """The plan's objects, hands, camera, lights and table in the Blender scene, in place of the last frame's."""
    scene.begin_frame()
    scene.set_size(job.scene.width, job.scene.height)
    scene.set_seed(plan.seed)
    for o in job.scene.objects:
        scene.add_part(
            o.instance,
            o.mesh,
            plan.world[o.instance],
            plan.pass_index[o.instance],
            o.look_key,
            plan.roughness[o.instance],
            o.material,
        )
    first_hand = len(job.scene.objects) + 1
    for i, h in enumerate(plan.hands):
        scene.add_hand(f"hand{i}", h, first_hand + i)
    extent = max(plan.sphere.radius * 6, 1.0)
    d = plan.view.distance
    scene.set_camera(plan.intrinsics, plan.world_from_cam, clip_start=min(0.01, d / 100), clip_end=d + extent)
    scene.set_lighting(plan.lighting)
    if shadows:
        scene.add_table(plan.sphere.center, plan.ground_z, extent * 2)
    scene.end_frame()


def screen_counts(screen: Prescreen, job: Job, plan: Plan) -> dict[str, int]:
    """Visible pixels per instance of a plan, drawn by asmc's rasteriser (hands hide parts, as in Blender)."""
    objects = [
        {"id": plan.pass_index[o.instance], "mesh": str(o.mesh), "pose": plan.world[o.instance].tolist()}
        for o in job.scene.objects
    ]
    first_hand = len(job.scene.objects) + 1
    for i, h in enumerate(plan.hands):
        verts, faces = hand_mesh(h)
        objects.append({"id": first_hand + i, "vertices": verts.tolist(), "triangles": triangles(faces)})
    k = plan.intrinsics
    by_id = screen.count(k.width, k.height, k.K(), plan.world_from_cam, objects)
    return {name: by_id.get(i, 0) for name, i in plan.pass_index.items()}


class Scenes:
    """Where render_job gets its Blender scene: the one kept for all the jobs given to it, set up on first use.

    With `opts.scene_per_image` every call sets up a fresh one, and render_job asks again after each render:
    the renderer as it was before issue 18, kept as the reference its throughput is measured against.
    Setting a scene up resets Blender (factory settings), so a process holds one Scenes in use at a time.
    """

    def __init__(self, opts: Options):
        self.opts = opts
        self._kept = None

    def get(self, job: Job):
        if self._kept is not None and not self.opts.scene_per_image:
            return self._kept
        from .blender import Scene

        scene = Scene(
            width=job.scene.width,
            height=job.scene.height,
            samples=self.opts.samples,
            seed=job.seed,
            threads=self.opts.threads,
            quiet=self.opts.quiet,
            denoise=self.opts.denoise,
            adaptive_threshold=self.opts.adaptive_threshold,
            device=self.opts.device,
            persistent=not self.opts.scene_per_image,
        )
        if not self.opts.scene_per_image:
            self._kept = scene
        return scene


def render_job(
    job: Job, opts: Options, tmp: Path, screen: Prescreen | None = None, scenes: Scenes | None = None
) -> dict:
    """Render one job and write its files; returns its entry of the report.

    Draws are tried in turn (`sampling.draw_seed`) until one shows the newest part: each is pre-screened when
    `screen` is given (a hidden one costs milliseconds), and one that passes is rendered and judged again on
    Blender's own object-index pass. At most `opts.draws` draws and `opts.max_renders` renders are tried.
    The scene comes from `scenes` (pass the same one for a run's jobs; without it, one is set up for this job).
    """
    t0 = time.monotonic()
    if scenes is None:
        scenes = Scenes(opts)
    timing = dict.fromkeys(TIMING_KEYS, 0.0)
    scene = _timed_scene(scenes, job, timing)
    loaded = scene.load_s
    verts = {o.instance: scene.mesh_vertices(o.mesh) for o in job.scene.objects}
    timing["load_s"] += scene.load_s - loaded
    newest = [o.instance for o in job.scene.by_role("newest")]
    labelled = [o.instance for o in job.scene.by_role("assembly", "newest")]
    screened_out = renders = 0
    render_s = screen_s = 0.0
    for draw in range(opts.draws):
        if renders == opts.max_renders:
            break
        plan = plan_frame(job, sampling.draw_seed(job.seed, draw), verts)
        screened = None
        if screen is not None:
            t = time.monotonic()
            screened = screen_counts(screen, job, plan)
            screen_s += time.monotonic() - t
            verdict = judge(screened, newest, labelled, job.scene.min_visible_px)
            if not verdict.keep:
                screened_out += 1
                last = (draw, plan, screened, verdict, "prescreen")
                continue
        if scene is None:
            scene = _timed_scene(scenes, job, timing)
        t, loaded = time.monotonic(), scene.load_s
        build_scene(plan, job, scene, opts.shadows)
        background, bg_kind = draw_background(scene, job.scene, plan.seed, job.job)
        # A scene set up for this draw alone reads its meshes again while it is built.
        timing["load_s"] += scene.load_s - loaded
        timing["build_s"] += time.monotonic() - t - (scene.load_s - loaded)
        t = time.monotonic()
        exr = tmp / f"{job.job}.exr"
        rgba, index, split = scene.render(exr)
        render_s += time.monotonic() - t
        for key, seconds in split.items():
            timing[key] += seconds
        renders += 1
        if opts.scene_per_image:
            scene = None
        exr.unlink(missing_ok=True)
        counts = visible_counts(index, plan.pass_index)
        verdict = judge(counts, newest, labelled, job.scene.min_visible_px)
        last = (draw, plan, counts, verdict, "blender")
        if verdict.keep:
            break
    t_write = time.monotonic()
    draw, plan, counts, verdict, judged_by = last
    entry = {
        "job": job.job,
        "state": job.scene.state,
        "class": job.scene.cls,
        "split": job.split,
        "seed": job.seed,
        "draw": draw,
        "draw_seed": plan.seed,
        "draws": {"screened_out": screened_out, "rendered": renders},
        "visible_px": counts,
        "pass_index": plan.pass_index,
        "hands": len(plan.hands),
        "camera": {
            "K": _round(np.array(plan.intrinsics.K())),
            "width": plan.intrinsics.width,
            "height": plan.intrinsics.height,
            "world_from_cam": _round(plan.world_from_cam),
        },
        "poses": {name: _round(plan.world[name]) for name in sorted(plan.world)},
        "projected_center": _round(project(plan.intrinsics, plan.world_from_cam, plan.sphere.center)[0]),
        "render_s": round(render_s, 3),
        "prescreen_s": round(screen_s, 3),
    }
    if screened is not None:
        entry["prescreen_px"] = screened
    img, lbl, msk = image_path(opts.out, job), label_path(opts.out, job), mask_path(opts.out, job)
    if not verdict.keep:
        # A rerun that now drops the frame must not leave the old files behind.
        for path in (img, lbl, msk):
            path.unlink(missing_ok=True)
        entry.update(reason=verdict.reason, detail=verdict.detail, judged_by=judged_by)
    else:
        entry["background"] = bg_kind
        box = union_box(index, [plan.pass_index[n] for n in labelled])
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
    timing["write_s"] = time.monotonic() - t_write
    entry["timing"] = {key: round(v, 4) for key, v in timing.items()}
    entry["seconds"] = round(time.monotonic() - t0, 3)
    entry["kept"] = verdict.keep
    return entry


def _timed_scene(scenes: Scenes, job: Job, timing: dict):
    t = time.monotonic()
    scene = scenes.get(job)
    timing["setup_s"] += time.monotonic() - t
    return scene


def draw_background(scene, spec: SceneSpec, seed: int, what: str) -> tuple[np.ndarray, str]:
    """The background of the draw of `seed` at the scene's size, and what it is; `what` names the frame in a warning."""
    files = list_backgrounds(spec.randomize.background)
    if files:
        pick = files[sampling.stream(seed, "background-file").randrange(len(files))]
        try:
            img = scene.load_image(pick)
        except RuntimeError as e:
            # One unreadable photo in a folder of thousands should cost a background, not the shard.
            print(f"asmc-render: warning: {what}: {e}: using a colour", file=sys.stderr)
        else:
            w, h = spec.width, spec.height
            img = resize_bilinear(crop_to_aspect(img, w, h, seed), w, h)
            return img, f"image:{pick.name}"
    return colour_background(seed, spec.width, spec.height)


def warn_no_backgrounds(spec: SceneSpec, warned: set[Path]) -> None:
    """Say once per folder (`warned` holds those said) that the scene's background folder gives no image."""
    bg = spec.randomize.background
    if bg is not None and bg not in warned and not list_backgrounds(bg):
        warned.add(bg)
        print(f"asmc-render: background folder {bg} is missing or has no images: using colours", file=sys.stderr)


def render_each(jobs: Iterable[Job], opts: Options, build_id: str) -> Iterator[tuple[Job, dict, bool]]:
    """Each job with its report entry and whether an earlier run had done it (see `already_done`).

    The jobs not done are rendered and marked done, in this process, one after another: the plain run's loop
    and a Ray task's (asmc_render.cluster), so both write the same files and resume the same way.
    """
    warned: set[Path] = set()
    screen = Prescreen(opts.asmc) if opts.asmc is not None else contextlib.nullcontext()
    scenes = Scenes(opts)  # one Blender scene for all of these jobs
    with screen, tempfile.TemporaryDirectory(prefix="asmc-render-") as tmp:
        for job in jobs:
            entry = already_done(job, opts, build_id)
            if entry is not None:
                yield job, entry, True
                continue
            warn_no_backgrounds(job.scene, warned)
            entry = render_job(job, opts, Path(tmp), screen if opts.asmc is not None else None, scenes)
            mark_done(job, opts, build_id, entry)
            yield job, entry, False


def report_head(opts: Options, meta: dict, blender: str) -> dict:
    """What a report says of the run before its totals: the renderer, the run's `meta` and its options."""
    return {
        "renderer": f"asmc_render {__version__}, Blender {blender}, Cycles {opts.device.upper()}",
        **meta,
        **_render_options(opts),
        "scene_per_image": opts.scene_per_image,
    }


def run(jobs: Iterable[Job], planned: int, opts: Options, meta: dict, report_path: Path, build_id: str) -> dict:
    """Render the jobs one after another, skipping those already done (see `already_done`), into the report
    at `report_path`; returns its totals (`rendered` and `dropped` as counts).

    `jobs` is consumed as it comes (a generator from `iter_jobs`); `planned` is how many it yields.
    """
    bpy = import_bpy()
    t0 = time.monotonic()
    head = report_head(opts, meta, bpy.app.version_string)
    with tempfile.TemporaryDirectory(prefix="asmc-render-report-") as spool, Tally(Path(spool)) as tally:

        def report() -> dict:
            return tally.report(head, time.monotonic() - t0, planned)

        writer = ReportWriter(report_path)
        for n, (job, entry, resumed) in enumerate(render_each(jobs, opts, build_id), start=1):
            if resumed:
                what = "already done"
            else:
                what = "kept" if entry.get("image") else f"dropped ({entry['reason']})"
                what += f" in {entry['seconds']:.2f}s"
            tally.add(entry, resumed)
            print(f"[{n}/{planned}] {job.job} {job.split}: {what}", file=sys.stderr, flush=True)
            writer.maybe(report)
        final = report()
        writer.write(final)
        return totals(final)


def totals(report: dict) -> dict:
    """The report without its entries (their spools go with the run), for the closing summary."""
    return {**report, "rendered": len(report["rendered"]), "dropped": len(report["dropped"])}
