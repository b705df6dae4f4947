#!/usr/bin/env python3
"""Generates the evaluation fixtures of tests/eval_reference.rs and their
reference numbers.

For each dataset under OUT (default tests/fixtures/eval) it writes YOLO text
files (labels/STEM.txt `cls cx cy w h`, predictions/STEM.txt
`cls cx cy w h conf`), reads them back exactly as `asmc eval` does (union of
stems, sorted; file order kept), and records in reference.json:

* "coco": pycocotools' COCOeval (bbox, areaRng all, maxDets 100) on the
  normalised boxes (x = cx - w/2, image size 1): stats[1]/stats[0] overall
  and, per category with ground truth, the mean of eval['precision'].
* "yolo": the YOLOv5/v8/v9 validators' match_predictions + ap_per_class,
  re-implemented here in numpy from ultralytics' metrics.py/validator.py.
  Where ultralytics is not deterministic (numpy's default argsort on ties in
  confidence or IoU) this uses a stable sort; IoUs are computed in float64
  and rounded to float32, the dtype of the validators' tensors.

Needs numpy and pycocotools (the YOLO functions numpy alone):
  python3 -m venv venv && venv/bin/pip install numpy pycocotools
  venv/bin/python tools/eval_reference.py
"""

import argparse
import contextlib
import io
import json
import shutil
from pathlib import Path

import numpy as np

# ---------------------------------------------------------------- data sets


def clip01(v):
    return float(min(1.0, max(0.0, v)))


def random_box(rng, wmin, wmax):
    w = rng.uniform(wmin, wmax)
    h = rng.uniform(wmin, wmax)
    return [rng.uniform(w / 2, 1 - w / 2), rng.uniform(h / 2, 1 - h / 2), w, h]


def jitter(rng, box, rel):
    cx, cy, w, h = box
    s = rel * min(w, h)
    return [clip01(cx + rng.normal(0, s)), clip01(cy + rng.normal(0, s)),
            clip01(w * (1 + rng.normal(0, rel))), clip01(h * (1 + rng.normal(0, rel)))]


def random_dataset(seed, n_images, n_classes, labels_per_image, clutter, conf_decimals,
                   dup_prob=0.05, miss_prob=0.15, wrong_class_prob=0.08, no_label_file_prob=0.05):
    """Random boxes with jittered detections, misses, wrong classes,
    duplicates and low-confidence clutter."""
    rng = np.random.default_rng(seed)
    images = {}
    for i in range(n_images):
        labels, preds = [], []
        for _ in range(rng.integers(labels_per_image[0], labels_per_image[1] + 1)):
            c = int(rng.integers(n_classes))
            box = random_box(rng, 0.03, 0.4)
            labels.append([c] + box)
            if rng.random() < miss_prob:
                continue
            pc = int(rng.integers(n_classes)) if rng.random() < wrong_class_prob else c
            conf = round(float(rng.beta(5, 2)), conf_decimals)
            pbox = jitter(rng, box, float(rng.uniform(0.02, 0.3)))
            preds.append([pc] + pbox + [conf])
            if rng.random() < dup_prob:
                # A duplicate of the same box: same or different confidence.
                dconf = conf if rng.random() < 0.5 else round(float(rng.random()), conf_decimals)
                preds.append([pc] + pbox + [dconf])
        for _ in range(rng.integers(clutter[0], clutter[1] + 1)):
            preds.append([int(rng.integers(n_classes))] + random_box(rng, 0.02, 0.3)
                         + [round(float(rng.uniform(0.001, 0.4)), conf_decimals)])
        stem = f"img_{i:05d}"
        has_label_file = rng.random() >= no_label_file_prob or labels
        images[stem] = (labels if has_label_file else None, preds if preds or rng.random() < 0.5 else None)
    return images


def quantized_dataset(seed, n_images):
    """Boxes on a 1/16 grid and three confidence levels: exact ties in IoU
    and in confidence everywhere, IoUs exactly at thresholds."""
    rng = np.random.default_rng(seed)
    images = {}
    g = 1 / 16
    for i in range(n_images):
        labels, preds = [], []
        for _ in range(rng.integers(1, 7)):
            w = g * int(rng.integers(2, 7))
            h = g * int(rng.integers(2, 7))
            cx = w / 2 + g * int(rng.integers(0, int(round((1 - w) / g)) + 1))
            cy = h / 2 + g * int(rng.integers(0, int(round((1 - h) / g)) + 1))
            c = int(rng.integers(3))
            labels.append([c, cx, cy, w, h])
            for _ in range(rng.integers(0, 3)):
                dx = g * int(rng.integers(-1, 2))
                dw = g * int(rng.integers(-1, 2))
                preds.append([c, clip01(cx + dx), cy, clip01(w + dw), h,
                              float(rng.choice([0.25, 0.5, 0.75]))])
        images[f"q{i:03d}"] = (labels, preds)
    return images


def edge_case_dataset():
    """Hand-made cases, one image each."""
    images = {}
    a = [0.3, 0.3, 0.2, 0.2]
    # An image without labels (empty file) but with predictions.
    images["bg_empty_label_file"] = ([], [[0, 0.5, 0.5, 0.2, 0.2, 0.9], [1, 0.2, 0.2, 0.1, 0.1, 0.5]])
    # An image with predictions and no label file at all.
    images["bg_no_label_file"] = (None, [[0, 0.7, 0.7, 0.2, 0.2, 0.5]])
    # Labels without a prediction file.
    images["missed_no_prediction_file"] = ([[0, 0.5, 0.5, 0.3, 0.3], [2, 0.2, 0.8, 0.1, 0.1]], None)
    # Class 3 is labelled but never predicted; class 4 predicted, never labelled.
    images["class_never_predicted"] = ([[3, 0.5, 0.5, 0.4, 0.4], [0] + a], [[0] + a + [0.8], [4, 0.5, 0.5, 0.4, 0.4, 0.7]])
    # Ties in confidence within an image and across images.
    images["ties_1"] = ([[0, 0.2, 0.2, 0.2, 0.2], [0, 0.7, 0.7, 0.2, 0.2]],
                        [[0, 0.2, 0.2, 0.2, 0.2, 0.5], [0, 0.5, 0.5, 0.1, 0.1, 0.5], [0, 0.7, 0.71, 0.2, 0.2, 0.5]])
    images["ties_2"] = ([[0, 0.4, 0.4, 0.3, 0.3]],
                        [[0, 0.9, 0.9, 0.1, 0.1, 0.5], [0, 0.4, 0.4, 0.3, 0.3, 0.5]])
    # Duplicates of one box: the same prediction three times, one label twice.
    images["duplicate_predictions"] = ([[1] + a], [[1] + a + [0.6]] * 3)
    images["duplicate_labels"] = ([[1] + a, [1] + a], [[1] + a + [0.6], [1, 0.31, 0.3, 0.2, 0.2, 0.4]])
    # IoU exactly 0.5 and 0.75 (dyadic coordinates) and a zero-width box.
    images["iou_on_threshold"] = (
        [[2, 0.25, 0.5, 0.5, 0.5], [2, 0.75, 0.5, 0.5, 0.5]],
        [[2, 0.125, 0.5, 0.25, 0.5, 0.3], [2, 0.6875, 0.5, 0.375, 0.5, 0.3], [2, 0.5, 0.5, 0.0, 0.5, 0.2]])
    # YOLO's match_predictions does not give a detection its second choice.
    images["second_choice"] = ([[0, 0.30, 0.5, 0.2, 0.2], [0, 0.36, 0.5, 0.2, 0.2]],
                               [[0, 0.31, 0.5, 0.2, 0.2, 0.7], [0, 0.30, 0.5, 0.2, 0.2, 0.6]])
    # More than maxDets = 100 predictions of one class in one image, the true
    # positives ranked below the cut.
    rng = np.random.default_rng(5)
    many = [[0] + random_box(rng, 0.02, 0.1) + [round(0.5 + 0.4 * k / 130, 6)] for k in range(130)]
    truth = [[0, 0.1 + 0.08 * k, 0.9, 0.05, 0.05] for k in range(8)]
    many += [t + [0.1 + 0.01 * k] for k, t in enumerate(truth)]
    images["more_than_max_dets"] = (truth, many)
    # Tie order in confidence decides the AP: across images (image order),
    # within an image (file order), and a score that ties only in float32.
    images["tie_order_a"] = ([[5, 0.2, 0.2, 0.2, 0.2]], [[5, 0.8, 0.8, 0.1, 0.1, 0.5]])
    images["tie_order_b"] = ([[5, 0.2, 0.2, 0.2, 0.2]], [[5, 0.2, 0.2, 0.2, 0.2, 0.5]])
    images["tie_order_c"] = ([[5, 0.5, 0.5, 0.2, 0.2]], [[5, 0.5, 0.5, 0.2, 0.2, 0.500000001]])
    images["tie_order_in_file"] = ([[6, 0.2, 0.2, 0.2, 0.2], [6, 0.6, 0.6, 0.2, 0.2]],
                                   [[6, 0.9, 0.9, 0.1, 0.1, 0.5], [6, 0.2, 0.2, 0.2, 0.2, 0.5]])
    # A detection with equal IoU to two labels: pycocotools gives it the
    # later one, and so do ultralytics' reversed argsort; each choice changes
    # which of the two detections end up true positives.
    images["iou_tie_two_labels"] = ([[7, 0.25, 0.5, 0.5, 0.25], [7, 0.375, 0.5, 0.5, 0.25]],
                                    [[7, 0.3125, 0.5, 0.5, 0.25, 0.8], [7, 0.25, 0.5, 0.5, 0.25, 0.7]])
    # maxDets caps each category of an image on its own: a class-9 hit at
    # low score survives 120 class-8 predictions above it.
    crowd = [[8] + random_box(rng, 0.02, 0.1) + [round(0.6 + 0.3 * k / 120, 6)] for k in range(120)]
    images["max_dets_per_category"] = ([[9, 0.5, 0.5, 0.3, 0.3], [8, 0.1, 0.1, 0.05, 0.05]],
                                       crowd + [[9, 0.5, 0.5, 0.3, 0.3, 0.05]])
    # Boxes touching the image border.
    images["border"] = ([[1, 0.05, 0.05, 0.1, 0.1], [1, 0.95, 0.5, 0.1, 1.0]],
                        [[1, 0.05, 0.05, 0.1, 0.1, 1.0], [1, 0.95, 0.5, 0.1, 0.9, 0.0]])
    return images


DATASETS = {
    "random_small": lambda: random_dataset(1, 40, 4, (0, 6), (0, 4), 3),
    "random_crowded": lambda: random_dataset(2, 25, 3, (8, 30), (0, 60), 2, dup_prob=0.2),
    "quantized": lambda: quantized_dataset(3, 30),
    "edge_cases": edge_case_dataset,
}

# ------------------------------------------------------------------ files


def write_files(root, images):
    if root.exists():
        shutil.rmtree(root)
    (root / "labels").mkdir(parents=True)
    (root / "predictions").mkdir(parents=True)
    for stem, (labels, preds) in images.items():
        if labels is not None:
            (root / "labels" / f"{stem}.txt").write_text(
                "".join(f"{int(r[0])} " + " ".join(repr(float(v)) for v in r[1:]) + "\n" for r in labels))
        if preds is not None:
            (root / "predictions" / f"{stem}.txt").write_text(
                "".join(f"{int(r[0])} " + " ".join(repr(float(v)) for v in r[1:]) + "\n" for r in preds))


def read_folder(folder, fields):
    out = {}
    for path in sorted(folder.glob("*.txt")):
        rows = []
        for line in path.read_text().splitlines():
            parts = line.split()
            if not parts:
                continue
            assert len(parts) == fields, (path, line)
            rows.append([int(parts[0])] + [float(p) for p in parts[1:]])
        out[path.stem] = rows
    return out


def read_dataset(root):
    """As asmc reads it: the union of stems, sorted; rows in file order."""
    labels = read_folder(root / "labels", 5)
    preds = read_folder(root / "predictions", 6)
    stems = sorted(set(labels) | set(preds))
    return [(s, labels.get(s, []), preds.get(s, [])) for s in stems]


# ------------------------------------------------------------------ COCO


def coco_dicts(images):
    """Ground truth and detections as pycocotools takes them, on the normalised
    boxes; also the class-index bound (categories are 1..bound)."""
    classes = sorted({r[0] for _, l, p in images for r in l + p})
    bound = max(classes) + 1
    gt = {"images": [], "annotations": [], "categories": [{"id": c + 1} for c in range(bound)]}
    dets = []
    for i, (_, labels, preds) in enumerate(images):
        gt["images"].append({"id": i + 1})
        for c, cx, cy, w, h in labels:
            gt["annotations"].append({"id": len(gt["annotations"]) + 1, "image_id": i + 1, "category_id": c + 1,
                                      "bbox": [cx - w / 2, cy - h / 2, w, h], "area": w * h, "iscrowd": 0})
        for c, cx, cy, w, h, conf in preds:
            dets.append({"image_id": i + 1, "category_id": c + 1, "bbox": [cx - w / 2, cy - h / 2, w, h],
                         "score": conf})
    return gt, dets, bound


def coco_summary(ev, bound):
    """mAP50, mAP50-95 and per-class AP of an evaluated and accumulated
    COCOeval (pycocotools' or one with the same `eval` and `stats`)."""
    precision = ev.eval["precision"][:, :, :, 0, 2]  # T x R x K at area all, maxDets 100
    per_class = []
    for k in range(bound):
        p = precision[:, :, k]
        if (p > -1).any():
            per_class.append({"class": k, "ap50": float(np.mean(p[0])), "ap50_95": float(np.mean(p))})
    return {"map50": float(ev.stats[1]), "map50_95": float(ev.stats[0]), "per_class": per_class}


def coco_reference(images):
    # Imported here, so that the YOLO half of this file (which
    # tools/multilabel_reference.py reuses) needs numpy alone.
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    gt, dets, bound = coco_dicts(images)
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = gt
        coco_gt.createIndex()
        coco_dt = coco_gt.loadRes(dets)
        ev = COCOeval(coco_gt, coco_dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return {**coco_summary(ev, bound),
            "iou_thresholds": ev.params.iouThrs.tolist(), "recall_thresholds": ev.params.recThrs.tolist()}


# ------------------------------------------------------------------ YOLO

IOUV = np.array([0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95], dtype=np.float32)


def xywh2xyxy(b):
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    dw, dh = b[:, 2] / 2, b[:, 3] / 2
    return np.stack([b[:, 0] - dw, b[:, 1] - dh, b[:, 0] + dw, b[:, 1] + dh], 1)


def box_iou(box1, box2):
    """L x D IoU as ultralytics' box_iou (without its 1e-7 px^2), in float64."""
    a1, a2 = box1[:, None, :2], box1[:, None, 2:]
    b1, b2 = box2[None, :, :2], box2[None, :, 2:]
    inter = (np.minimum(a2, b2) - np.maximum(a1, b1)).clip(0).prod(2)
    union = (a2 - a1).prod(2) + (b2 - b1).prod(2) - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(inter > 0, inter / union, 0.0)


def match_predictions(pred_classes, true_classes, iou):
    correct = np.zeros((pred_classes.shape[0], IOUV.shape[0])).astype(bool)
    correct_class = true_classes[:, None] == pred_classes
    iou = iou * correct_class
    for i, threshold in enumerate(IOUV):
        matches = np.nonzero(iou >= threshold)
        matches = np.array(matches).T
        if matches.shape[0]:
            if matches.shape[0] > 1:
                matches = matches[iou[matches[:, 0], matches[:, 1]].argsort(kind="stable")[::-1]]
                matches = matches[np.unique(matches[:, 1], return_index=True)[1]]
                matches = matches[np.unique(matches[:, 0], return_index=True)[1]]
            correct[matches[:, 1].astype(int), i] = True
    return correct


def compute_ap(recall, precision):
    mrec = np.concatenate(([0.0], recall, [1.0]))
    mpre = np.concatenate(([1.0], precision, [0.0]))
    mpre = np.flip(np.maximum.accumulate(np.flip(mpre)))
    x = np.linspace(0, 1, 101)
    return np.trapezoid(np.interp(x, mrec, mpre), x)


def ap_per_class(tp, conf, pred_cls, target_cls, eps=1e-16):
    i = np.argsort(-conf, kind="stable")
    tp, conf, pred_cls = tp[i], conf[i], pred_cls[i]
    unique_classes, nt = np.unique(target_cls, return_counts=True)
    ap = np.zeros((unique_classes.shape[0], tp.shape[1]))
    for ci, c in enumerate(unique_classes):
        i = pred_cls == c
        n_l = nt[ci]
        n_p = i.sum()
        if n_p == 0 or n_l == 0:
            continue
        fpc = (1 - tp[i]).cumsum(0)
        tpc = tp[i].cumsum(0)
        recall = tpc / (n_l + eps)
        precision = tpc / (tpc + fpc)
        for j in range(tp.shape[1]):
            ap[ci, j] = compute_ap(recall[:, j], precision[:, j])
    return ap, unique_classes.astype(int)


def yolo_reference(images):
    tps, confs, pcls, tcls = [], [], [], []
    for _, labels, preds in images:
        true_classes = np.array([r[0] for r in labels], dtype=np.int64)
        tcls.append(true_classes)
        if not preds:
            continue
        pred_classes = np.array([r[0] for r in preds], dtype=np.int64)
        if labels:
            iou = box_iou(xywh2xyxy([r[1:5] for r in labels]), xywh2xyxy([r[1:5] for r in preds]))
            tps.append(match_predictions(pred_classes, true_classes, iou.astype(np.float32)))
        else:
            tps.append(np.zeros((len(preds), IOUV.shape[0]), dtype=bool))
        confs.append(np.array([r[5] for r in preds], dtype=np.float32))
        pcls.append(pred_classes)
    cat = lambda parts, shape, dtype: np.concatenate(parts) if parts else np.zeros(shape, dtype=dtype)
    ap, classes = ap_per_class(cat(tps, (0, 10), bool), cat(confs, (0,), np.float32),
                               cat(pcls, (0,), np.int64), cat(tcls, (0,), np.int64))
    return {"map50": float(ap[:, 0].mean()), "map50_95": float(ap.mean()),
            "per_class": [{"class": int(c), "ap50": float(ap[k, 0]), "ap50_95": float(ap[k].mean())}
                          for k, c in enumerate(classes)]}


# ------------------------------------------------------------------ main


def counts(images):
    labels, preds = {}, {}
    for _, l, p in images:
        for r in l:
            labels[r[0]] = labels.get(r[0], 0) + 1
        for r in p:
            preds[r[0]] = preds.get(r[0], 0) + 1
    return labels, preds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "tests/fixtures/eval")
    args = parser.parse_args()
    for name, make in DATASETS.items():
        root = args.out / name
        write_files(root, make())
        images = read_dataset(root)
        n_labels, n_preds = counts(images)
        ref = {"dataset": name, "images": len(images), "coco": coco_reference(images),
               "yolo": yolo_reference(images)}
        for conv in ("coco", "yolo"):
            for row in ref[conv]["per_class"]:
                row["labels"] = n_labels.get(row["class"], 0)
                row["predictions"] = n_preds.get(row["class"], 0)
        (root / "reference.json").write_text(json.dumps(ref, indent=1) + "\n")
        print(f"{name}: {len(images)} images, coco mAP50 {ref['coco']['map50']:.6f} "
              f"mAP50-95 {ref['coco']['map50_95']:.6f}, yolo mAP50 {ref['yolo']['map50']:.6f} "
              f"mAP50-95 {ref['yolo']['map50_95']:.6f}")


if __name__ == "__main__":
    main()
