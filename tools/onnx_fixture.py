"""The last steps of every hand-built ONNX test model: graph, opset 13,
IR version 8 (what tract and ONNX Runtime 1.31 read), the checker."""

import onnx
from onnx import helper


def finish(nodes, name, inputs, outputs, inits):
    graph = helper.make_graph(nodes, name, inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="asmc-fixtures", producer_version="1")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model
