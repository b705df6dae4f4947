"""Reading and checking `asmc-render-job/2` files (see docs/formats.md#render-jobs).

A header line, then each state's scene once, followed by its images as short
records. The file is read as a stream, scene by scene: memory does not grow
with the number of images. Everything here is plain Python so that a broken
jobs file is reported before Blender is even imported.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

JOB_FORMAT = "asmc-render-job/2"
# asmc writes every scene line starting so; the other lines are then images
# and are told apart without parsing the scene (megabytes at hundreds of parts).
SCENE_START = '{"scene"'
ROLES = ("assembly", "newest", "spare")
MESH_SUFFIXES = (".stl", ".obj", ".ply")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
_HEX_COLOUR = re.compile(r"^#[0-9a-fA-F]{6}$")
# Job ids and split names become file names: keep them to one safe path component.
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-\[\]]*$")


class JobError(ValueError):
    """A jobs file that does not follow the contract; the message names the line."""


@dataclass(frozen=True)
class Header:
    build_id: str  # the manifest's: equal ids, equal jobs


@dataclass(frozen=True)
class Material:
    """A part's `material`; what is None the renderer chooses (render/README.md, "Materials")."""

    colour: tuple[float, float, float] | None = None  # linear RGB, from the job's sRGB `#rrggbb`
    roughness: float | None = None
    texture: Path | None = None  # resolved against the build directory
    normal_map: Path | None = None


@dataclass(frozen=True)
class JobObject:
    instance: str
    mesh: Path  # resolved against the build directory
    pose: tuple[tuple[float, ...], ...]  # 4x4 row-major, metres
    role: str
    look_key: str  # parts that share this key share their colour
    material: Material = Material()


@dataclass(frozen=True)
class Randomize:
    object_pose: bool = False
    background: Path | None = None  # resolved; may not exist (then a colour is used)
    light_color: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0),
    )
    hands: bool = False


@dataclass(frozen=True)
class Scene:
    """What all the images of a state share: one scene line."""

    line: int  # 1-based line in the jobs file, for messages
    state: str
    cls: int
    width: int
    height: int
    K: tuple[tuple[float, float, float], ...]
    cam_width: int
    cam_height: int
    objects: tuple[JobObject, ...]
    randomize: Randomize
    min_visible_px: int
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def by_role(self, *roles: str) -> list[JobObject]:
        return [o for o in self.objects if o.role in roles]


@dataclass(frozen=True)
class Job:
    """One image: its record and its state's scene (shared by all its images, not copied)."""

    line: int  # 1-based line of the image record in the jobs file, for messages
    job: str
    split: str
    seed: int
    scene: Scene


def default_build_dir(jobs_path: Path) -> Path:
    """`asmc build` writes `DIR/render/jobs.jsonl`; mesh paths are relative to DIR."""
    parent = jobs_path.resolve().parent
    return parent.parent if parent.name == "render" else parent


def _fail(line: int, msg: str) -> JobError:
    return JobError(f"jobs line {line}: {msg}")


def _number(v, line: int, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _fail(line, f"{what} must be a finite number, got {v!r}")
    return float(v)


def _int(v, line: int, what: str, minimum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _fail(line, f"{what} must be an integer, got {v!r}")
    if minimum is not None and v < minimum:
        raise _fail(line, f"{what} must be >= {minimum}, got {v}")
    return v


def _matrix(v, rows: int, cols: int, line: int, what: str) -> tuple[tuple[float, ...], ...]:
    if not isinstance(v, list) or len(v) != rows or any(not isinstance(r, list) or len(r) != cols for r in v):
        raise _fail(line, f"{what} must be a {rows}x{cols} array of rows")
    return tuple(tuple(_number(x, line, what) for x in r) for r in v)


def _require(d: dict, key: str, line: int, where: str = "job"):
    if key not in d:
        raise _fail(line, f"{where} has no `{key}`")
    return d[key]


def _look_key(o: dict, instance: str, mesh: str) -> str:
    # Instances of one part type share a mesh file, so the mesh path keeps
    # their colour the same in every frame; an explicit type wins.
    for key in ("type", "part"):
        if isinstance(o.get(key), str) and o[key]:
            return o[key]
    return mesh or re.sub(r"\[\d+\]$", "", instance)


def srgb_to_linear(c: float) -> float:
    """The sRGB transfer function undone: Blender's colours are linear."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def _parse_material(m, line: int, build_dir: Path, where: str) -> Material:
    if m is None:
        return Material()
    if not isinstance(m, dict):
        raise _fail(line, f"{where} must be an object")
    colour = m.get("colour")
    if colour is not None:
        if not isinstance(colour, str) or not _HEX_COLOUR.match(colour):
            raise _fail(line, f"{where}.colour must be an sRGB colour #rrggbb, got {colour!r}")
        colour = tuple(srgb_to_linear(int(colour[i : i + 2], 16) / 255) for i in (1, 3, 5))
    roughness = m.get("roughness")
    if roughness is not None:
        roughness = _number(roughness, line, f"{where}.roughness")
        if not 0.0 <= roughness <= 1.0:
            raise _fail(line, f"{where}.roughness must be 0 to 1, got {roughness}")
    images = {}
    for key in ("texture", "normal_map"):
        v = m.get(key)
        if v is None:
            images[key] = None
            continue
        if not isinstance(v, str) or Path(v).suffix.lower() not in IMAGE_SUFFIXES:
            raise _fail(line, f"{where}.{key} must be the path of a PNG or JPEG image, got {v!r}")
        images[key] = Path(v) if Path(v).is_absolute() else build_dir / v
    return Material(colour, roughness, images["texture"], images["normal_map"])


def _parse_object(o, line: int, build_dir: Path, idx: int) -> JobObject:
    where = f"objects[{idx}]"
    if not isinstance(o, dict):
        raise _fail(line, f"{where} must be an object")
    instance = _require(o, "instance", line, where)
    mesh = _require(o, "mesh", line, where)
    role = _require(o, "role", line, where)
    if not isinstance(instance, str) or not instance:
        raise _fail(line, f"{where}.instance must be a non-empty string")
    if not isinstance(mesh, str) or not mesh:
        raise _fail(line, f"{where}.mesh must be a non-empty string")
    if role not in ROLES:
        raise _fail(line, f"{where}.role must be one of {', '.join(ROLES)}, got {role!r}")
    path = Path(mesh)
    if not path.is_absolute():
        path = build_dir / path
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise _fail(line, f"{where}.mesh {mesh!r}: only {', '.join(MESH_SUFFIXES)} meshes are supported")
    pose = _matrix(_require(o, "pose", line, where), 4, 4, line, f"{where}.pose")
    if any(abs(a - b) > 1e-6 for a, b in zip(pose[3], (0.0, 0.0, 0.0, 1.0))):
        raise _fail(line, f"{where}.pose must be a rigid 4x4 matrix with last row 0 0 0 1")
    material = _parse_material(o.get("material"), line, build_dir, f"{where}.material")
    return JobObject(instance, path, pose, role, _look_key(o, instance, mesh), material)


def _parse_randomize(r, line: int, build_dir: Path) -> Randomize:
    if r is None:
        return Randomize()
    if not isinstance(r, dict):
        raise _fail(line, "randomize must be an object")
    bg = r.get("background")
    bg_path = None
    if bg not in (None, False, ""):
        if not isinstance(bg, str):
            raise _fail(line, "randomize.background must be a folder path or null")
        bg_path = Path(bg) if Path(bg).is_absolute() else build_dir / bg
    lc = r.get("light_color", [[1, 1, 1], [1, 1, 1]])
    lo, hi = _matrix(lc, 2, 3, line, "randomize.light_color")
    if any(a > b for a, b in zip(lo, hi)) or any(x < 0 for x in lo):
        raise _fail(line, "randomize.light_color must be [[low r,g,b],[high r,g,b]] with 0 <= low <= high")
    for key in ("object_pose", "hands"):
        if key in r and not isinstance(r[key], bool):
            raise _fail(line, f"randomize.{key} must be true or false")
    return Randomize(bool(r.get("object_pose", False)), bg_path, (lo, hi), bool(r.get("hands", False)))


def _object_of(text: str, line: int) -> dict:
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise _fail(line, f"not JSON: {e}") from None
    if not isinstance(d, dict):
        raise _fail(line, "must be a JSON object")
    return d


PLAIN_NAME = "a plain name (letters, digits, _ . - [ ])"


def is_plain_name(v) -> bool:
    """Whether `v` may name a file or folder: one safe path component."""
    return isinstance(v, str) and bool(_SAFE_NAME.match(v)) and ".." not in v


def _plain_name(v, line: int, what: str) -> str:
    if not is_plain_name(v):
        raise _fail(line, f"{what} {v!r} must be {PLAIN_NAME}")
    return v


def parse_header(text: str, line: int = 1) -> Header:
    d = _object_of(text, line)
    fmt = d.get("format")
    if fmt == "asmc-render-job/1":
        raise _fail(
            line,
            f"this is an {fmt} file (one line per image), which this renderer no longer reads: "
            f"rebuild with this asmc (asmc build), which writes {JOB_FORMAT}",
        )
    if fmt != JOB_FORMAT:
        raise _fail(line, f"format is {fmt!r}, this renderer reads {JOB_FORMAT!r} (the first line is the header)")
    build_id = _require(d, "build_id", line, "header")
    if not isinstance(build_id, str) or not build_id:
        raise _fail(line, "header.build_id must be a non-empty string")
    return Header(build_id)


def parse_scene(text: str, line: int, build_dir: Path) -> Scene:
    """A scene line, `{"scene": {...}}`; every mesh it names must exist."""
    outer = _object_of(text, line)
    d = _require(outer, "scene", line, "scene line")
    if not isinstance(d, dict):
        raise _fail(line, "scene must be an object")
    state = _plain_name(_require(d, "state", line, "scene"), line, "state")
    cls = _int(_require(d, "class", line, "scene"), line, "class", 0)
    image = _require(d, "image", line, "scene")
    if not isinstance(image, dict):
        raise _fail(line, "image must be an object with width and height")
    width = _int(_require(image, "width", line, "image"), line, "image.width", 1)
    height = _int(_require(image, "height", line, "image"), line, "image.height", 1)
    cam = _require(d, "camera", line, "scene")
    if not isinstance(cam, dict):
        raise _fail(line, "camera must be an object with K, width and height")
    K = _matrix(_require(cam, "K", line, "camera"), 3, 3, line, "camera.K")
    if K[0][0] <= 0 or K[1][1] <= 0 or K[2] != (0.0, 0.0, 1.0) or K[1][0] != 0 or K[0][1] != 0:
        raise _fail(line, "camera.K must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0 (no skew)")
    cam_w = _int(_require(cam, "width", line, "camera"), line, "camera.width", 1)
    cam_h = _int(_require(cam, "height", line, "camera"), line, "camera.height", 1)
    objs = _require(d, "objects", line, "scene")
    if not isinstance(objs, list) or not objs:
        raise _fail(line, "objects must be a non-empty list")
    objects = tuple(_parse_object(o, line, build_dir, i) for i, o in enumerate(objs))
    names = [o.instance for o in objects]
    if len(set(names)) != len(names):
        raise _fail(line, "objects repeat an instance name")
    if not any(o.role in ("assembly", "newest") for o in objects):
        raise _fail(line, "no object has role assembly or newest: nothing to label")
    for o in objects:
        if not o.mesh.is_file():
            raise _fail(line, f"mesh of {o.instance} not found: {o.mesh}")
    min_vis = _int(d.get("min_visible_px", 0), line, "min_visible_px", 0)
    up = (0.0, 0.0, 1.0)
    if "up" in d:
        (up,) = _matrix([d["up"]], 1, 3, line, "up")
        if math.sqrt(sum(x * x for x in up)) < 1e-9:
            raise _fail(line, "up must be a non-zero vector")
    return Scene(
        line=line,
        state=state,
        cls=cls,
        width=width,
        height=height,
        K=K,
        cam_width=cam_w,
        cam_height=cam_h,
        objects=objects,
        randomize=_parse_randomize(d.get("randomize"), line, build_dir),
        min_visible_px=min_vis,
        up=tuple(up),
    )


def parse_image(text: str, line: int, scene: Scene) -> Job:
    """An image record of `scene`, the scene line above it."""
    d = _object_of(text, line)
    job_id = _plain_name(_require(d, "job", line, "image"), line, "job")
    split = _plain_name(_require(d, "split", line, "image"), line, "split")
    state = _require(d, "state", line, "image")
    if state != scene.state:
        raise _fail(line, f"image of state {state!r} follows the scene of {scene.state!r} (line {scene.line})")
    # STATE-NNNN: with each state's scene once, ids are then unique in the file
    # without remembering every one read.
    number = job_id[len(state) + 1 :]
    if not job_id.startswith(f"{state}-") or not number.isdigit():
        raise _fail(line, f"job {job_id!r} must be STATE-NNNN, here {state}-NNNN")
    seed = _int(_require(d, "seed", line, "image"), line, "seed", 0)
    return Job(line=line, job=job_id, split=split, seed=seed, scene=scene)


def parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise ValueError(f"--size wants WIDTHxHEIGHT (e.g. 64x64), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def resized(scene: Scene, width: int, height: int) -> Scene:
    """The scene at another output size: K follows by itself; the visibility threshold scales with the area."""
    area = (width * height) / (scene.width * scene.height)
    return dataclasses.replace(scene, width=width, height=height, min_visible_px=math.ceil(scene.min_visible_px * area))


def parse_shard(text: str) -> tuple[int, int]:
    """`I/N` with 0 <= I < N: shard I holds the images whose 0-based index in the file is I mod N."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--shard wants I/N (e.g. 0/4), got {text!r}")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or i >= n:
        raise ValueError(f"--shard {text}: need 0 <= I < N")
    return i, n


def read_header(jobs_path: Path) -> Header:
    with open(jobs_path, encoding="utf-8") as f:
        return parse_header(f.readline())


def _lines(f) -> Iterator[tuple[int, str, bool]]:
    """The non-empty lines after the header: (line number, text, whether a scene line)."""
    for lineno, text in enumerate(f, start=2):
        if text.strip():
            yield lineno, text, text.startswith(SCENE_START)


def iter_jobs(
    jobs_path: Path,
    build_dir: Path,
    shard: tuple[int, int] | None = None,
    limit: int | None = None,
    size: tuple[int, int] | None = None,
) -> Iterator[Job]:
    """The images of one shard (all without one), at most `limit`, in file order, at `size` if given.

    A generator: it holds one scene at a time. A scene is parsed (and its
    meshes checked) only when one of its images is selected, so a cluster
    task pays only for its own; a build that forgot a mesh is then an
    error, not a silently dropped frame.
    """
    with open(jobs_path, encoding="utf-8") as f:
        parse_header(f.readline())
        states: set[str] = set()
        scene_text: tuple[int, str] | None = None
        scene: Scene | None = None
        index = taken = 0
        for lineno, text, is_scene in _lines(f):
            if is_scene:
                scene_text, scene = (lineno, text), None
                continue
            if scene_text is None:
                raise _fail(lineno, "an image before the first scene line")
            mine = shard is None or index % shard[1] == shard[0]
            index += 1
            if not mine:
                continue
            if limit is not None and taken >= limit:
                return
            if scene is None:
                scene = parse_scene(scene_text[1], scene_text[0], build_dir)
                if size is not None:
                    scene = resized(scene, *size)
                if scene.state in states:
                    raise _fail(scene.line, f"a second scene of state {scene.state!r}")
                states.add(scene.state)
            taken += 1
            yield parse_image(text, lineno, scene)


def iter_scenes(jobs_path: Path, build_dir: Path, states: set[str] | None = None) -> Iterator[Scene]:
    """The scenes of the jobs file (only those of `states`, if given), in file order; their images are skipped.

    A scene not asked for is not parsed; every one is checked to be its state's only scene.
    """
    with open(jobs_path, encoding="utf-8") as f:
        parse_header(f.readline())
        seen: dict[str, int] = {}
        for lineno, text, is_scene in _lines(f):
            if not is_scene:
                continue
            outer = _object_of(text, lineno)
            inner = outer.get("scene")
            state = inner.get("state") if isinstance(inner, dict) else None
            if isinstance(state, str):
                if state in seen:
                    raise _fail(lineno, f"a second scene of state {state!r} (the first on line {seen[state]})")
                seen[state] = lineno
            if states is None or state in states:
                yield parse_scene(text, lineno, build_dir)


def count_images(jobs_path: Path, shard: tuple[int, int] | None = None, limit: int | None = None) -> int:
    """How many images `iter_jobs` yields, from the lines alone (for progress and the report)."""
    with open(jobs_path, encoding="utf-8") as f:
        parse_header(f.readline())
        total = sum(1 for _, _, is_scene in _lines(f) if not is_scene)
    mine = total if shard is None else len(range(shard[0], total, shard[1]))
    return mine if limit is None else min(mine, limit)


def keep_classes(jobs_path: Path, out_path: Path, classes: set[int]) -> int:
    """Write a jobs file of only the images of `classes` (a small experiment's subset); returns how many.

    The header is kept, so the images keep their build id; the other scenes go with their images.
    """
    written = 0
    with open(jobs_path, encoding="utf-8") as f, open(out_path, "w", encoding="utf-8") as out:
        header = f.readline()
        parse_header(header)
        out.write(header)
        keep = False
        for lineno, text, is_scene in _lines(f):
            if is_scene:
                scene = _require(_object_of(text, lineno), "scene", lineno, "scene line")
                keep = isinstance(scene, dict) and scene.get("class") in classes
            if keep:
                out.write(text)
                written += not is_scene
    return written
