#!/usr/bin/env python3
"""Writes tests/fixtures/prev_state_echo.onnx: a state-aware "detector" that
echoes its previous-state input, for tests/eval_prev_state.rs.

It has the two inputs of a StateYOLO export, `images` [1, 3, 64, 64] and
`prev_state` [1, nc] (nc left open, so one file serves any tables), and one
anchor: a box over the middle half of the input whose class scores are
0.9 x prev_state. So `asmc eval --model` writes, for each image, one box of
the class it fed as the previous state, and none for the all-zeros vector.
The image enters only multiplied by 0, to be an input the graph uses.

    python3 tools/make_prev_state_echo.py [OUT_FILE]   (needs numpy and onnx)
"""

import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.path.insert(0, str(Path(__file__).resolve().parent))
from onnx_fixture import finish  # noqa: E402

SIZE = 64


def build():
    const = lambda name, arr: numpy_helper.from_array(np.asarray(arr), name)  # noqa: E731
    inits = [
        const("box", np.array([[[SIZE / 2], [SIZE / 2], [SIZE / 2], [SIZE / 2]]], dtype=np.float32)),  # [1, 4, 1]
        const("scale", np.array(0.9, dtype=np.float32)),
        const("zero", np.array(0.0, dtype=np.float32)),
        const("axes_2", np.array([2], dtype=np.int64)),
    ]
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),       # []
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
        helper.make_node("Add", ["box", "nothing"], ["box_used"]),
        helper.make_node("Mul", ["prev_state", "scale"], ["scores"]),           # [1, nc]
        helper.make_node("Unsqueeze", ["scores", "axes_2"], ["scores_n1"]),     # [1, nc, 1]
        helper.make_node("Concat", ["box_used", "scores_n1"], ["output0"], axis=1),  # [1, 4+nc, 1]
    ]
    return finish(
        nodes, "prev_state_echo",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIZE, SIZE]),
         helper.make_tensor_value_info("prev_state", TensorProto.FLOAT, [1, "nc"])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, "channels", 1])], inits)


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "tests/fixtures/prev_state_echo.onnx"
    onnx.save(build(), out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
