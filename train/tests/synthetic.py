"""A build-shaped folder with a tiny drawn dataset: runtime.json, dataset.yaml and dataset/{images,labels}."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

# A chain S0 -> S1 -> S2 with one error state E0 made from S0 (class 3).
CLASSES = [
    {"index": 0, "state": "S0", "kind": "correct", "name": "start", "next": [1], "errors": [3], "repair": None},
    {"index": 1, "state": "S1", "kind": "correct", "name": "one", "next": [2], "errors": [], "repair": None},
    {"index": 2, "state": "S2", "kind": "correct", "name": "two", "next": [], "errors": [], "repair": None},
    {
        "index": 3,
        "state": "E0",
        "kind": "error",
        "name": "wrong",
        "next": [],
        "errors": [],
        "return_to": 0,
        "then": 1,
        "repair": ["undo it"],
    },
]
COLOURS = [(220, 40, 40), (40, 200, 40), (40, 40, 220), (220, 200, 40)]
BUILD_ID = "5eed" * 16  # as asmc build gives it: in runtime.json, dataset.yaml and the renderer's stamp


def write_build(root: Path, per_class: dict[str, int], size: int = 64, seed: int = 0) -> Path:
    """`per_class`: images per class in each split, e.g. {"train": 4, "val": 1, "test": 1}."""
    rng = np.random.default_rng(seed)
    runtime = {
        "format": "asmc-runtime/1",
        "assembly": "toy",
        "build_id": BUILD_ID,
        "parts": ["a"],
        "classes": [{**c, "present": [1]} for c in CLASSES],
        "start": 0,
        "prev_state_encoding": "one_hot",
        "vote": {"window": 3, "min_agreement": 0.6},
        "input": {"width": 640, "height": 640},
    }
    root.mkdir(parents=True, exist_ok=True)
    (root / "runtime.json").write_text(json.dumps(runtime))
    names = "\n".join(f'  {c["index"]}: "{c["name"]}"' for c in CLASSES)
    (root / "dataset.yaml").write_text(
        f"build_id: {BUILD_ID}\ntrain: dataset/images/train\nval: dataset/images/val\ntest: dataset/images/test\n"
        f"nc: {len(CLASSES)}\nnames:\n{names}\n"
    )
    (root / "dataset" / "labels").mkdir(parents=True, exist_ok=True)
    (root / "dataset" / "labels" / "asmc-build.json").write_text(json.dumps({"build_id": BUILD_ID}))
    for split, n in per_class.items():
        (root / "dataset" / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "dataset" / "labels" / split).mkdir(parents=True, exist_ok=True)
        for c in CLASSES:
            for k in range(n):
                img = np.full((size, size, 3), rng.integers(60, 200), dtype=np.uint8)
                w, h = rng.integers(size // 4, size // 2, size=2)
                x0, y0 = rng.integers(0, size - w), rng.integers(0, size - h)
                img[y0 : y0 + h, x0 : x0 + w] = COLOURS[c["index"]]
                stem = f"{c['state']}-{split}-{k:03d}"
                Image.fromarray(img).save(root / "dataset" / "images" / split / f"{stem}.png")
                cx, cy = (x0 + w / 2) / size, (y0 + h / 2) / size
                (root / "dataset" / "labels" / split / f"{stem}.txt").write_text(
                    f"{c['index']} {cx:.6f} {cy:.6f} {w / size:.6f} {h / size:.6f}\n"
                )
    return root
