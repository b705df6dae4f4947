"""The build's dataset, as ultralytics reads it, plus each image's state and a previous state for it.

`dataset.yaml` (written by `asmc build`) names the splits and classes; the images and labels are where
the renderer put them (`--data`, by default the build's `dataset/`). The data dict is built here rather
than by ultralytics' `check_det_dataset`, which would try to download a missing dataset and a font.
"""

from __future__ import annotations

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


def _images_in(folder: Path) -> int:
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
    splits = {}
    for split in ("train", "val", "test"):
        rel = spec.get(split)
        splits[split] = (data_dir / rel).resolve() if isinstance(rel, str) else None
    if splits["train"] is None or _images_in(splits["train"]) == 0:
        raise DatasetError(
            f"no training images in {splits['train'] or data_dir}; render the build's jobs first "
            "(python -m asmc_render --jobs BUILD/render/jobs.jsonl --out BUILD/dataset)"
        )
    note = None
    if splits["val"] is None or _images_in(splits["val"]) == 0:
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
    }
    if splits["test"] is not None and _images_in(splits["test"]) > 0:
        data["test"] = str(splits["test"])
    return data


class StateDataset(YOLODataset):
    """YOLODataset whose samples also carry `state` (the image's class) and `prev_state` (one-hot).

    Training draws the previous state uniformly from the image's predecessors at every visit (Python's
    `random`, which ultralytics seeds per run and per worker like its augmentations); evaluation takes a
    fixed predecessor per image (by a hash of its file name) so every validation sees the same inputs.
    """

    def __init__(self, *args, predecessors: list[list[int]], num_states: int, **kwargs):
        self.predecessors = predecessors
        self.num_states = num_states
        super().__init__(*args, **kwargs)

    def image_state(self, index: int) -> int:
        cls = self.labels[index]["cls"]
        return int(cls.reshape(-1)[0]) if len(cls) else -1

    def previous_state(self, index: int, state: int) -> int | None:
        options = self.predecessors[state] if state >= 0 else []
        if not options:
            return None
        if self.augment:
            return random.choice(options)
        return options[zlib.crc32(Path(self.im_files[index]).name.encode()) % len(options)]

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
