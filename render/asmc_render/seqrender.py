"""Rendering sequences (`asmc-render --sequences`): each a camera's frames of a walk through the states.

Within a sequence the table does not change: the assembly's pose, the background, the lights and the parts'
roughness are drawn once from the sequence's seed; the camera follows a smooth path (sampling.camera_path);
hands are drawn per segment, spares per state. Every frame is rendered (none is dropped for visibility: a
sequence is what a camera sees) through the plain run's Blender scene (`pipeline.Scenes`, `build_scene`).
Output and resume: docs/formats.md#rendered-sequences.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import sampling
from .camera import look_at
from .cluster import ProgressBar
from .imageio import composite, write_atomic, write_png
from .jobs import Job
from .jobs import Scene as SceneSpec
from .pipeline import (
    Options,
    Plan,
    Scenes,
    build_scene,
    draw_background,
    draw_roughness,
    intrinsics,
    warn_no_backgrounds,
)
from .sequences import Sequence, SequenceHeader

TRUTH_FORMAT = "asmc-sequence-truth/1"


def frame_path(out: Path, seq: Sequence, frame: int) -> Path:
    return out / seq.name / "frames" / f"{frame:06d}.png"


def truth_path(out: Path, seq: Sequence) -> Path:
    return out / seq.name / "truth.json"


def truth(header: SequenceHeader, seq: Sequence, size: tuple[int, int], opts: Options) -> dict:
    """What a sequence's truth.json says: its frames' states, and what decides its pixels."""
    segments, first = [], 0
    for s in seq.segments:
        segments.append({"state": s.state, "class": s.cls, "first": first, "frames": s.frames})
        first += s.frames
    return {
        "format": TRUTH_FORMAT,
        "build_id": header.build_id,
        "sequence": seq.name,
        "seed": seq.seed,
        "fps": header.fps,
        "frames": first,
        "width": size[0],
        "height": size[1],
        "segments": segments,
        "settings": {
            "samples": opts.samples,
            "shadows": opts.shadows,
            "denoise": opts.denoise,
            "adaptive_threshold": opts.adaptive_threshold,
            "device": opts.device,
        },
    }


def already_done(out: Path, seq: Sequence, expected: dict) -> bool:
    """Whether an earlier run rendered this sequence as it would be now, and its frames are all there."""
    try:
        if json.loads(truth_path(out, seq).read_text(encoding="utf-8")) != expected:
            return False
    except (OSError, ValueError):
        return False
    return all(frame_path(out, seq, f).is_file() for f in range(expected["frames"]))


@dataclass
class Table:
    """What stays the same for a whole sequence: the assembly's motion and extent, lights, roughness, background,
    and the camera's path."""

    motion: np.ndarray
    sphere: sampling.Sphere  # around every labelled part of every state of the sequence, after the motion
    ground_z: float  # the table's plane, under all of them
    states: dict[str, sampling.Sphere]  # around each state's labelled parts, after the motion
    lighting: sampling.Lighting
    roughness: dict[str, float]
    background: np.ndarray
    path: list[sampling.CameraPose]  # each frame's camera around its aim
    aims: list[sampling.Sphere]  # what each frame's camera looks at (sampling.follow of the states' spheres)


def _labelled(spec: SceneSpec, verts: dict[Path, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The labelled instances' poses with the state's vertical made +z, and their vertices so placed."""
    align = sampling.up_alignment(spec.up)
    world = {o.instance: align @ np.array(o.pose, dtype=float) for o in spec.by_role("assembly", "newest")}
    pts = [sampling.transform(world[o.instance], verts[o.mesh]) for o in spec.by_role("assembly", "newest")]
    return world, np.concatenate(pts)


def set_table(seq: Sequence, specs: dict[str, SceneSpec], fps: int, verts: dict[Path, np.ndarray], scene) -> Table:
    """The sequence's table from its seed. The assembly turns about the centre of all its states' parts, the
    table lies under all of them and the spares around all of them, so none of these move when a part is added;
    the camera's aim follows the state's parts smoothly."""
    used = [specs[s] for s in dict.fromkeys(s.state for s in seq.segments)]
    placed = {spec.state: _labelled(spec, verts)[1] for spec in used}
    pts = np.concatenate(list(placed.values()))
    first = used[0]
    motion = sampling.assembly_motion(seq.seed, sampling.bounding_sphere(pts).center, first.randomize.object_pose)
    pts = sampling.transform(motion, pts)
    states = {state: sampling.bounding_sphere(sampling.transform(motion, p)) for state, p in placed.items()}
    objects = {o.instance: o for spec in used for o in spec.objects}  # each instance once, first look kept
    background, _ = draw_background(scene, first, seq.seed, seq.name)
    return Table(
        motion=motion,
        sphere=sampling.bounding_sphere(pts),
        ground_z=float(pts[:, 2].min()),
        states=states,
        lighting=sampling.lighting(seq.seed, first.randomize.light_color),
        roughness=draw_roughness(seq.seed, objects.values()),
        background=background,
        path=sampling.camera_path(seq.seed, seq.frames, fps, first.randomize.object_pose),
        aims=sampling.follow([states[s.state] for s in seq.segments for _ in range(s.frames)], fps),
    )


def state_world(seq: Sequence, spec: SceneSpec, table: Table, verts: dict[Path, np.ndarray]) -> dict[str, np.ndarray]:
    """Every instance's world pose in `spec`'s state: the parts moved as the table says, the spares on the table
    where this sequence puts them in this state (the same spot each time the state comes back)."""
    world = {name: table.motion @ m for name, m in _labelled(spec, verts)[0].items()}
    align = sampling.up_alignment(spec.up)
    spares = spec.by_role("spare")
    placed = sampling.place_spares(
        sampling.derived_seed(seq.seed, f"spares:{spec.state}"),
        table.sphere,
        table.ground_z,
        [(align @ np.array(o.pose, dtype=float), verts[o.mesh]) for o in spares],
    )
    world.update({o.instance: pose for o, pose in zip(spares, placed)})
    return world


def frame_plan(seq: Sequence, frame: int, spec: SceneSpec, table: Table, world: dict, hands: list) -> Plan:
    k = intrinsics(spec)
    view = sampling.view_from(table.aims[frame], k.half_fov(), table.path[frame])
    return Plan(
        seed=sampling.derived_seed(seq.seed, f"frame:{frame}"),  # Cycles' noise: its own per frame
        world=world,
        pass_index={o.instance: i + 1 for i, o in enumerate(spec.objects)},
        sphere=table.sphere,  # the shadow-catching table's place and size, and the far clip: the same all along
        ground_z=table.ground_z,
        intrinsics=k,
        view=view,
        world_from_cam=look_at(view.eye, view.target, [0.0, 0.0, 1.0], view.roll),
        hands=hands,
        lighting=table.lighting,
        roughness=table.roughness,
    )


def render_sequence(
    seq: Sequence, specs: dict[str, SceneSpec], fps: int, opts: Options, scenes: Scenes, tmp: Path, tick
):
    """Render every frame of `seq` into OUT/NAME/frames/; `tick()` after each frame."""
    used = [specs[s] for s in dict.fromkeys(s.state for s in seq.segments)]
    first_job = Job(line=seq.line, job=seq.name, split="sequence", seed=seq.seed, scene=used[0])
    scene = scenes.get(first_job)
    verts = {o.mesh: scene.mesh_vertices(o.mesh) for spec in used for o in spec.objects}
    table = set_table(seq, specs, fps, verts, scene)
    worlds: dict[str, dict] = {}
    frame = 0
    for i, segment in enumerate(seq.segments):
        spec = specs[segment.state]
        if spec.state not in worlds:
            worlds[spec.state] = state_world(seq, spec, table, verts)
        hand_seed = sampling.derived_seed(seq.seed, f"hands:{i}")
        hands = sampling.hands(hand_seed, table.states[spec.state], table.ground_z, spec.randomize.hands)
        for _ in range(segment.frames):
            plan = frame_plan(seq, frame, spec, table, worlds[spec.state], hands)
            job = Job(line=seq.line, job=f"{seq.name}-{frame:06d}", split="sequence", seed=plan.seed, scene=spec)
            build_scene(plan, job, scene, opts.shadows)
            exr = tmp / f"{job.job}.exr"
            rgba, _, _ = scene.render(exr)
            exr.unlink(missing_ok=True)
            write_png(frame_path(opts.out, seq, frame), composite(rgba, table.background))
            frame += 1
            tick()


def run(header: SequenceHeader, sequences: list[Sequence], specs: dict[str, SceneSpec], opts: Options) -> dict:
    """Render the sequences not done before into opts.out; returns counts and seconds for the summary."""
    t0 = time.monotonic()
    todo, skipped = [], 0
    for seq in sequences:
        size = (specs[seq.segments[0].state].width, specs[seq.segments[0].state].height)
        expected = truth(header, seq, size, opts)
        if already_done(opts.out, seq, expected):
            skipped += 1
            print(f"asmc-render: {seq.name}: already done ({seq.frames} frames)", file=sys.stderr)
        else:
            todo.append((seq, expected))
    planned = sum(seq.frames for seq, _ in todo)
    bar = ProgressBar(planned, unit="frames")
    done = 0

    def tick():
        nonlocal done
        done += 1
        bar.show(done)

    warned: set[Path] = set()
    scenes = Scenes(opts)
    with tempfile.TemporaryDirectory(prefix="asmc-render-seq-") as tmp:
        for seq, expected in todo:
            for s in seq.segments:
                warn_no_backgrounds(specs[s.state], warned)
            folder = opts.out / seq.name
            truth_path(opts.out, seq).unlink(missing_ok=True)
            for stale in sorted((folder / "frames").glob("*.png")) if folder.is_dir() else []:
                if not stale.stem.isdigit() or int(stale.stem) >= seq.frames:
                    stale.unlink()  # an earlier, longer render of the sequence
            t = time.monotonic()
            render_sequence(seq, specs, header.fps, opts, scenes, Path(tmp), tick)
            write_atomic(truth_path(opts.out, seq), (json.dumps(expected, indent=2) + "\n").encode("utf-8"))
            seconds = time.monotonic() - t
            bar.show(done, final=True)
            print(
                f"asmc-render: {seq.name}: {seq.frames} frames in {seconds:.1f}s "
                f"({seq.frames / max(seconds, 1e-9):.2f} frames/s)",
                file=sys.stderr,
                flush=True,
            )
    return {
        "sequences": len(todo),
        "frames": planned,
        "skipped": skipped,
        "seconds": time.monotonic() - t0,
    }
