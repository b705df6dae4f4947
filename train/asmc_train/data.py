"""The build's dataset, as ultralytics reads it, plus each image's state and a previous state for it.

`dataset.yaml` (written by `asmc build`) names the splits and classes; the images and labels are where
the renderer put them (`--data`, by default the build's `dataset/`). The data dict is built here rather
than by ultralytics' `check_det_dataset`, which would try to download a missing dataset and a font.
"""

from __future__ import annotations

import json
import random
import zlib
from pathlib import Path

import torch
import yaml
from ultralytics.data.dataset import YOLODataset

from .graph import RuntimeTables, read_build_file

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".webp"}


class DatasetError(ValueError):
    """dataset.yaml or the rendered images do not fit what training needs."""


# Where asmc-render stamps a dataset with the build its jobs came from (asmc_render.stamp, which this
# package does not import: the two install into different environments).
STAMP = Path("labels") / "asmc-build.json"


def dataset_build_id(data_dir: Path) -> str | None:
    """The build id asmc-render stamped `data_dir` with; None without a readable stamp."""
    try:
        found = json.loads((data_dir / STAMP).read_text(encoding="utf-8")).get("build_id")
    except (OSError, UnicodeDecodeError, ValueError, AttributeError):
        return None
    return found if isinstance(found, str) else None


def _check_builds(
    dataset_yaml: Path, spec: dict, data_dir: Path, tables: RuntimeTables
) -> tuple[str | None, str | None]:
    """The dataset's build id, and a note when it cannot be checked; refuses images or a dataset.yaml of
    another build than the tables: their class numbers may mean other states."""
    ours = tables.raw.get("build_id")
    listed = spec.get("build_id")
    if ours and listed and listed != ours:
        raise DatasetError(
            f"{dataset_yaml} is of build {str(listed)[:12]} but {tables.path} of build {ours[:12]}; "
            "use the dataset.yaml and runtime.json of one build"
        )
    stamped = dataset_build_id(data_dir)
    if stamped is None:
        return ours, (
            f"{data_dir} has no {STAMP} (asmc-render writes one), so its labels cannot be checked against "
            f"the build of {tables.path}"
        )
    if ours and stamped != ours:
        raise DatasetError(
            f"the images in {data_dir} were rendered from build {stamped[:12]}, but {tables.path} is of build "
            f"{ours[:12]}, so their class numbers may mean other states; render this build's jobs into a new "
            "folder (python -m asmc_render --jobs BUILD/render/jobs.jsonl --out DIR) and train with --data DIR"
        )
    return stamped, None


def count_images(folder: Path) -> int:
    return sum(1 for p in folder.glob("*") if p.suffix.lower() in IMAGE_SUFFIXES) if folder.is_dir() else 0


def load_data_dict(dataset_yaml: Path, data_dir: Path, tables: RuntimeTables) -> dict:
    """The ultralytics data dict for the rendered dataset in `data_dir`, checked against the tables.

    A missing or empty `val` split (a tiny render) falls back to `train`, with the reason in
    `data["val_note"]`: the checkpoint chosen as best is then chosen on training images.
    """
    spec = read_build_file(dataset_yaml, yaml.safe_load, yaml.YAMLError, "YAML", DatasetError)
    if not isinstance(spec, dict) or not isinstance(spec.get("names"), dict):
        raise DatasetError(f"{dataset_yaml}: expected a mapping with `names` (index -> state name)")
    names = {int(k): str(v) for k, v in spec["names"].items()}
    nc = int(spec.get("nc", len(names)))
    if sorted(names) != list(range(nc)):
        raise DatasetError(f"{dataset_yaml}: `names` must cover the class indices 0..{nc - 1}")
    if nc != tables.num_states:
        raise DatasetError(
            f"{dataset_yaml} has {nc} classes but {tables.path} has {tables.num_states} states; "
            "use the dataset.yaml and runtime.json of one build"
        )
    build_id, build_note = _check_builds(dataset_yaml, spec, data_dir, tables)
    # The renderer writes `images/SPLIT` under the dataset folder, which dataset.yaml names relative to
    # itself (`dataset/images/SPLIT`); `--data` may point at a dataset folder elsewhere.
    splits = {}
    for split in ("train", "val", "test"):
        splits[split] = (data_dir / "images" / split).resolve() if isinstance(spec.get(split), str) else None
    if splits["train"] is None or count_images(splits["train"]) == 0:
        raise DatasetError(
            f"no training images in {splits['train'] or data_dir}; render the build's jobs first "
            "(python -m asmc_render --jobs BUILD/render/jobs.jsonl --out BUILD/dataset)"
        )
    note = None
    if splits["val"] is None or count_images(splits["val"]) == 0:
        note = f"no images in {splits['val'] or 'the val split'}: validating (and picking best.pt) on the train split"
        splits["val"] = splits["train"]
    data = {
        "path": str(data_dir.resolve()),
        "train": str(splits["train"]),
        "val": str(splits["val"]),
        "nc": nc,
        "names": names,
        "channels": 3,
        "yaml_file": str(dataset_yaml),
        "val_note": note,
        "build_id": build_id,
        "build_note": build_note,
    }
    if splits["test"] is not None and count_images(splits["test"]) > 0:
        data["test"] = str(splits["test"])
    return data


# The training distribution of the previous state (`asmc-train --prev-self`, `--prev-none`; cli.py repeats
# these defaults, since it must not import this module's torch).
PREV_SELF = 0.5
PREV_NONE = 0.0


class PrevStateSampler:
    """The previous state fed with an image of state s, drawn from a documented distribution.

    * s itself with probability `p_self` (what `asmc run` feeds while a state lasts);
    * none (an all-zero `prev_state`) with probability `p_none`;
    * otherwise one of s's predecessors (`RuntimeTables.predecessors`: for a correct state its predecessors
      on the correct graph, for an error state the correct state the error was made in), each with the same
      share of the remaining 1 - p_self - p_none (what `asmc run` feeds right after the user's action). A
      state without predecessors (the start) takes itself there, as the runtime starts from it confirmed.

    `choose(state, u)` maps one uniform number u in [0, 1) to the choice: [0, p_self) is self, [p_self,
    p_self + p_none) none, and the rest is split into equal intervals, one per predecessor in sorted order.
    Training passes a fresh `random.random()`, evaluation a fixed number per image, so both follow the
    same distribution (StateVec's own per-sample skip while training, `--skip-prob`, comes on top of it).
    """

    def __init__(self, predecessors: list[list[int]], p_self: float = PREV_SELF, p_none: float = PREV_NONE):
        if not (0.0 <= p_self <= 1.0 and 0.0 <= p_none <= 1.0 and p_self + p_none <= 1.0 + 1e-9):
            raise ValueError(
                f"previous-state probabilities must be in [0, 1] with a sum <= 1: self {p_self}, none {p_none}"
            )
        self.predecessors = [list(p) for p in predecessors]
        self.p_self = p_self
        self.p_none = p_none

    def probabilities(self, state: int) -> dict[int | None, float]:
        """{previous state (None: none): probability} for an image of `state`."""
        out: dict[int | None, float] = {}
        rest = max(0.0, 1.0 - self.p_self - self.p_none)
        options = self.predecessors[state] or [state]
        for option, p in [(state, self.p_self), (None, self.p_none)] + [(o, rest / len(options)) for o in options]:
            if p > 0:
                out[option] = out.get(option, 0.0) + p
        return out

    def choose(self, state: int, u: float) -> int | None:
        if state < 0:  # an image without a label
            return None
        if u < self.p_self:
            return state
        if u < self.p_self + self.p_none:
            return None
        options = self.predecessors[state] or [state]
        rest = 1.0 - self.p_self - self.p_none
        k = int((u - self.p_self - self.p_none) / rest * len(options)) if rest > 0 else 0
        return options[min(max(k, 0), len(options) - 1)]


def fixed_uniform(name: str) -> float:
    """A number in [0, 1) fixed by a file name: evaluation's draw, the same at every validation."""
    return zlib.crc32(name.encode()) / 2**32


class StateDataset(YOLODataset):
    """YOLODataset whose samples also carry `state` (the image's class) and `prev_state` (one-hot).

    The previous state follows `PrevStateSampler`'s distribution: drawn anew at every visit while
    training (Python's `random`, which ultralytics seeds per run and per worker like its augmentations),
    and fixed per image at evaluation (`fixed_uniform` of its file name) so every validation sees the same
    inputs.
    """

    def __init__(
        self,
        *args,
        predecessors: list[list[int]],
        num_states: int,
        prev_self: float = PREV_SELF,
        prev_none: float = PREV_NONE,
        **kwargs,
    ):
        self.sampler = PrevStateSampler(predecessors, prev_self, prev_none)
        self.num_states = num_states
        super().__init__(*args, **kwargs)

    def image_state(self, index: int) -> int:
        cls = self.labels[index]["cls"]
        return int(cls.reshape(-1)[0]) if len(cls) else -1

    def previous_state(self, index: int, state: int) -> int | None:
        u = random.random() if self.augment else fixed_uniform(Path(self.im_files[index]).name)
        return self.sampler.choose(state, u)

    def __getitem__(self, index: int) -> dict:
        item = super().__getitem__(index)
        state = self.image_state(index)
        prev = self.previous_state(index, state)
        one_hot = torch.zeros(self.num_states)
        if prev is not None:
            one_hot[prev] = 1.0
        item["state"] = torch.tensor(state, dtype=torch.long)
        item["prev_state"] = one_hot
        return item

    @staticmethod
    def collate_fn(batch: list[dict]) -> dict:
        out = YOLODataset.collate_fn(batch)
        out["state"] = torch.stack(list(out["state"]))
        out["prev_state"] = torch.stack(list(out["prev_state"]))
        return out
