"""Real labelled images (`asmc-train --real DIR`): the layout read, checked against the tables, and the
seeded share of them mixed into the synthetic training split (the paper's table 3).

The layout is docs/formats.md's "Real images": `data.yaml` (optional `names`, each class number of the
label files -> a build state id such as S0 or E12), `images/SPLIT/` and `labels/SPLIT/` with one YOLO
label file per image. Only the `train` split is read here; `val` and `test` stay apart (`asmc eval
--real` scores the test split).

An image's state, which the previous-state input and SupCon need, is the class of its boxes, as for a
rendered image; boxes of different states in one image are an error (one state per image is what those
labels mean), and an empty label file marks a background image (no state, like an unlabelled render).
A missing label file is an error: it is more often a lost file than a background image.
"""

from __future__ import annotations

import random
import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from .data import IMAGE_SUFFIXES, DatasetError
from .graph import RuntimeTables

DEFAULT_FRACTION = 0.05  # the paper's 5 %
NEAREST = 3  # nearest state names listed for an unknown one


class RealDataError(DatasetError):
    """The real-image folder does not fit the layout or the build's tables."""


@dataclass(frozen=True)
class RealImage:
    image: Path
    labels: tuple[str, ...]  # YOLO lines with the build's class indices
    state: int  # the class of its boxes; -1 for a background image


def edit_distance(a: str, b: str) -> int:
    """Levenshtein distance, case-insensitive (`s0` is one typo from `S0`, not two)."""
    a, b = a.lower(), b.lower()
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, cb in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (ca != cb))
    return row[-1]


def nearest_states(name: str, tables: RuntimeTables) -> list[str]:
    states = [c.state for c in tables.classes]
    return sorted(states, key=lambda s: (edit_distance(name, s), s))[:NEAREST]


def unknown_state(number: int, name: str, tables: RuntimeTables) -> str:
    """Why `name` is no state id: a state's name in its place, or a typo (with the nearest ids)."""
    named = next((c for c in tables.classes if c.name == name), None)
    if named is not None:
        s = named.state
        return f"class {number} names {name!r}, the name of state {s}: `names` holds state ids; write {s}"
    return (
        f"class {number} names {name!r}, which is no state of {tables.path}; "
        f"nearest state ids: {', '.join(nearest_states(name, tables))}"
    )


def class_map(real_dir: Path, tables: RuntimeTables) -> dict[int, int] | None:
    """Label class number -> build class index, from data.yaml's `names`; None: the numbers are indices."""
    path = real_dir / "data.yaml"
    if not path.is_file():
        return None
    try:
        spec = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise RealDataError(f"{path}: not readable YAML ({e})") from None
    if spec is None:
        return None
    if not isinstance(spec, dict):
        raise RealDataError(f"{path}: not a mapping; write `names: [STATE_ID, ...]`, or leave data.yaml out")
    names = spec.get("names")
    if names is None:
        return None
    if isinstance(names, list):
        names = dict(enumerate(names))
    if not isinstance(names, dict) or not all(isinstance(k, int) and k >= 0 for k in names):
        raise RealDataError(f"{path}: `names` must be a list of state ids or a map {{class number: state id}}")
    by_state = {c.state: c.index for c in tables.classes}
    out = {}
    for number, name in sorted(names.items()):
        name = str(name)
        if name not in by_state:
            raise RealDataError(f"{path}: {unknown_state(number, name, tables)}")
        out[number] = by_state[name]
    return out


def _parse_labels(label: Path, mapping: dict[int, int] | None, num_states: int) -> tuple[tuple[str, ...], int]:
    try:
        text = label.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RealDataError(
            f"{label}: missing; every real image needs its label file (an empty one marks an image without boxes)"
        ) from None
    except (OSError, UnicodeDecodeError) as e:
        raise RealDataError(f"{label}: not readable ({e})") from None
    lines, states = [], set()
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        fields = line.split()
        try:
            number, box = int(fields[0]), [float(v) for v in fields[1:]]
        except ValueError:
            number, box = None, []
        if number is None or len(box) != 4 or not all(0.0 <= v <= 1.0 for v in box):
            raise RealDataError(f"{label}:{n}: expected `class cx cy w h` with an integer class and [0, 1] box")
        if mapping is None:
            index = number if 0 <= number < num_states else None
            known = f"class indices 0..{num_states - 1} of the build (no `names` in data.yaml)"
        else:
            index = mapping.get(number)
            known = f"the classes data.yaml names: {sorted(mapping)}"
        if index is None:
            raise RealDataError(f"{label}:{n}: class {number} is out of range; known are {known}")
        states.add(index)
        lines.append(" ".join([str(index), *fields[1:]]))
    if len(states) > 1:
        raise RealDataError(
            f"{label}: boxes of {len(states)} states ({sorted(states)}); an image shows one state, "
            "so label it with that state's class only"
        )
    return tuple(lines), states.pop() if states else -1


def read_split(real_dir: Path, split: str, tables: RuntimeTables) -> list[RealImage]:
    """The split's images in file-name order, their labels mapped to the build's class indices."""
    folder = real_dir / "images" / split
    if not folder.is_dir():
        return []
    mapping = class_map(real_dir, tables)
    images = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    stems = [p.stem for p in images]
    twins = sorted({s for s in stems if stems.count(s) > 1})
    if twins:
        raise RealDataError(
            f"{folder}: images {', '.join(twins[:5])} have two files each; one label file cannot serve both"
        )
    out = []
    for image in images:
        lines, state = _parse_labels(real_dir / "labels" / split / f"{image.stem}.txt", mapping, tables.num_states)
        out.append(RealImage(image, lines, state))
    return out


def real_count(fraction: float, synthetic: int) -> int:
    """round(F x N), halves up (Python's round() would take 2.5 to 2)."""
    return int(fraction * synthetic + 0.5)


def choose(images: list[RealImage], fraction: float, synthetic: int, seed: int) -> list[RealImage]:
    """round(fraction x synthetic) of `images`, drawn without replacement with `seed`, in file-name order."""
    wanted = real_count(fraction, synthetic)
    if wanted > len(images):
        enough = len(images) / synthetic if synthetic else 0.0
        raise RealDataError(
            f"--real-fraction {fraction} of {synthetic} synthetic images asks for {wanted} real training images, "
            f"but there are {len(images)}; add photos or pass --real-fraction {enough:.4f} or less"
        )
    picked = random.Random(seed).sample(range(len(images)), wanted)
    return [images[i] for i in sorted(picked)]


def recorded(images: list[RealImage], names: list[str]) -> list[RealImage]:
    """The images a run recorded (`--resume`: the same selection), each of which must still be there."""
    by_name = {i.image.name: i for i in images}
    lost = [n for n in names if n not in by_name]
    if lost:
        raise RealDataError(f"the run trained on real images that are gone: {', '.join(lost[:5])}")
    return [by_name[n] for n in names]


def stage(images: list[RealImage], dest: Path) -> Path:
    """Copies the images and writes their mapped labels to dest/{images,labels}/train, which ultralytics
    pairs by path; returns the image folder. A previous stage is replaced."""
    if dest.exists():
        shutil.rmtree(dest)
    image_dir, label_dir = dest / "images" / "train", dest / "labels" / "train"
    image_dir.mkdir(parents=True)
    label_dir.mkdir(parents=True)
    for item in images:
        shutil.copyfile(item.image, image_dir / item.image.name)
        text = "".join(f"{line}\n" for line in item.labels)
        (label_dir / f"{item.image.stem}.txt").write_text(text, encoding="utf-8")
    return image_dir


def mix(
    real_dir: Path, fraction: float, synthetic: int, seed: int, tables: RuntimeTables, chosen: list[str], dest: Path
) -> tuple[Path, list[str]]:
    """The staged real training images (see `stage`) and their file names: those `chosen` by an earlier
    start of the run (`--resume`), else a fresh seeded draw."""
    images = read_split(real_dir, "train", tables)
    if not images:
        raise RealDataError(f"no images in {real_dir / 'images' / 'train'}: the real training split is empty")
    picked = recorded(images, chosen) if chosen else choose(images, fraction, synthetic, seed)
    return stage(picked, dest), [i.image.name for i in picked]
