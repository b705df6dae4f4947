"""What a Python user would write instead of `asmc run`: OpenCV decoding, a
numpy letterbox (OpenCV's bilinear resize, as ultralytics' LetterBox), ONNX
Runtime inference, numpy decoding and class-wise NMS, and a port of asmc's
sliding-window vote and state tracker (src/runtime/vote.rs, tracker.rs), so
both sides do the same work and can be checked to give the same answers.
"""

import json
import math
import time
from collections import deque

import cv2
import numpy as np

PAD = 114


def letterbox(rgb, width, height):
    """NCHW float32 input in 0..1 and the (scale_x, scale_y, pad_x, pad_y) used."""
    h, w = rgb.shape[:2]
    r = min(height / h, width / w)
    nw, nh = min(max(round(w * r), 1), width), min(max(round(h * r), 1), height)
    px, py = (width - nw) // 2, (height - nh) // 2
    canvas = np.full((height, width, 3), PAD, np.uint8)
    canvas[py:py + nh, px:px + nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
    x = canvas.transpose(2, 0, 1)[None].astype(np.float32) / np.float32(255)  # as ultralytics: im /= 255
    return np.ascontiguousarray(x), (nw / w, nh / h, px, py, w, h)


def read_rgb(path):
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"cannot decode {path}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def decode_nms(out, nc, conf, iou, max_det=300):
    """Detections (class, conf, x1, y1, x2, y2) strongest first, ties by anchor,
    from a `[1, 4+nc, A]` output; the same arithmetic as src/runtime/decode.rs."""
    out = out[0]
    scores = out[4:4 + nc]
    best = scores.max(0)
    idx = np.nonzero(best > np.float32(conf))[0]
    if idx.size == 0:
        return np.zeros((0,), np.int64), np.zeros((0,), np.float32), np.zeros((0, 4), np.float32)
    conf_k = best[idx]
    cls_k = scores[:, idx].argmax(0)
    cx, cy, w, h = out[0, idx], out[1, idx], out[2, idx], out[3, idx]
    half = np.float32(2)
    boxes = np.stack([cx - w / half, cy - h / half, cx + w / half, cy + h / half], 1)
    order = np.argsort(-conf_k, kind="stable")
    boxes, conf_k, cls_k = boxes[order], conf_k[order], cls_k[order]
    area = np.maximum(boxes[:, 2] - boxes[:, 0], 0) * np.maximum(boxes[:, 3] - boxes[:, 1], 0)
    alive = np.ones(len(order), bool)
    kept = []
    for i in range(len(order)):
        if not alive[i]:
            continue
        kept.append(i)
        if len(kept) == max_det:
            break
        rest = slice(i + 1, None)
        b = boxes[rest]
        iw = np.maximum(np.minimum(boxes[i, 2], b[:, 2]) - np.maximum(boxes[i, 0], b[:, 0]), 0)
        ih = np.maximum(np.minimum(boxes[i, 3], b[:, 3]) - np.maximum(boxes[i, 1], b[:, 1]), 0)
        inter = iw * ih
        union = area[i] + area[rest] - inter
        with np.errstate(divide="ignore", invalid="ignore"):
            ious = np.where(union > 0, inter / union, np.float32(0))
        alive[rest] &= ~((cls_k[rest] == cls_k[i]) & (ious > np.float32(iou)))
    kept = np.array(kept, np.int64)
    return cls_k[kept], conf_k[kept], boxes[kept]


def boxes_to_frame(boxes, geom):
    sx, sy, px, py, w, h = geom
    out = np.empty_like(boxes, dtype=np.float64)
    out[:, [0, 2]] = np.clip((boxes[:, [0, 2]] - px) / sx, 0, w)
    out[:, [1, 3]] = np.clip((boxes[:, [1, 3]] - py) / sy, 0, h)
    return out.astype(np.float32)


class SlidingVote:
    def __init__(self, window, min_agreement, nc):
        self.window = max(window, 1)
        share = min(max(min_agreement, 5e-324), 1.0) if math.isfinite(min_agreement) else 1.0
        self.needed = min(max(math.ceil(share * self.window - 1e-9), 1), self.window)
        self.frames = deque()
        self.counts = [0] * nc
        self.empty = 0

    def push(self, c):
        if c is not None and c >= len(self.counts):
            c = None
        if len(self.frames) == self.window:
            old = self.frames.popleft()
            if old is None:
                self.empty -= 1
            else:
                self.counts[old] -= 1
        self.frames.append(c)
        if c is None:
            self.empty += 1
        else:
            self.counts[c] += 1
        if len(self.frames) == self.window and self.empty == self.window:
            return ("nostate", None)
        best = None
        for f in reversed(self.frames):
            if f is None:
                continue
            n = self.counts[f]
            if best is None or n > best[1]:
                best = (f, n)
        if best is not None and best[1] >= self.needed:
            return ("winner", best[0])
        return ("undecided", None)


class Tracker:
    def __init__(self, tables, window=None, min_agreement=None):
        self.t = tables
        self.classes = tables["classes"]
        nc = len(self.classes)
        self.vote = SlidingVote(window or tables["vote"]["window"],
                                min_agreement or tables["vote"]["min_agreement"], nc)
        self.confirmed = tables["start"]
        self.lost = False
        self.frame = 0
        self.reach = []
        for start in range(nc):
            row = [False] * nc
            stack = list(self.classes[start].get("next", []))
            while stack:
                c = stack.pop()
                if not row[c]:
                    row[c] = True
                    stack.extend(self.classes[c].get("next", []))
            self.reach.append(row)

    def state(self, c):
        return self.classes[c]["state"]

    def step(self, det, t_ms):
        if det is not None and det[0] >= len(self.classes):
            det = None
        frame = self.frame
        self.frame += 1
        kind, c = self.vote.push(None if det is None else det[0])
        event = None
        if kind == "winner" and c != self.confirmed:
            frm, self.confirmed, self.lost = self.confirmed, c, False
            event = self.classify(frm, c)
        elif kind == "winner":
            self.lost = False
        elif kind == "nostate" and not self.lost:
            self.lost = True
            event = {"event": "unknown", "from": self.state(self.confirmed)}
        rec = {"frame": frame, "t_ms": t_ms,
               "detected": None if det is None else {"class": det[0], "state": self.state(det[0]),
                                                     "conf": det[1]},
               "confirmed": self.state(self.confirmed)}
        if event:
            rec.update(event)
        return rec

    def classify(self, frm, to):
        cl = self.classes
        target = cl[to]
        base = {"from": self.state(frm), "to": self.state(to)}
        if target["kind"] == "error":
            cause = target.get("cause") or {}
            return {"event": "error", **base, "state": target["state"], "rule": cause.get("rule"),
                    "category": cause.get("category"), "message": error_message(target),
                    "repair": target.get("repair") or ([cause["repair"]] if cause.get("repair") else [])}
        src = cl[frm]
        if src["kind"] == "error":
            if to in (src.get("return_to"), src.get("then")):
                return {"event": "repaired", **base}
            if src.get("return_to") is not None:
                frm = src["return_to"]
        if to in cl[frm].get("next", []):
            kind = "progress"
        elif self.reach[frm][to]:
            kind = "skip"
        elif self.reach[to][frm] or to == frm:
            kind = "back"
        else:
            mounted = lambda c: sum(1 for p in cl[c]["present"] if p)  # noqa: E731
            kind = "skip" if mounted(to) > mounted(frm) else "back"
        return {"event": kind, **base}


def error_message(cls):
    cause = cls.get("cause")
    if cause is None:
        return cls["name"]
    if cause.get("message"):
        return cause["message"]
    m = f"{cause['rule']}: {cause['part']} in step {cause['step']}"
    if cause.get("site"):
        m += f" at {cause['site']}"
    if cause.get("expected"):
        m += f" (expected {cause['expected']})"
    return m


def t_ms(i, fps):
    return math.floor(i * 1000.0 / fps * 10.0 + 0.5) / 10.0


class Pipeline:
    """One stream: a session of ONNX Runtime on one thread, as asmc's."""

    def __init__(self, model, tables, conf=0.25, iou=0.45, threads=1):
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = ort.InferenceSession(str(model), opts, providers=["CPUExecutionProvider"])
        self.input = self.session.get_inputs()[0].name
        self.tables = tables
        self.nc = len(tables["classes"])
        self.w, self.h = tables["input"]["width"], tables["input"]["height"]
        self.conf, self.iou = conf, iou
        self.tracker = Tracker(tables)
        self.last_infer_s = 0.0

    def infer(self, x):
        t0 = time.perf_counter()
        out = self.session.run(None, {self.input: x})[0]
        self.last_infer_s = time.perf_counter() - t0
        return out

    def frame(self, i, path, fps=30.0):
        x, geom = letterbox(read_rgb(path), self.w, self.h)
        out = self.infer(x)
        cls, conf, boxes = decode_nms(out, self.nc, self.conf, self.iou)
        boxes = boxes_to_frame(boxes, geom)
        det = (int(cls[0]), float(conf[0])) if len(cls) else None
        return json.dumps(self.tracker.step(det, t_ms(i, fps)))
