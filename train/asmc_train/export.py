"""ONNX export in the layout `asmc run` and `asmc eval --model` read (docs/design.md#the-detector-model).

Inputs: `images` [1, 3, H, W] float RGB/255 (letterboxed by the runtime) and, for a state-aware model,
`prev_state` [1, num_states] float one-hot. Output: `output0` [1, 4 + nc, A]: box centre x, y, width,
height in input pixels, then the nc class scores after a sigmoid. With `--embedding`, a second output
`embedding` [1, D]: the SupCon projection of the same pass, unit norm, with the per-class statistics in the
metadata (embedding.py). torch.onnx is called directly because
ultralytics' exporter knows one input only. The TorchScript-based exporter (`dynamo=False`) needs no
extra package.
"""

from __future__ import annotations

import json
import sys
from copy import deepcopy
from pathlib import Path

import torch
from torch import nn
from ultralytics.nn.tasks import load_checkpoint

from .embedding import EMBEDDING_KEY, NO_SUPCON_HEAD, Calibration, EmbeddingGraph, metadata_value, summary_line
from .graph import load_tables, tables_for_model
from .model import StateDetectionModel

OPSET = 17
# The ONNX metadata key `asmc run`, `serve` and `eval --model` compare with the tables' `build_id`.
BUILD_ID_KEY = "asmc_build_id"


class _OnnxGraph(nn.Module):
    def __init__(self, model: StateDetectionModel):
        super().__init__()
        self.model = model

    def forward(self, images, prev_state=None):
        return self.model.predict(images, prev_state=prev_state)


def load_model(checkpoint: Path) -> StateDetectionModel:
    model, _ = load_checkpoint(str(checkpoint))
    if not isinstance(model, StateDetectionModel):
        raise TypeError(f"{checkpoint} holds a {type(model).__name__}, not a model trained by asmc-train")
    return model


def export_onnx(
    model: StateDetectionModel,
    imgsz: int,
    path: Path,
    build_id: str | None = None,
    calibration: Calibration | None = None,
) -> Path:
    """Writes `path` and returns it, with `build_id` in the model's metadata; `model` is not changed.

    `calibration`: export the embedding output too, with the statistics computed on its images.
    """
    m = deepcopy(model).float().cpu().eval()
    if calibration is None:
        m.supcon_head = None  # training only
    elif m.supcon_head is None:
        raise ValueError(NO_SUPCON_HEAD)
    m.criterion = None
    head = m.model[-1]
    head.export, head.format, head.dynamic = True, "onnx", False
    graph = (_OnnxGraph(m) if calibration is None else EmbeddingGraph(m)).eval()
    images = torch.zeros(1, 3, imgsz, imgsz)
    names = ["images"]
    args: tuple = (images,)
    if m.state_aware:
        prev = torch.zeros(1, m.num_states)
        prev[0, 0] = 1.0
        args = (images, prev)
        names.append("prev_state")
    metadata = {BUILD_ID_KEY: build_id} if build_id else {}
    if calibration is not None:
        stats = calibration.statistics(graph, imgsz, m.state_aware)
        metadata[EMBEDDING_KEY] = metadata_value(stats)
        print(summary_line(stats), file=sys.stderr)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".partial")
    with torch.no_grad():
        out = graph(*args)
        out = out if calibration is None else out[0]
        expected = (1, 4 + int(head.nc), out.shape[-1])
        if tuple(out.shape) != expected:
            raise RuntimeError(f"the detector's output is {tuple(out.shape)}, expected {expected}")
        torch.onnx.export(
            graph,
            args,
            str(tmp),
            input_names=names,
            output_names=["output0"] if calibration is None else ["output0", "embedding"],
            opset_version=OPSET,
            dynamo=False,
            do_constant_folding=True,
        )
    if metadata:
        _set_metadata(tmp, metadata)
    tmp.replace(path)  # an interrupted export leaves no half-written model
    return path


def _set_metadata(path: Path, props: dict[str, str]) -> None:
    import onnx

    proto = onnx.load(str(path))
    onnx.helper.set_model_props(proto, props)
    onnx.save(proto, str(path))


def export_run(
    out_dir: Path,
    checkpoint: Path,
    build_dir: Path,
    imgsz: int,
    trained_on: str | None = None,
    embedding: tuple[Path, float] | None = None,
) -> tuple[Path, Path]:
    """model.onnx and runtime.json (the build's tables at the model's input size) in `out_dir`.

    `trained_on` is the build id of the images the run trained on (asmc-train.json): tables of another
    build are refused, since their class numbers may mean other states. `embedding`: (the rendered
    dataset, the target false-alarm rate) to export the embedding output with its statistics.
    """
    model = load_model(checkpoint)
    tables = load_tables(build_dir / "runtime.json")
    if model.state_aware and model.num_states != tables.num_states:
        raise ValueError(f"{checkpoint} knows {model.num_states} states, {tables.path} has {tables.num_states}")
    build_id = tables.raw.get("build_id")
    if trained_on and build_id and trained_on != build_id:
        raise ValueError(
            f"{checkpoint} was trained on images of build {trained_on[:12]}, but {tables.path} is of build "
            f"{build_id[:12]}; export against the tables of the build it was trained on (--build DIR)"
        )
    calibration = Calibration(embedding[0], tables, embedding[1]) if embedding else None
    onnx_path = export_onnx(model, imgsz, out_dir / "model.onnx", build_id or trained_on, calibration)
    tables_path = out_dir / "runtime.json"
    tmp = tables_path.with_name("runtime.json.partial")
    tmp.write_text(json.dumps(tables_for_model(tables, imgsz), indent=2) + "\n", encoding="utf-8")
    tmp.replace(tables_path)
    return onnx_path, tables_path
