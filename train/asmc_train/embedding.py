"""The embedding output and the per-class statistics the runtime compares it with (`asmc-train --embedding`).

The runtime flags a confirmed detection whose embedding is far from its class as `unmodelled`. What it
needs from training: the SupCon projection as a second ONNX output, and, in the model's metadata under
`asmc_embedding` (docs/formats.md), each class's mean embedding over the validation images and one cosine
distance threshold, chosen so that a fraction `target_false_alarm` of the validation images would be
flagged, each image measured against the mean of the other images of its state. The statistics are
computed with the exported graph's PyTorch twin on the images as the runtime preprocesses them, so that
they describe the numbers the runtime will see.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from .data import IMAGE_SUFFIXES, DatasetError
from .graph import RuntimeTables

EMBEDDING_KEY = "asmc_embedding"
FORMAT = "asmc-embedding/1"
DEFAULT_FALSE_ALARM = 0.05
PAD_VALUE = 114  # the runtime's letterbox grey (src/runtime/preprocess.rs), ultralytics' too
BATCH = 16
DECIMALS = 6
DEGENERATE_THRESHOLD = 1e-4  # a cosine distance at float32's rounding of the runtime's dot products
NO_SUPCON_HEAD = "--embedding exports the SupCon projection head, which this model lacks: train with --supcon"


class EmbeddingGraph(nn.Module):
    """The exported graph with the embedding: (`output0`, `embedding`) of one forward pass.

    `model` must be the export-ready copy (eval mode, head in export mode, SupCon head kept).
    """

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, images, prev_state=None):
        m = self.model
        out, feature = m._run(images, prev_state=prev_state, capture=m.supcon_layer)
        return out, m.supcon_head(feature)


def threshold_for(distances: list[float], false_alarm: float) -> float:
    """The smallest T such that at most a fraction `false_alarm` of `distances` is greater than T.

    With the N distances sorted ascending, that is d[ceil((1 - F) N) - 1]: 20 distances at F = 0.05 give
    the 19th smallest, leaving one (5 %) above it.
    """
    if not distances:
        raise ValueError("no distances to choose a threshold from")
    if not 0.0 <= false_alarm < 1.0:
        raise ValueError(f"the target false-alarm rate must be in [0, 1), got {false_alarm}")
    d = sorted(distances)
    # The epsilon keeps (1 - 0.05) * 20 = 19.000000000000004 from rounding up to 20.
    k = math.ceil((1.0 - false_alarm) * len(d) - 1e-9)
    return d[max(k, 1) - 1]


def letterbox(path: Path, size: int) -> np.ndarray:
    """The runtime's input for an image file: (3, size, size) float32 RGB / 255, letterboxed.

    As src/runtime/preprocess.rs: scale min(size/h, size/w), sides rounded, bilinear (OpenCV's
    INTER_LINEAR, which the runtime reproduces), centred with the odd pixel right/bottom, grey 114.
    """
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"{path}: not an image OpenCV can read")
    h, w = bgr.shape[:2]
    r = min(size / h, size / w)
    rw, rh = min(max(round(w * r), 1), size), min(max(round(h * r), 1), size)
    if (rw, rh) != (w, h):
        bgr = cv2.resize(bgr, (rw, rh), interpolation=cv2.INTER_LINEAR)
    canvas = np.full((size, size, 3), PAD_VALUE, dtype=np.uint8)
    x0, y0 = (size - rw) // 2, (size - rh) // 2
    canvas[y0 : y0 + rh, x0 : x0 + rw] = bgr
    return np.ascontiguousarray(canvas[:, :, ::-1].transpose(2, 0, 1), dtype=np.float32) / 255.0


def labelled_images(data_dir: Path, split: str) -> list[tuple[Path, int]]:
    """(image, state) of the split's images in name order; the state is the first label's class, as
    training reads it (`StateDataset.image_state`); an image without a label has none and is left out."""
    images = data_dir / "images" / split
    found = []
    for path in sorted(images.glob("*")) if images.is_dir() else []:
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        label = data_dir / "labels" / split / f"{path.stem}.txt"
        lines = label.read_text(encoding="utf-8").split() if label.is_file() else []
        if lines:
            found.append((path, int(float(lines[0]))))
    return found


@dataclass(frozen=True)
class Calibration:
    """Where the statistics come from: the rendered dataset, its tables, the target false-alarm rate."""

    data_dir: Path
    tables: RuntimeTables
    false_alarm: float = DEFAULT_FALSE_ALARM

    def images(self) -> tuple[str, list[tuple[Path, int]]]:
        """The validation split's labelled images; the training split's where no state has two in val
        (a tiny render: an image is measured against the others of its state), with the split named in
        the statistics."""
        for split in ("val", "train"):
            found = labelled_images(self.data_dir, split)
            states = [s for _, s in found]
            if any(states.count(s) > 1 for s in set(states)):
                return split, found
        raise DatasetError(
            f"no state has two labelled images in {self.data_dir / 'images' / 'val'} (nor in train) for the "
            "embedding statistics; pass the rendered dataset the model was trained on (asmc-train --data DIR), "
            "or render more images a state (asmc build --samples N)"
        )

    def statistics(self, graph: EmbeddingGraph, imgsz: int, state_aware: bool) -> dict:
        """The `asmc_embedding` metadata: one forward pass of `graph` per image.

        A state-aware model gets the image's own state as the previous state, what the runtime feeds
        while a state lasts. The embedding does not depend on it (layer `supcon_layer` comes before
        StateVec), but `output0` of the same pass needs one.
        """
        split, items = self.images()
        n = self.tables.num_states
        for path, state in items:
            if not 0 <= state < n:
                raise DatasetError(f"{path}: class {state} is not one of the {n} states of {self.tables.path}")
        zs = []
        with torch.no_grad():
            for start in range(0, len(items), BATCH):
                chunk = items[start : start + BATCH]
                images = torch.from_numpy(np.stack([letterbox(p, imgsz) for p, _ in chunk]))
                states = torch.tensor([s for _, s in chunk])
                prev = torch.eye(n)[states] if state_aware else None
                zs.append(graph(images, prev)[1].double())
        z = torch.cat(zs)
        labels = torch.tensor([s for _, s in items])
        classes, means, distances = [], {}, []
        for c in sorted(set(labels.tolist())):
            members = z[labels == c]
            total = members.sum(0)
            means[c] = nn.functional.normalize(total, dim=0)
            classes.append({"class": c, "state": self.tables.classes[c].state, "images": len(members)})
            # Each image against the mean of the others (leave one out): measured against a mean it is
            # part of, an image looks nearer than a new frame will, and a state of one image would be at 0.
            # A state of one image has no others and no distance. Clamped: -0.0 stays out of the JSON.
            if len(members) > 1:
                others = nn.functional.normalize(total[None] - members, dim=1)
                distances += [max(0.0, 1.0 - float(v)) for v in (members * others).sum(1)]
        threshold = threshold_for(distances, self.false_alarm)
        for entry in classes:
            entry["mean"] = [round(float(v), DECIMALS) for v in means[entry["class"]]]
        return {
            "format": FORMAT,
            "metric": "cosine",
            "dim": int(z.shape[1]),
            "target_false_alarm": self.false_alarm,
            "threshold": round(threshold, DECIMALS),
            "calibration": {"split": split, "images": len(items), "distances": len(distances)},
            "classes": classes,
        }


def metadata_value(stats: dict) -> str:
    """The metadata string: compact JSON, keys in the documented order."""
    return json.dumps(stats, separators=(",", ":"))


def summary_line(stats: dict) -> str:
    """What the export says of the statistics; a warning too when the embeddings hardly differ, which
    leaves the runtime a threshold that nearly every frame exceeds."""
    c = stats["calibration"]
    split = "validation" if c["split"] == "val" else f"{c['split']} (too few validation images)"
    line = (
        f"asmc-train: embedding statistics of {c['images']} {split} images over {len(stats['classes'])} "
        f"classes; threshold {stats['threshold']:g} (target false-alarm {stats['target_false_alarm']:g})"
    )
    if stats["threshold"] < DEGENERATE_THRESHOLD:
        line += (
            f"\nasmc-train: warning: the images of a state have (nearly) the same embedding (threshold below "
            f"{DEGENERATE_THRESHOLD:g}): the SupCon head has not learned to tell images apart yet, and `asmc run` "
            "would report most frames as unmodelled; train longer"
        )
    return line
