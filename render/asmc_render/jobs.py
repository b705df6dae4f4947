"""Reading and checking `asmc-render-job/1` lines (see docs/formats.md#render-jobs).

Everything here is plain Python so that a broken jobs file is reported before
Blender is even imported.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

JOB_FORMAT = "asmc-render-job/1"
ROLES = ("assembly", "newest", "spare")
MESH_SUFFIXES = (".stl", ".obj", ".ply")
# Job ids and split names become file names: keep them to one safe path component.
_SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-\[\]]*$")


class JobError(ValueError):
    """A job line that does not follow the contract; the message names the line."""


@dataclass(frozen=True)
class JobObject:
    instance: str
    mesh: Path  # resolved against the build directory
    pose: tuple[tuple[float, ...], ...]  # 4x4 row-major, metres
    role: str
    look_key: str  # parts that share this key share their colour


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
class Job:
    line: int  # 1-based line in the jobs file, for messages
    job: str
    state: str
    cls: int
    split: str
    seed: int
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
    return JobObject(instance, path, pose, role, _look_key(o, instance, mesh))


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


def parse_job(text: str, line: int, build_dir: Path) -> Job:
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise _fail(line, f"not JSON: {e}") from None
    if not isinstance(d, dict):
        raise _fail(line, "must be a JSON object")
    fmt = d.get("format")
    if fmt != JOB_FORMAT:
        raise _fail(line, f"format is {fmt!r}, this renderer reads {JOB_FORMAT!r}")
    job_id = _require(d, "job", line)
    split = _require(d, "split", line)
    for what, v in (("job", job_id), ("split", split)):
        if not isinstance(v, str) or not _SAFE_NAME.match(v) or ".." in v:
            raise _fail(line, f"{what} {v!r} must be a plain name (letters, digits, _ . - [ ])")
    state = _require(d, "state", line)
    if not isinstance(state, str):
        raise _fail(line, "state must be a string")
    cls = _int(_require(d, "class", line), line, "class", 0)
    seed = _int(_require(d, "seed", line), line, "seed", 0)
    image = _require(d, "image", line)
    if not isinstance(image, dict):
        raise _fail(line, "image must be an object with width and height")
    width = _int(_require(image, "width", line, "image"), line, "image.width", 1)
    height = _int(_require(image, "height", line, "image"), line, "image.height", 1)
    cam = _require(d, "camera", line)
    if not isinstance(cam, dict):
        raise _fail(line, "camera must be an object with K, width and height")
    K = _matrix(_require(cam, "K", line, "camera"), 3, 3, line, "camera.K")
    if K[0][0] <= 0 or K[1][1] <= 0 or K[2] != (0.0, 0.0, 1.0) or K[1][0] != 0 or K[0][1] != 0:
        raise _fail(line, "camera.K must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0 (no skew)")
    cam_w = _int(_require(cam, "width", line, "camera"), line, "camera.width", 1)
    cam_h = _int(_require(cam, "height", line, "camera"), line, "camera.height", 1)
    objs = _require(d, "objects", line)
    if not isinstance(objs, list) or not objs:
        raise _fail(line, "objects must be a non-empty list")
    objects = tuple(_parse_object(o, line, build_dir, i) for i, o in enumerate(objs))
    names = [o.instance for o in objects]
    if len(set(names)) != len(names):
        raise _fail(line, "objects repeat an instance name")
    if not any(o.role in ("assembly", "newest") for o in objects):
        raise _fail(line, "no object has role assembly or newest: nothing to label")
    min_vis = _int(d.get("min_visible_px", 0), line, "min_visible_px", 0)
    up = (0.0, 0.0, 1.0)
    if "up" in d:
        (up,) = _matrix([d["up"]], 1, 3, line, "up")
        if math.sqrt(sum(x * x for x in up)) < 1e-9:
            raise _fail(line, "up must be a non-zero vector")
    return Job(
        line=line,
        job=job_id,
        state=state,
        cls=cls,
        split=split,
        seed=seed,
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


def parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise ValueError(f"--size wants WIDTHxHEIGHT (e.g. 64x64), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def resized(job: Job, width: int, height: int) -> Job:
    """The job at another output size: K follows by itself; the visibility threshold scales with the area."""
    area = (width * height) / (job.width * job.height)
    return dataclasses.replace(job, width=width, height=height, min_visible_px=math.ceil(job.min_visible_px * area))


def parse_shard(text: str) -> tuple[int, int]:
    """`I/N` with 0 <= I < N: shard I holds the jobs whose 0-based line index is I mod N."""
    m = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--shard wants I/N (e.g. 0/4), got {text!r}")
    i, n = int(m.group(1)), int(m.group(2))
    if n < 1 or i >= n:
        raise ValueError(f"--shard {text}: need 0 <= I < N")
    return i, n


def read_jobs(
    jobs_path: Path, build_dir: Path, shard: tuple[int, int] | None = None, limit: int | None = None
) -> list[Job]:
    """Parse the jobs of one shard (all lines without one), at most `limit` of them.

    Lines outside the shard are not parsed, so a cluster task pays only for its own.
    Every mesh a selected job names must exist: a build that forgot one is an
    error, not a silently dropped frame.
    """
    jobs: list[Job] = []
    seen: dict[str, int] = {}
    index = 0
    with open(jobs_path, encoding="utf-8") as f:
        for lineno, text in enumerate(f, start=1):
            if not text.strip():
                continue
            mine = shard is None or index % shard[1] == shard[0]
            index += 1
            if not mine:
                continue
            if limit is not None and len(jobs) >= limit:
                break
            job = parse_job(text, lineno, build_dir)
            if job.job in seen:
                raise _fail(lineno, f"job id {job.job!r} already used on line {seen[job.job]}")
            seen[job.job] = lineno
            for o in job.objects:
                if not o.mesh.is_file():
                    raise _fail(lineno, f"mesh of {o.instance} not found: {o.mesh}")
            jobs.append(job)
    return jobs
