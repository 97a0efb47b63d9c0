"""Exact rewrite of a denoiser graph for batch-1 shapes: with H = 4 the U-Net's deeper levels run
on length 2 and 1, where a kernel-5 convolution (padding 2) only ever touches its middle 3 or 1
taps. Slicing those weights changes no output (up to float summation order) and cuts the bytes
each denoiser call reads. Used to measure the idea (docs/PERFORMANCE.md); not part of the bundle
contract.

    .venv/bin/python policy/scripts/slice_convs.py IN.onnx OUT.onnx
"""

import sys

import numpy as np
import onnx
from onnx import helper, numpy_helper, shape_inference


def main(src: str, dst: str) -> None:
    m = onnx.load(src)
    for inp in m.graph.input:
        d = inp.type.tensor_type.shape.dim
        if d and not d[0].dim_value:
            d[0].ClearField("dim_param")
            d[0].dim_value = 1
    inferred = shape_inference.infer_shapes(m)
    shapes = {v.name: [x.dim_value for x in v.type.tensor_type.shape.dim] for v in list(inferred.graph.value_info) + list(inferred.graph.input)}
    inits = {t.name: t for t in m.graph.initializer}
    saved = 0
    for node in m.graph.node:
        if node.op_type != "Conv" or node.input[1] not in inits:
            continue
        attrs = {a.name: helper.get_attribute_value(a) for a in node.attribute}
        w = numpy_helper.to_array(inits[node.input[1]])
        k = w.shape[-1]
        pads = list(attrs.get("pads", [0, 0]))
        if w.ndim != 3 or k == 1 or list(attrs.get("strides", [1])) != [1] or list(attrs.get("dilations", [1])) != [1] or attrs.get("group", 1) != 1:
            continue
        length = shapes.get(node.input[0], [0, 0, 0])[-1]
        if not length:
            continue
        pl, pr = pads
        lout = length + pl + pr - k + 1
        used = [j for j in range(k) if any(0 <= o - pl + j < length for o in range(lout))]
        lo, hi = used[0], used[-1]
        if lo == 0 and hi == k - 1:
            continue
        new_w = np.ascontiguousarray(w[:, :, lo : hi + 1])
        saved += w.nbytes - new_w.nbytes
        inits[node.input[1]].CopyFrom(numpy_helper.from_array(new_w, node.input[1]))
        for a in node.attribute:
            if a.name == "pads":
                a.ints[:] = [pl - lo, pr - (k - 1 - hi)]
            if a.name == "kernel_shape":
                a.ints[:] = [hi - lo + 1]
    onnx.save(m, dst)
    print(f"{src} -> {dst}: {saved / 1e6:.2f} MB of conv weights never touched at these lengths removed")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
