"""Reading and checking `asmc-render-sequence/1` files (see docs/formats.md#sequence-jobs).

`asmc build --sequences N` writes `render/sequences.jsonl` beside `render/jobs.jsonl`: a header, then one line
per sequence, a walk through the extended graph whose states are each held for a number of frames. The
renderer draws every frame with the scene of its state from the jobs file of the same build. Plain Python,
like jobs.py: a broken file is reported before Blender is imported.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from pathlib import Path

from .jobs import (
    PLAIN_NAME,
    JobError,
    Scene,
    _int,
    _object_of,
    _require,
    is_plain_name,
    iter_scenes,
    read_header,
    resized,
)

SEQUENCE_FORMAT = "asmc-render-sequence/1"


class SequenceError(JobError):
    """A sequences file that does not follow the contract, or does not fit its jobs; the message names the line."""


@dataclass(frozen=True)
class SequenceHeader:
    build_id: str  # the jobs header's: the states' scenes come from that build
    fps: int


@dataclass(frozen=True)
class Segment:
    state: str
    cls: int
    frames: int  # >= 1 consecutive frames of this state


@dataclass(frozen=True)
class Sequence:
    line: int  # 1-based line in the sequences file, for messages
    name: str
    seed: int
    segments: tuple[Segment, ...]

    @property
    def frames(self) -> int:
        return sum(s.frames for s in self.segments)


def is_error_state(state: str) -> bool:
    """Whether `state` is an error state. The jobs' scenes do not say (graph.json's `kind` does); asmc names
    correct states `S<n>` and error states `E<n>` (docs/formats.md#states), so the prefix tells."""
    return state.startswith("E")


def _fail(line: int, msg: str) -> SequenceError:
    return SequenceError(f"sequences line {line}: {msg}")


@contextlib.contextmanager
def _sequences_lines():
    """The jobs reader's checks of a line (JSON object, integers, required keys), with the sequences file's line."""
    try:
        yield
    except SequenceError:
        raise
    except JobError as e:
        raise SequenceError(str(e).replace("jobs line", "sequences line", 1)) from None


@_sequences_lines()
def parse_header(text: str, line: int = 1) -> SequenceHeader:
    d = _object_of(text, line)
    fmt = d.get("format")
    if fmt != SEQUENCE_FORMAT:
        raise _fail(line, f"format is {fmt!r}, this renderer reads {SEQUENCE_FORMAT!r} (the first line is the header)")
    build_id = _require(d, "build_id", line, "header")
    if not isinstance(build_id, str) or not build_id:
        raise _fail(line, "header.build_id must be a non-empty string")
    return SequenceHeader(build_id, _int(_require(d, "fps", line, "header"), line, "header.fps", 1))


@_sequences_lines()
def parse_sequence(text: str, line: int) -> Sequence:
    d = _object_of(text, line)
    name = _require(d, "sequence", line, "sequence line")
    if not is_plain_name(name):  # it names a folder, as a job id names files
        raise _fail(line, f"sequence {name!r} must be {PLAIN_NAME}")
    seed = _int(_require(d, "seed", line, "sequence"), line, "seed", 0)
    segs = _require(d, "segments", line, "sequence")
    if not isinstance(segs, list) or not segs:
        raise _fail(line, "segments must be a non-empty list")
    segments = []
    for i, s in enumerate(segs):
        where = f"segments[{i}]"
        if not isinstance(s, dict):
            raise _fail(line, f"{where} must be an object")
        state = _require(s, "state", line, where)
        if not isinstance(state, str) or not state:
            raise _fail(line, f"{where}.state must be a non-empty string")
        cls = _int(_require(s, "class", line, where), line, f"{where}.class", 0)
        frames = _int(_require(s, "frames", line, where), line, f"{where}.frames", 1)
        segments.append(Segment(state, cls, frames))
    return Sequence(line, name, seed, tuple(segments))


def read_sequences(path: Path) -> tuple[SequenceHeader, list[Sequence]]:
    """The header and every sequence (a line each: small), names checked unique."""
    with open(path, encoding="utf-8") as f:
        header = parse_header(f.readline())
        out: list[Sequence] = []
        seen: dict[str, int] = {}
        for lineno, text in enumerate(f, start=2):
            if not text.strip():
                continue
            seq = parse_sequence(text, lineno)
            if seq.name in seen:
                raise _fail(lineno, f"sequence {seq.name!r} again (first on line {seen[seq.name]})")
            seen[seq.name] = lineno
            out.append(seq)
    return header, out


def default_jobs(sequences_path: Path) -> Path:
    """`asmc build` writes the sequences beside the jobs of the same build."""
    return sequences_path.parent / "jobs.jsonl"


def scenes_for(
    header: SequenceHeader,
    sequences: list[Sequence],
    jobs_path: Path,
    build_dir: Path,
    size: tuple[int, int] | None = None,
) -> dict[str, Scene]:
    """The scene of every state the sequences visit, from the jobs file, at `size` if given.

    Refused (SequenceError, naming the sequence's line): jobs of another build, a state without a scene, a
    segment whose class is not its scene's, and a sequence whose states differ in image size.
    """
    jobs_build = read_header(jobs_path).build_id
    if jobs_build != header.build_id:
        raise _fail(
            1,
            f"build_id {header.build_id[:12]} is not that of the jobs {jobs_path} ({jobs_build[:12]}): "
            "render the sequences with the jobs file of the same build",
        )
    wanted = {s.state for q in sequences for s in q.segments}
    scenes = {}
    for scene in iter_scenes(jobs_path, build_dir, wanted):
        scenes[scene.state] = resized(scene, *size) if size else scene
    for q in sequences:
        for i, s in enumerate(q.segments):
            scene = scenes.get(s.state)
            if scene is None:
                raise _fail(q.line, f"segments[{i}]: state {s.state!r} has no scene in {jobs_path}")
            if scene.cls != s.cls:
                raise _fail(
                    q.line,
                    f"segments[{i}]: state {s.state!r} has class {scene.cls} in {jobs_path} "
                    f"(line {scene.line}), not {s.cls}",
                )
        sizes = {(scenes[s.state].width, scenes[s.state].height) for s in q.segments}
        if len(sizes) > 1:
            raise _fail(q.line, f"the states of {q.name} differ in image size: {sorted(sizes)}")
    return scenes


def sequence_line(seq: Sequence) -> str:
    segs = [{"state": s.state, "class": s.cls, "frames": s.frames} for s in seq.segments]
    return json.dumps({"sequence": seq.name, "seed": seq.seed, "segments": segs}, separators=(",", ":")) + "\n"


def kept_segments(segments: tuple[Segment, ...], classes: set[int]) -> tuple[Segment, ...]:
    """The segments of a sequence trained on `classes` only: cut at the first correct state not kept (the
    walk cannot go on without it), error states not kept left out, and neighbours of one state merged."""
    out: list[Segment] = []
    for s in segments:
        if s.cls not in classes:
            if is_error_state(s.state):
                continue
            break
        if out and out[-1].state == s.state:
            out[-1] = Segment(s.state, s.cls, out[-1].frames + s.frames)
        else:
            out.append(s)
    return tuple(out)


def keep_classes(src: Path, dst: Path, classes: set[int]) -> int:
    """Write a sequences file of only the states of `classes` (see `kept_segments`); returns the frames kept.

    The header is kept, so the sequences keep their build id; a sequence left with no frame is left out.
    """
    header_text = Path(src).read_text(encoding="utf-8").split("\n", 1)[0] + "\n"
    _, sequences = read_sequences(src)
    kept = 0
    with open(dst, "w", encoding="utf-8") as out:
        out.write(header_text)
        for q in sequences:
            segments = kept_segments(q.segments, classes)
            if segments:
                q = Sequence(q.line, q.name, q.seed, segments)
                out.write(sequence_line(q))
                kept += q.frames
    return kept
