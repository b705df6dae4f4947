#!/usr/bin/env python3
"""Makes the runtime test fixtures: tiny ONNX "state detectors" whose outputs
are known in closed form, runtime tables for them, and a frame sequence that
walks through progress, an error, its repair, a skip, a step back, a lost
view and more progress.

The models stand in for YOLOv8/v9 exports. They average the letterboxed
input over its four quadrants; each quadrant is one anchor whose box is the
quadrant and whose class scores are sigmoid(ALPHA - BETA * d2), d2 being the
squared distance of the quadrant's mean colour to the class's prototype
colour. A frame filled with a class's colour is therefore detected as that
class. The state-aware variant adds GAMMA to the logits of the classes that
are plausible after the previous state (itself, its successors, its errors,
an error's return and go-on classes), so an ambiguous colour is resolved by
the previous state, as StateYOLO does. The embedding variant adds a second
output `embedding`: the top-left quadrant's mean colour minus 0.5, unit
length, with `asmc_embedding` statistics whose class means are the
embeddings of the classes' own frames and whose threshold is EMBED_THRESHOLD,
so an orange frame (detected as the red S0, about 0.10 away from it) looks
like no known state.

Deterministic: the same script writes byte-identical files. Run it from the
repository root with a Python that has `onnx`, `numpy` and (for the cross-
check) `onnxruntime`, `pip install onnx numpy onnxruntime==1.31.1`:

    python3 tools/make_runtime_fixtures.py [OUT_DIR]
"""

import json
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("tests/fixtures/runtime")
SIZE = 64  # model input is SIZE x SIZE
FRAME_W, FRAME_H = 128, 96  # 4:3 frames, letterboxed with 8 px bars top and bottom
ALPHA, BETA, GAMMA = 3.0, 8.0, 1.0

STATES = [
    # index, id, kind, name, present, colour (RGB 0..255)
    (0, "S0", "correct", "start", [1, 0, 0, 0], (255, 0, 0)),
    (1, "S1", "correct", "red_on_base", [1, 1, 0, 0], (0, 255, 0)),
    (2, "S2", "correct", "green_on_red", [1, 1, 1, 0], (0, 0, 255)),
    (3, "S3", "correct", "done", [1, 1, 1, 1], (255, 255, 0)),
    (4, "E0", "error", "wrong_location(red)", [1, 1, 0, 0], (255, 0, 255)),
]
NC = len(STATES)
PROTOS = np.array([s[5] for s in STATES], dtype=np.float32) / 255.0


TITLES = {"red": "Put the red block on the base", "green": "Put the green block on the red one",
          "blue": "Put the blue block on top"}


def step(name, to):
    return {"step": name, "title": TITLES[name], "to": to}


def tables():
    classes = [
        {"index": 0, "state": "S0", "kind": "correct", "name": "start",
         "present": STATES[0][4], "next": [1], "errors": [4], "repair": None,
         "done": 0, "steps": [step("red", 1)]},
        {"index": 1, "state": "S1", "kind": "correct", "name": "red_on_base",
         "present": STATES[1][4], "next": [2], "errors": [], "repair": None,
         "done": 1, "steps": [step("green", 2)]},
        {"index": 2, "state": "S2", "kind": "correct", "name": "green_on_red",
         "present": STATES[2][4], "next": [3], "errors": [], "repair": None,
         "done": 2, "steps": [step("blue", 3)]},
        {"index": 3, "state": "S3", "kind": "correct", "name": "done",
         "present": STATES[3][4], "next": [], "errors": [], "repair": None, "done": 3},
        {"index": 4, "state": "E0", "kind": "error", "name": "wrong_location(red)",
         "present": STATES[4][4], "next": [], "errors": [],
         "repair": ["take red off base.b and mount it on base.a"],
         "return_to": 0, "then": 1,
         "cause": {"rule": "std.wrong_location", "category": "execution",
                   "step": "red", "part": "red", "site": "base.b", "expected": "base.a",
                   "message": "red mounted on base.b instead of base.a"},
         "done": 0},
    ]
    for c in classes:
        c["picture"] = f"pictures/{c['state']}.png"
    return {
        "format": "asmc-runtime/1",
        "assembly": "blocks",
        "parts": ["base", "red", "green", "blue"],
        "classes": classes,
        "start": 0,
        "prev_state_encoding": "one_hot",
        "vote": {"window": 3, "min_agreement": 0.6},
        "input": {"width": SIZE, "height": SIZE},
        "steps_total": 3,
    }


def plausible_matrix(t):
    nc = len(t["classes"])
    m = np.zeros((nc, nc), dtype=np.float32)
    for c in t["classes"]:
        p = c["index"]
        targets = {p, *c["next"], *c["errors"]}
        for k in ("return_to", "then"):
            if c.get(k) is not None:
                targets.add(c[k])
        for q in targets:
            m[p, q] = GAMMA
    return m


def quadrant_boxes():
    half = SIZE / 2
    boxes = []
    for row in range(2):
        for col in range(2):
            boxes.append([col * half + half / 2, row * half + half / 2, half, half])
    return np.array(boxes, dtype=np.float32)  # [A=4, 4]


def build_model(state_aware, anchors_first, t, protos=PROTOS, beta=BETA):
    """The colour detector for the tables `t`: class c's prototype colour is
    protos[c] (RGB in 0..1; one out of the cube is never detected)."""
    nc = len(protos)
    const = lambda name, arr: numpy_helper.from_array(np.asarray(arr), name)
    inits = [
        const("protos", protos),                                   # [NC, 3]
        const("alpha", np.array(ALPHA, dtype=np.float32)),
        const("beta", np.array(beta, dtype=np.float32)),
        const("shape_b3a", np.array([1, 3, 4], dtype=np.int64)),
        const("axis_rgb", np.array([3], dtype=np.int64)),
        const("axes_2", np.array([2], dtype=np.int64)),
    ]
    boxes = quadrant_boxes()
    if anchors_first:
        inits.append(const("boxes", boxes[None, :, :]))            # [1, A, 4]
    else:
        inits.append(const("boxes", boxes.T[None, :, :]))          # [1, 4, A]
    nodes = [
        helper.make_node("AveragePool", ["images"], ["pooled"],
                         kernel_shape=[SIZE // 2, SIZE // 2], strides=[SIZE // 2, SIZE // 2]),
        helper.make_node("Reshape", ["pooled", "shape_b3a"], ["colour_ca"]),     # [1, 3, A]
        helper.make_node("Transpose", ["colour_ca"], ["colour_ac"], perm=[0, 2, 1]),  # [1, A, 3]
        helper.make_node("Unsqueeze", ["colour_ac", "axes_2"], ["colour_a1c"]),  # [1, A, 1, 3]
        helper.make_node("Sub", ["colour_a1c", "protos"], ["diff"]),             # [1, A, NC, 3]
        helper.make_node("Mul", ["diff", "diff"], ["sq"]),
        helper.make_node("ReduceSum", ["sq", "axis_rgb"], ["d2"], keepdims=0),   # [1, A, NC]
        helper.make_node("Mul", ["d2", "beta"], ["bd2"]),
        helper.make_node("Sub", ["alpha", "bd2"], ["logit0"]),
    ]
    inputs = [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIZE, SIZE])]
    logits = "logit0"
    if state_aware:
        inputs.append(helper.make_tensor_value_info("prev_state", TensorProto.FLOAT, [1, nc]))
        inits.append(const("plausible", plausible_matrix(t)))
        nodes += [
            helper.make_node("MatMul", ["prev_state", "plausible"], ["prior"]),  # [1, NC]
            helper.make_node("Unsqueeze", ["prior", "axes_1"], ["prior_1n"]),    # [1, 1, NC]
            helper.make_node("Add", ["logit0", "prior_1n"], ["logit1"]),
        ]
        inits.append(const("axes_1", np.array([1], dtype=np.int64)))
        logits = "logit1"
    nodes.append(helper.make_node("Sigmoid", [logits], ["scores_an"]))           # [1, A, NC]
    if anchors_first:
        nodes.append(helper.make_node("Concat", ["boxes", "scores_an"], ["output0"], axis=2))
        out_shape = [1, 4, 4 + nc]
    else:
        nodes.append(helper.make_node("Transpose", ["scores_an"], ["scores_na"], perm=[0, 2, 1]))
        nodes.append(helper.make_node("Concat", ["boxes", "scores_na"], ["output0"], axis=1))
        out_shape = [1, 4 + nc, 4]
    graph = helper.make_graph(
        nodes, "colour_state_detector", inputs,
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, out_shape)], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="asmc-fixtures", producer_version="1")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


EMBED_THRESHOLD = 0.05
NOVEL = {"orange": (255, 100, 0), "dark_red": (235, 20, 10)}  # far from S0; near it
# The walk of `asmc run`: S0 confirmed, an unmodelled change, undone, then progress.
UNMODELLED_WALK = ["S0"] * 3 + ["orange"] * 3 + ["S0"] * 3 + ["S1"] * 3


def add_embedding(model, t):
    """`model` with the output `embedding` [1, 3] and the statistics of `t`'s classes."""
    g = model.graph
    g.initializer.extend([
        numpy_helper.from_array(np.array([0], dtype=np.int64), "anchor_0"),
        numpy_helper.from_array(np.array(0.5, dtype=np.float32), "half"),
        numpy_helper.from_array(np.array([1], dtype=np.int64), "axis_1"),
    ])
    g.node.extend([
        helper.make_node("Gather", ["colour_ac", "anchor_0"], ["tl_1x3"], axis=1),    # [1, 1, 3]
        helper.make_node("Squeeze", ["tl_1x3", "axis_1"], ["tl"]),                     # [1, 3]
        helper.make_node("Sub", ["tl", "half"], ["centred"]),
        helper.make_node("Mul", ["centred", "centred"], ["centred_sq"]),
        helper.make_node("ReduceSum", ["centred_sq", "axis_1"], ["norm_sq"], keepdims=1),
        helper.make_node("Sqrt", ["norm_sq"], ["norm"]),
        helper.make_node("Div", ["centred", "norm"], ["embedding"]),
    ])
    g.output.append(helper.make_tensor_value_info("embedding", TensorProto.FLOAT, [1, 3]))
    classes = [{"class": i, "state": sid, "images": 1,
                "mean": [round(float(v), 6) for v in embedding_of(letterboxed(colour))]}
               for i, sid, _, _, _, colour in STATES]
    stats = {"format": "asmc-embedding/1", "metric": "cosine", "dim": 3, "target_false_alarm": 0.05,
             "threshold": EMBED_THRESHOLD, "calibration": {"split": "val", "images": NC}, "classes": classes}
    helper.set_model_props(model, {"asmc_embedding": json.dumps(stats, sort_keys=True)})
    onnx.checker.check_model(model)
    return model


def embedding_of(x):
    """The embedding output in numpy."""
    h = SIZE // 2
    v = x[0, :, :h, :h].reshape(3, -1).mean(axis=1).astype(np.float64) - 0.5
    return v / np.linalg.norm(v)


def letterboxed(colour):
    """The model input for a uniformly coloured frame: exact for any resize."""
    canvas = np.full((3, SIZE, SIZE), 114 / 255.0, dtype=np.float32)
    scale = min(SIZE / FRAME_H, SIZE / FRAME_W)
    rw, rh = round(FRAME_W * scale), round(FRAME_H * scale)
    px, py = (SIZE - rw) // 2, (SIZE - rh) // 2
    for ch in range(3):
        canvas[ch, py:py + rh, px:px + rw] = colour[ch] / 255.0
    return canvas[None]


def reference(x, prev=None, t=None):
    """The model in numpy: [A, NC] scores."""
    h = SIZE // 2
    means = np.array([[x[0, ch, r * h:(r + 1) * h, c * h:(c + 1) * h].mean() for ch in range(3)]
                      for r in range(2) for c in range(2)], dtype=np.float64)
    d2 = ((means[:, None, :] - PROTOS[None, :, :].astype(np.float64)) ** 2).sum(-1)
    logits = ALPHA - BETA * d2
    if prev is not None:
        logits = logits + (prev @ plausible_matrix(t))[None, :]
    return 1 / (1 + np.exp(-logits))


def png_bytes(w, h, colour):
    """A minimal deterministic PNG encoder (no timestamps, fixed zlib level)."""
    raw = b"".join(b"\x00" + bytes(colour) * w for _ in range(h))
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def write_unmodelled(out, colour_of):
    """Frames of UNMODELLED_WALK, known images (the states' colours, labelled) and novel ones; the
    cosine distance of each novel colour to the class it is detected as."""
    colours = {**colour_of, **NOVEL}
    for sub in ("walk", "known/images", "known/labels", "novel"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(UNMODELLED_WALK):
        (out / "walk" / f"{i:03d}.png").write_bytes(png_bytes(FRAME_W, FRAME_H, colours[name]))
    for i, sid, *_ in STATES:
        (out / "known/images" / f"{sid}.png").write_bytes(png_bytes(FRAME_W, FRAME_H, colour_of[sid]))
        (out / "known/labels" / f"{sid}.txt").write_text(f"{i} 0.5 0.5 1.0 1.0\n")
    novel = {}
    for name, colour in NOVEL.items():
        (out / "novel" / f"{name}.png").write_bytes(png_bytes(FRAME_W, FRAME_H, colour))
        x = letterboxed(colour)
        scores = reference(x)
        cls = int(scores[scores.max(axis=1).argmax()].argmax())
        mean = embedding_of(letterboxed(STATES[cls][5]))
        distance = 1.0 - float(embedding_of(x) @ mean)
        novel[name] = {"class": cls, "distance": round(distance, 6), "far": distance > EMBED_THRESHOLD}
    return novel


# The walk: three frames per state (the vote needs 2 of 3).
SEQUENCE = ["S0"] * 3 + ["E0"] * 3 + ["S1"] * 3 + ["S3"] * 3 + ["S2"] * 3 + [None] * 3 + ["S3"] * 3
BLACK = (0, 0, 0)
AMBIGUOUS = (128, 255, 0)  # between S1 green and S3 yellow, a hair nearer yellow


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    t = tables()
    (OUT / "runtime.json").write_text(json.dumps(t, indent=2) + "\n")
    # Stand-ins for the build's state pictures: a swatch of each state's colour.
    pictures = OUT / "pictures"
    pictures.mkdir(exist_ok=True)
    for _, sid, _, _, _, colour in STATES:
        (pictures / f"{sid}.png").write_bytes(png_bytes(64, 64, colour))
    variants = {
        "colour_yolo.onnx": (False, False),
        "colour_yolo_anchors_first.onnx": (False, True),
        "colour_stateyolo.onnx": (True, False),
    }
    for name, (aware, af) in variants.items():
        (OUT / name).write_bytes(build_model(aware, af, t).SerializeToString())
    (OUT / "colour_yolo_embedding.onnx").write_bytes(add_embedding(build_model(False, False, t), t).SerializeToString())

    frames = OUT / "frames"
    frames.mkdir(exist_ok=True)
    colour_of = {s[1]: s[5] for s in STATES}
    expected = {"frames": [], "ambiguous": {}}
    for i, state in enumerate(SEQUENCE):
        colour = colour_of[state] if state else BLACK
        (frames / f"{i:03d}.png").write_bytes(png_bytes(FRAME_W, FRAME_H, colour))
        scores = reference(letterboxed(colour))
        best = scores.max(axis=1)
        a = int(best.argmax())
        expected["frames"].append({"file": f"frames/{i:03d}.png", "colour": list(colour),
                                   "class": int(scores[a].argmax()), "conf": round(float(best[a]), 6)})
    (OUT / "ambiguous.png").write_bytes(png_bytes(FRAME_W, FRAME_H, AMBIGUOUS))
    x = letterboxed(AMBIGUOUS)
    for label, prev in [("plain", None), ("prev_S0", 0), ("prev_S2", 2)]:
        p = None if prev is None else np.eye(NC, dtype=np.float64)[prev]
        s = reference(x, p, t)[0]
        expected["ambiguous"][label] = {"class": int(s.argmax()), "conf": round(float(s.max()), 6)}
    expected["unmodelled"] = write_unmodelled(OUT / "unmodelled", colour_of)
    (OUT / "expected.json").write_text(json.dumps(expected, indent=2) + "\n")

    try:
        import onnxruntime as ort
    except ImportError:
        print("onnxruntime not installed: skipped the cross-check of the models")
        return
    for name, (aware, af) in variants.items():
        sess = ort.InferenceSession(str(OUT / name), providers=["CPUExecutionProvider"])
        for colour in [colour_of[s] for s in colour_of] + [BLACK, AMBIGUOUS]:
            feeds = {"images": letterboxed(colour)}
            prev = None
            if aware:
                prev = np.eye(NC, dtype=np.float32)[[0]]
                feeds["prev_state"] = prev
            out = sess.run(None, feeds)[0][0]
            scores = out[:, 4:] if af else out[4:, :].T
            ref = reference(feeds["images"], None if prev is None else prev[0].astype(np.float64), t)
            assert np.allclose(scores, ref, atol=1e-5), (name, colour, scores, ref)
    sess = ort.InferenceSession(str(OUT / "colour_yolo_embedding.onnx"), providers=["CPUExecutionProvider"])
    for colour in [*colour_of.values(), *NOVEL.values()]:
        x = letterboxed(colour)
        assert np.allclose(sess.run(["embedding"], {"images": x})[0][0], embedding_of(x), atol=1e-5), colour
    print(f"wrote fixtures to {OUT}; onnxruntime {ort.__version__} agrees with the numpy reference")


if __name__ == "__main__":
    main()
