#!/usr/bin/env python3
"""Rewrites every PRelu of an ONNX model as a·x + (1 − a)·relu(x), in place.

The same function (PRelu(x) = x for x > 0, a·x otherwise, per channel), in ops that tract ran
with its optimised kernels when fsp-detect used tract: tract lowers PRelu to a comparison and
a select evaluated element by element, and the rewrite made one pass of face_landmark.onnx 1.8×
faster there, with the same outputs to within 1e-5. fsp-detect's own interpreter recognises the
four nodes and runs them as one pass. Called by tools/convert_face_models.sh.

Usage: onnx_prelu.py MODEL.onnx   (needs the `onnx` package)
"""
import sys

import numpy as np
import onnx
from onnx import helper, numpy_helper


def rewrite(path):
    m = onnx.load(path)
    g = m.graph
    inits = {i.name: i for i in g.initializer}
    nodes, n_prelu = [], 0
    for n in g.node:
        if n.op_type != "PRelu":
            nodes.append(n)
            continue
        n_prelu += 1
        x, a_name = n.input
        a = numpy_helper.to_array(inits[a_name]).astype(np.float32)
        b_name = a_name + "_one_minus"
        g.initializer.append(numpy_helper.from_array(1.0 - a, b_name))
        y, p = n.output[0], n.name or n.output[0]
        nodes += [
            helper.make_node("Mul", [x, a_name], [p + "_ax"], name=p + "_ax"),
            helper.make_node("Relu", [x], [p + "_relu"], name=p + "_relu"),
            helper.make_node("Mul", [p + "_relu", b_name], [p + "_brelu"], name=p + "_brelu"),
            helper.make_node("Add", [p + "_ax", p + "_brelu"], [y], name=p + "_sum"),
        ]
    del g.node[:]
    g.node.extend(nodes)
    onnx.checker.check_model(m)
    onnx.save(m, path)
    print(f"{path}: {n_prelu} PRelu rewritten")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    rewrite(sys.argv[1])
