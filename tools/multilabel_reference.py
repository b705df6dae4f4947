#!/usr/bin/env python3
"""Generates tests/fixtures/multilabel/, the check of `asmc eval --multi-label`
against ultralytics (tests/eval_multilabel.rs, train/tests/test_multilabel_eval.py).

The fixture is a set of fixed raw detector outputs and the labels they are
scored against:

* model.onnx: a "lookup detector" holding a table of raw outputs
  [N, 4+NC, A] (boxes cx cy w h in input pixels, class scores already
  sigmoid-activated, as a YOLOv8/v9 export). Image i is filled with the
  colour (i, 0, 0); the model reads the red value of its first pixel and
  returns row i. So `asmc eval --model` decodes exactly these outputs.
* images/img_II.png (64x64, the model's input size: no letterbox),
  labels/img_II.txt, runtime.json (NC correct states).
* reference.json: what ultralytics computes from the same raw outputs:
  `non_max_suppression(multi_label=True)` (and False), then the metrics of
  its DetectionValidator (match_predictions, ap_per_class) and of the
  YOLOv9-era validators that asmc's `yolo` convention reproduces
  (tools/eval_reference.py's port).

The two validators differ: ultralytics 8.4 matches greedily in confidence
order and ends the precision envelope at the last recall, where the YOLOv9
validators match through np.unique and interpolate to recall 1. The data is
made so that both give the same numbers (no two labels of a class in one
image; every label has a detection of its class on its exact box above the
threshold that no stronger box of its class suppresses, so every class
reaches recall 1 at every IoU threshold in the multi-label run), and this
script checks that they do. NMS runs at IoU 0.7, the validators' default,
so that shifted boxes overlapping a label by 0.5 to 0.7 survive beside its
exact box and take it at the lower thresholds. Boxes are on a
0.25-pixel grid and scores are distinct multiples of 2^-14, so every IoU and
score is exact in float32 on both sides, and no label/box IoU lies within
1e-3 of a matching threshold, so the six decimals asmc writes cannot flip a
match.

Needs numpy, onnx, torch and ultralytics (tools/ci_train.sh's .venv-train):
    .venv-train/bin/python tools/multilabel_reference.py [OUT_DIR]
Deterministic: the same versions write byte-identical files.
"""

import json
import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from eval_reference import yolo_reference  # noqa: E402  (the YOLOv9-era port)

SIZE = 64
NC = 4
N_IMAGES = 16
ANCHORS = 24
CONF = 0.001
IOU = 0.7  # the validators' NMS IoU (ultralytics' `iou` default)
SCALE = 1 << 14  # scores are k / SCALE
THRESHOLDS = np.linspace(0.5, 0.95, 10)


def iou_xywh(a, b):
    """IoU of two (cx, cy, w, h) boxes, float64."""
    ax1, ay1, ax2, ay2 = a[0] - a[2] / 2, a[1] - a[3] / 2, a[0] + a[2] / 2, a[1] + a[3] / 2
    bx1, by1, bx2, by2 = b[0] - b[2] / 2, b[1] - b[3] / 2, b[0] + b[2] / 2, b[1] + b[3] / 2
    iw = max(0.0, min(ax2, bx2) - max(ax1, bx1))
    ih = max(0.0, min(ay2, by2) - max(ay1, by1))
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter) if inter > 0 else 0.0


def grid_box(rng, wmin=10.0, wmax=26.0):
    """A box inside the image, its centre on a 0.25 px grid, sizes on 0.5 px."""
    w = rng.integers(int(wmin * 2), int(wmax * 2) + 1) / 2
    h = rng.integers(int(wmin * 2), int(wmax * 2) + 1) / 2
    cx = rng.integers(int(w / 2 * 4), int((SIZE - w / 2) * 4) + 1) / 4
    cy = rng.integers(int(h / 2 * 4), int((SIZE - h / 2) * 4) + 1) / 4
    return [cx, cy, w, h]


def shifted(rng, box):
    """The box moved by up to 6 px, kept inside the image."""
    cx, cy, w, h = box
    cx = min(max(cx + rng.integers(-24, 25) / 4, w / 2), SIZE - w / 2)
    cy = min(max(cy + rng.integers(-24, 25) / 4, h / 2), SIZE - h / 2)
    return [cx, cy, w, h]


def near_threshold(labels, box):
    return any(np.abs(THRESHOLDS - iou_xywh(l[1], box)).min() < 1e-3 for l in labels)


def image_outputs(rng, scores):
    """Labels [(cls, box)] and anchors [(box, [NC scores])] of one image."""
    n_labels = int(rng.integers(1, 4))
    classes = rng.choice(NC, size=n_labels, replace=False)
    labels = []
    while len(labels) < n_labels:
        box = grid_box(rng)
        if all(iou_xywh(box, l[1]) < 0.05 for l in labels):
            labels.append((int(classes[len(labels)]), box))
    anchors = []

    def anchor(box, hot):
        """Scores below the threshold except the classes of `hot`."""
        s = [scores.low() for _ in range(NC)]
        for c, kind in hot.items():
            s[c] = scores.take(kind)
        anchors.append((box, s))

    for c, box in labels:
        other = int(rng.choice([k for k in range(NC) if k != c]))
        if rng.random() < 0.5:
            # The right class best; a second class on the same box is a
            # duplicate that only multi-label keeps (a false positive).
            anchor(box, {c: "high", other: "mid"} if rng.random() < 0.7 else {c: "high"})
        else:
            # Another class best: single-label misses the label,
            # multi-label finds it with the lower score.
            anchor(box, {other: "high", c: "mid"})
        for _ in range(int(rng.integers(0, 4))):
            # Shifted copies. Overlapping the exact box beyond the NMS IoU,
            # weaker than it in the label's class: suppressed by it. Less:
            # of any strength, kept; a stronger one that overlaps the label
            # by 0.5 or more takes it at the low IoU thresholds.
            moved = shifted(rng, box)
            if near_threshold(labels, moved) or abs(iou_xywh(moved, box) - IOU) < 1e-3:
                continue
            if iou_xywh(moved, box) > IOU:
                anchor(moved, {c: "low_above"} if rng.random() < 0.5 else {c: "low_above", other: "mid"})
            else:
                anchor(moved, {c: "high"} if rng.random() < 0.5 else {c: "mid", other: "low_above"})
    while len(anchors) < ANCHORS:
        # Elsewhere (IoU < 0.4 with every label, so they suppress no exact
        # box): clutter, and false positives of one or two classes.
        box = grid_box(rng, 6.0, 20.0)
        if any(iou_xywh(box, l[1]) >= 0.4 for l in labels):
            continue
        if rng.random() < 0.5:
            anchor(box, {})  # clutter below the threshold
        else:
            k = int(rng.integers(0, NC))
            anchor(box, {k: "mid"} if rng.random() < 0.5 else {k: "low_above", (k + 1) % NC: "low_above"})
    order = rng.permutation(len(anchors))
    return labels, [anchors[i] for i in order]


class Scores:
    """Distinct scores k / SCALE above the threshold, drawn without
    replacement by band; and scores below it, which may repeat."""

    def __init__(self, rng):
        self.rng = rng
        lo = int(CONF * SCALE) + 1  # the smallest k with k / SCALE > CONF
        pool = {"low_above": (lo, 600), "mid": (600, 9000), "high": (9000, SCALE - 1)}
        self.free = {name: list(rng.permutation(np.arange(a, b))) for name, (a, b) in pool.items()}

    def take(self, kind):
        return int(self.free[kind].pop()) / SCALE

    def low(self):
        return int(self.rng.integers(1, int(CONF * SCALE) + 1)) / SCALE


def make_data(seed=19):
    rng = np.random.default_rng(seed)
    scores = Scores(rng)
    table = np.zeros((N_IMAGES, 4 + NC, ANCHORS), dtype=np.float32)
    all_labels = []
    for i in range(N_IMAGES):
        labels, anchors = image_outputs(rng, scores)
        for a, (box, s) in enumerate(anchors):
            table[i, :4, a] = box
            table[i, 4:, a] = s
        all_labels.append(labels)
    return table, all_labels


def stem(i):
    return f"img_{i:02d}"


def label_rows(labels):
    """Normalised label rows [cls, cx, cy, w, h]: exact binary fractions."""
    return [[int(c)] + [float(v) / SIZE for v in box] for c, box in labels]


# ---------------------------------------------------------------- ultralytics


def ultralytics_reference(table, all_labels, multi_label):
    """Both validators' metrics of ultralytics' NMS on the raw outputs."""
    os.environ.setdefault("YOLO_OFFLINE", "1")
    from types import SimpleNamespace

    import torch
    from ultralytics.models.yolo.detect import DetectionValidator
    from ultralytics.utils.metrics import ap_per_class, box_iou
    from ultralytics.utils.nms import non_max_suppression
    from ultralytics.utils.ops import xywh2xyxy

    validator = SimpleNamespace(iouv=torch.linspace(0.5, 0.95, 10))
    tps, confs, pcls, tcls, images = [], [], [], [], []
    for i, labels in enumerate(all_labels):
        out = non_max_suppression(torch.from_numpy(table[i:i + 1].copy()), CONF, IOU,
                                  multi_label=multi_label, max_det=300)[0]
        cls = torch.tensor([c for c, _ in labels], dtype=torch.float32)
        bboxes = xywh2xyxy(torch.tensor([r[1:] for r in label_rows(labels)], dtype=torch.float32)) * SIZE
        pred_cls, conf = out[:, 5], out[:, 4]
        if len(out):
            tp = DetectionValidator.match_predictions(validator, pred_cls, cls, box_iou(bboxes, out[:, :4]))
        else:
            tp = torch.zeros((0, 10), dtype=torch.bool)
        tps.append(tp.numpy())
        confs.append(conf.numpy())
        pcls.append(pred_cls.numpy())
        tcls.append(cls.numpy())
        # The same detections as asmc would read them, for the YOLOv9 port.
        xyxy = out[:, :4].double().numpy() / SIZE
        preds = [[int(c), (x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1, float(s)]
                 for (x1, y1, x2, y2), s, c in zip(xyxy, conf.numpy(), pred_cls.numpy())]
        images.append((stem(i), label_rows(labels), preds))
    ap, classes = ap_per_class(np.concatenate(tps), np.concatenate(confs), np.concatenate(pcls),
                               np.concatenate(tcls))[5:7]
    current = {"map50": float(ap[:, 0].mean()), "map50_95": float(ap.mean()),
               "per_class": [{"class": int(c), "ap50": float(ap[k, 0]), "ap50_95": float(ap[k].mean())}
                             for k, c in enumerate(classes)]}
    return {"ultralytics_validator": current, "yolov9_validator": yolo_reference(images),
            "predictions": sum(len(p) for _, _, p in images)}


def references(table, all_labels):
    import torch
    import ultralytics

    return {
        "generator": "tools/multilabel_reference.py",
        "ultralytics": ultralytics.__version__,
        "torch": torch.__version__.split("+")[0],
        "conf": CONF,
        "iou": IOU,
        "multi_label": ultralytics_reference(table, all_labels, True),
        "single_label": ultralytics_reference(table, all_labels, False),
    }


# ---------------------------------------------------------------- files


def build_model(table):
    from onnx import TensorProto, helper, numpy_helper
    from onnx_fixture import finish

    const = lambda name, arr: numpy_helper.from_array(np.asarray(arr), name)  # noqa: E731
    inits = [
        const("table", table),
        const("starts", np.zeros(4, dtype=np.int64)),
        const("ends", np.ones(4, dtype=np.int64)),
        const("shape_1", np.array([1], dtype=np.int64)),
        const("levels", np.array(255.0, dtype=np.float32)),
    ]
    nodes = [
        helper.make_node("Slice", ["images", "starts", "ends"], ["first_pixel"]),  # [1, 1, 1, 1]
        helper.make_node("Reshape", ["first_pixel", "shape_1"], ["red"]),          # [1]
        helper.make_node("Mul", ["red", "levels"], ["red_255"]),
        helper.make_node("Round", ["red_255"], ["red_int"]),
        helper.make_node("Cast", ["red_int"], ["row"], to=TensorProto.INT64),
        helper.make_node("Gather", ["table", "row"], ["output0"], axis=0),          # [1, 4+NC, A]
    ]
    return finish(
        nodes, "lookup_detector",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIZE, SIZE])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + NC, ANCHORS])], inits)


def tables():
    names = ["start", "one", "two", "done"]
    classes = [{"index": k, "state": f"S{k}", "kind": "correct", "name": names[k],
                "present": [1], "next": [k + 1] if k + 1 < NC else [], "errors": [], "repair": None}
               for k in range(NC)]
    return {"format": "asmc-runtime/1", "assembly": "lookup", "parts": ["base"], "classes": classes,
            "start": 0, "prev_state_encoding": "one_hot", "vote": {"window": 1, "min_agreement": 1.0},
            "input": {"width": SIZE, "height": SIZE}}


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE.parent / "tests/fixtures/multilabel"
    import onnx
    from make_runtime_fixtures import png_bytes

    table, all_labels = make_data()
    ref = references(table, all_labels)
    ml = ref["multi_label"]
    diff = max(abs(ml["ultralytics_validator"][k] - ml["yolov9_validator"][k]) for k in ("map50", "map50_95"))
    assert diff < 1e-12, f"the two validators disagree on the multi-label run by {diff}"
    assert ml["ultralytics_validator"]["map50"] > ref["single_label"]["yolov9_validator"]["map50"], \
        "the fixture should show multi-label's gain"
    for sub in ("images", "labels"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for i, labels in enumerate(all_labels):
        (out / "images" / f"{stem(i)}.png").write_bytes(png_bytes(SIZE, SIZE, (i, 0, 0)))
        text = "".join(" ".join(repr(v) for v in row) + "\n" for row in label_rows(labels))
        (out / "labels" / f"{stem(i)}.txt").write_text(text)
    onnx.save(build_model(table), out / "model.onnx")
    (out / "runtime.json").write_text(json.dumps(tables(), indent=2) + "\n")
    (out / "reference.json").write_text(json.dumps(ref, indent=2) + "\n")
    print(f"wrote {out}: multi-label mAP50 {ml['ultralytics_validator']['map50']:.4f}, "
          f"single-label {ref['single_label']['yolov9_validator']['map50']:.4f}")


if __name__ == "__main__":
    main()
