#!/usr/bin/env python3
"""Test detectors written as ONNX graphs (no torch): integer-quantised
versions of rovmap's tiny test detectors, made the way users make them, with
onnxruntime's outputs for them, and heads whose boxes are not decoded to
pixels.

Regenerate from the repository root with

    python3 tools/detector_graph_test_models.py

(needs `pip install onnx onnxruntime numpy`, no torch). It reads
`fixtures/detector/test_models/v8.onnx` (see tools/detector_test_models.py)
and writes into the same folder:

| file | made by | integer ops |
|---|---|---|
| `v8_int8_dynamic.onnx` | `quantize_dynamic(weight_type=QUInt8)`, what `yolo export int8=True` and most scripts do | DynamicQuantizeLinear + ConvInteger |
| `v8_int8_dynamic_perchannel.onnx` | `quantize_dynamic(weight_type=QInt8, per_channel=True)` | ConvInteger, int8 weights, symmetric (zero point 0); onnxruntime 1.32 still writes one scale per tensor for ConvInteger, so per-channel zero points are covered by the Rust unit tests |
| `v8_int8_qdq.onnx` | `quantize_static(quant_format=QDQ)` on calibration images | QuantizeLinear / DequantizeLinear around float Conv |
| `matmul.onnx`, `matmul_int8_dynamic.onnx` | a YOLOv8-layout head written with MatMul (as attention blocks are), then `quantize_dynamic` | MatMulInteger |
| `normalised.onnx` | the MatMul head with its boxes divided by the input size (0-1), as YOLOv5-Lite-style exports give | none: must be refused |
| `offsets.onnx` | the MatMul head with cell-relative centres (0.5, 0.5), no grid added, as raw YOLOX heads give | none: must be refused |
| `dynamic_batch.onnx` | `dynamic.onnx` with its batch symbolic too and every intermediate shape declared with the symbols (what `yolo export dynamic=True` gives, onnxslim filling value_info) | none: loads at its `imgsz`, and gives `dynamic.onnx`'s outputs |
| `dynamic_quantize.onnx` | one DynamicQuantizeLinear on a [1, 16] input | rovmap writes it in float operators: checked on ties, negatives and an all-zero input (`quantized_reference.json`, `dynamic_quantize`) |
| `yolox.onnx`, `yolox_reference.json` | a raw YOLOX head (BGR 0-255 input, grid offsets and log sizes at strides 8/16/32, no metadata) | none: rovmap decodes it; the reference is YOLOX's own decoding of onnxruntime's output on `yolox_frame()` |
| `yolov5_raw.onnx` | a raw YOLOv5 head (sigmoid rows, 3 anchors per cell of strides 8/16/32, no grid decoding), as YOLOv5-Lite exports give | none: decoded with the anchors given (`yolov5_anchors` in `yolox_reference.json`), refused without; the reference is YOLOv5's Detect decoding of onnxruntime's output |
| `quantized_reference.json` | | onnxruntime's outputs on the fixed input of `reference.json`, per model, and the float model's, so the quantisation error itself is on record |
"""

import json
import os

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_dynamic, quantize_static

OUT = os.path.join("fixtures", "detector", "test_models")
SIZE, STRIDE = 64, 8
RED_CELL, GREEN_CELL = (1, 5), (4, 1)


def reference_input(width, height):
    """The fixed input of tools/detector_test_models.py."""
    c, y, x = np.mgrid[0:3, 0:height, 0:width]
    img = (((31 * c + 7 * y + 3 * x) % 256) / 255.0).astype(np.float32)
    for (row, col), colour in ((RED_CELL, (1, 0, 0)), (GREEN_CELL, (0, 1, 0))):
        for ch in range(3):
            img[ch, row * STRIDE:(row + 1) * STRIDE, col * STRIDE:(col + 1) * STRIDE] = colour[ch]
    return img[None]


def run_ort(path, x):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    (y,) = sess.run(None, {sess.get_inputs()[0].name: x})
    return y


class Calibration(CalibrationDataReader):
    """Images of random 8x8 colour cells (the scenes the test head scores)."""

    def __init__(self, count=16, seed=7):
        rng = np.random.default_rng(seed)
        cells = rng.random((count, 3, SIZE // STRIDE, SIZE // STRIDE), dtype=np.float32)
        images = cells.repeat(STRIDE, axis=2).repeat(STRIDE, axis=3)
        self.batches = iter([{"images": img[None]} for img in images])

    def get_next(self):
        return next(self.batches, None)


def matmul_detector(path, boxes="pixels"):
    """A YOLOv8-layout detector whose head is a MatMul: the 8x8 cell means
    (AveragePool, less 0.5) times a [3, 6] matrix give per-anchor box sizes
    and two class logits (the head of tools/detector_test_models.py); anchor
    centres are added as a constant."""
    cells = (SIZE // STRIDE) ** 2
    rows = np.arange(cells) // (SIZE // STRIDE)
    cols = np.arange(cells) % (SIZE // STRIDE)
    centres = np.zeros((1, cells, 6), np.float32)
    centres[0, :, 0] = STRIDE * cols + STRIDE / 2
    centres[0, :, 1] = STRIDE * rows + STRIDE / 2
    box_scale = np.ones((1, 1, 6), np.float32)
    if boxes == "offsets":
        centres[0, :, :2] = 0.5
    elif boxes == "normalised":
        box_scale[0, 0, :4] = 1.0 / SIZE
    # box w, h = 8 + 8 (R + G + B); class k logit = 20 (2 m_k - sum) - 10.
    weights = np.array(
        [[0, 0, 8, 8, 20, -20], [0, 0, 8, 8, -20, 20], [0, 0, 8, 8, -20, -20]], np.float32
    )
    bias = np.array([0, 0, 8, 8, -10, -10], np.float32)
    nodes = [
        helper.make_node("AveragePool", ["images"], ["pooled"], kernel_shape=[STRIDE, STRIDE], strides=[STRIDE, STRIDE]),
        helper.make_node("Reshape", ["pooled", "flat_shape"], ["flat"]),
        helper.make_node("Transpose", ["flat"], ["anchors"], perm=[0, 2, 1]),
        # Centred on 0 so that the quantised activations get a nonzero zero
        # point (as SiLU outputs do in a real network); the bias makes up for it.
        helper.make_node("Sub", ["anchors", "half"], ["centred"]),
        helper.make_node("MatMul", ["centred", "head_weights"], ["head"]),
        helper.make_node("Add", ["head", "head_bias"], ["head_biased"]),
        helper.make_node("Split", ["head_biased", "split_sizes"], ["box", "logits"], axis=2),
        helper.make_node("Sigmoid", ["logits"], ["scores"]),
        helper.make_node("Concat", ["box", "scores"], ["rows"], axis=2),
        helper.make_node("Add", ["rows", "centres"], ["placed_pixels"]),
        helper.make_node("Mul", ["placed_pixels", "box_scale"], ["placed"]),
        helper.make_node("Transpose", ["placed"], ["output0"], perm=[0, 2, 1]),
    ]
    graph = helper.make_graph(
        nodes,
        "matmul_detector",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIZE, SIZE])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 6, cells])],
        [
            numpy_helper.from_array(np.array([1, 3, cells], np.int64), "flat_shape"),
            numpy_helper.from_array(weights, "head_weights"),
            numpy_helper.from_array(np.array(0.5, np.float32), "half"),
            numpy_helper.from_array(bias + 0.5 * weights.sum(axis=0), "head_bias"),
            numpy_helper.from_array(np.array([4, 2], np.int64), "split_sizes"),
            numpy_helper.from_array(centres, "centres"),
            numpy_helper.from_array(box_scale, "box_scale"),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for key, value in {
        "description": "rovmap test model (tools/detector_graph_test_models.py)",
        "stride": str(STRIDE),
        "task": "detect",
        "imgsz": "[%d, %d]" % (SIZE, SIZE),
        "names": "{0: 'red', 1: 'green'}",
    }.items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    onnx.save(model, path)


YOLOX_STRIDES = (8, 16, 32)


def pooled_levels(repeats):
    """The cell means of each stride's grid, `[1, 3, cells]` per level, each
    level `repeats` times (one per anchor), concatenated: nodes,
    initializers and the `[1, rows, 3]` output's name."""
    pooled, nodes, inits = [], [], []
    for s in YOLOX_STRIDES:
        cells = (SIZE // s) ** 2
        nodes += [
            helper.make_node("AveragePool", ["images"], [f"pool{s}"], kernel_shape=[s, s], strides=[s, s]),
            helper.make_node("Reshape", [f"pool{s}", f"shape{s}"], [f"flat{s}"]),
        ]
        inits.append(numpy_helper.from_array(np.array([1, 3, cells], np.int64), f"shape{s}"))
        pooled += [f"flat{s}"] * repeats
    nodes += [
        helper.make_node("Concat", pooled, ["levels"], axis=2),
        helper.make_node("Transpose", ["levels"], ["anchors"], perm=[0, 2, 1]),
    ]
    return nodes, inits, "anchors"


def save_grid_head(nodes, inits, name, rows, path):
    """A `[1, 3, 64, 64]` -> `[1, rows, 7]` graph, no metadata (as YOLOX and
    YOLOv5-Lite exports have none)."""
    graph = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIZE, SIZE])],
        [helper.make_tensor_value_info("output", TensorProto.FLOAT, [1, rows, 7])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 7
    onnx.checker.check_model(model)
    onnx.save(model, path)


def yolox_detector(path):
    """A raw YOLOX head, as YOLOX's `tools/export_onnx.py` writes it
    (`decode_in_inference=False`): input BGR 0-255 `[1, 3, 64, 64]`, output
    `[1, 84, 5 + 2]` over the stride 8, 16 and 32 grids in turn (row-major
    cells), each row `x, y` offsets in cells, `log w, log h` in strides,
    objectness and class scores after their sigmoids. Per cell: offsets 0.5
    (the cell centre), a box of 2 strides, objectness sigmoid(20 (m_R + m_G -
    m_B) - 10) and the class scores of tools/detector_test_models.py, m the
    cell's channel means in [0, 1]."""
    nodes, inits, anchors_value = pooled_levels(1)
    anchors = sum((SIZE // s) ** 2 for s in YOLOX_STRIDES)
    # Channels arrive B, G, R; weights map them to (x, y, log w, log h,
    # obj logit, red logit, green logit).
    weights = np.array(
        [[0, 0, 0, 0, -20, -20, -20], [0, 0, 0, 0, 20, -20, 20], [0, 0, 0, 0, 20, 20, -20]], np.float32
    )
    bias = np.zeros((1, anchors, 7), np.float32)
    bias[0, :, :2] = 0.5
    bias[0, :, 4:] = -10
    start = 0
    for s in YOLOX_STRIDES:
        cells = (SIZE // s) ** 2
        bias[0, start:start + cells, 2:4] = np.log(2.0)
        start += cells
    nodes += [
        helper.make_node("Mul", [anchors_value, "inv255"], ["means"]),
        helper.make_node("MatMul", ["means", "head_weights"], ["head"]),
        helper.make_node("Add", ["head", "head_bias"], ["head_biased"]),
        helper.make_node("Split", ["head_biased", "split_sizes"], ["reg", "logits"], axis=2),
        helper.make_node("Sigmoid", ["logits"], ["scores"]),
        helper.make_node("Concat", ["reg", "scores"], ["output"], axis=2),
    ]
    inits += [
        numpy_helper.from_array(np.array(1 / 255, np.float32), "inv255"),
        numpy_helper.from_array(weights, "head_weights"),
        numpy_helper.from_array(bias, "head_bias"),
        numpy_helper.from_array(np.array([4, 3], np.int64), "split_sizes"),
    ]
    save_grid_head(nodes, inits, "yolox_raw_head", anchors, path)


V5_ANCHORS = ((8, 8), (16, 16), (12, 24), (16, 16), (32, 32), (24, 48), (32, 32), (64, 64), (48, 96))


def raw_yolov5_detector(path):
    """A YOLOv5 head exported without Detect's grid decoding (as YOLOv5-Lite
    exports are): input RGB /255 `[1, 3, 64, 64]`, output `[1, 3 x 84, 7]`,
    per stride 8, 16, 32 three anchors in turn, each over the grid
    row-major, every value after its sigmoid. Per cell and anchor: x, y, w,
    h all sigmoid(0) = 0.5 (the cell centre, the anchor's size once
    decoded), objectness and class scores those of tools/detector_test_models.py
    on the cell's means."""
    nodes, inits, anchors_value = pooled_levels(3)
    rows = 3 * sum((SIZE // s) ** 2 for s in YOLOX_STRIDES)
    weights = np.array(
        [[0, 0, 0, 0, 20, 20, -20], [0, 0, 0, 0, 20, -20, 20], [0, 0, 0, 0, -40, -20, -20]], np.float32
    )
    bias = np.array([0, 0, 0, 0, -10, -10, -10], np.float32)
    nodes += [
        helper.make_node("MatMul", [anchors_value, "head_weights"], ["head"]),
        helper.make_node("Add", ["head", "head_bias"], ["logits"]),
        helper.make_node("Sigmoid", ["logits"], ["output"]),
    ]
    inits += [numpy_helper.from_array(weights, "head_weights"), numpy_helper.from_array(bias, "head_bias")]
    save_grid_head(nodes, inits, "yolov5_raw_head", rows, path)


def yolov5_decode(raw):
    """YOLOv5's Detect decoding of sigmoid rows: (2 xy - 0.5 + grid) stride, (2 wh)^2 anchor."""
    out = raw.copy()
    start = 0
    for level, s in enumerate(YOLOX_STRIDES):
        n = SIZE // s
        gy, gx = np.divmod(np.arange(n * n), n)
        for a in range(3):
            rows = out[0, start:start + n * n]
            rows[:, 0] = (2 * rows[:, 0] - 0.5 + gx) * s
            rows[:, 1] = (2 * rows[:, 1] - 0.5 + gy) * s
            rows[:, 2] = (2 * rows[:, 2]) ** 2 * V5_ANCHORS[3 * level + a][0]
            rows[:, 3] = (2 * rows[:, 3]) ** 2 * V5_ANCHORS[3 * level + a][1]
            start += n * n
    return out


def yolox_decode(raw):
    """YOLOX's `decode_outputs`: grids and strides, boxes to pixels."""
    out = raw.copy()
    start = 0
    for s in YOLOX_STRIDES:
        n = SIZE // s
        gy, gx = np.divmod(np.arange(n * n), n)
        rows = out[0, start:start + n * n]
        rows[:, 0] = (rows[:, 0] + gx) * s
        rows[:, 1] = (rows[:, 1] + gy) * s
        rows[:, 2:4] = np.exp(rows[:, 2:4]) * s
        start += n * n
    return out


def yolox_frame():
    """A 64x64 RGB frame: grey 114, a pure red 16x16 square at x 16-32,
    y 32-48 (one stride-16 cell, four stride-8 ones), a green 8x8 one at
    x 48-56, y 8-16."""
    frame = np.full((SIZE, SIZE, 3), 114, np.uint8)
    frame[32:48, 16:32] = (255, 0, 0)
    frame[8:16, 48:56] = (0, 255, 0)
    return frame


def dynamic_batch(src, dst):
    """`src` with a symbolic batch in its input and output, and the shapes
    of all intermediate values declared with the symbols."""
    model = onnx.load(src)
    for value in list(model.graph.input) + list(model.graph.output):
        dim = value.type.tensor_type.shape.dim[0]
        dim.Clear()
        dim.dim_param = "batch"
    model = onnx.shape_inference.infer_shapes(model)
    assert any(d.dim_param == "batch" for v in model.graph.value_info for d in v.type.tensor_type.shape.dim)
    onnx.save(model, dst)


def dynamic_quantize_model(path):
    graph = helper.make_graph(
        [helper.make_node("DynamicQuantizeLinear", ["x"], ["y", "y_scale", "y_zero_point"])],
        "dynamic_quantize",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 16])],
        [
            helper.make_tensor_value_info("y", TensorProto.UINT8, [1, 16]),
            helper.make_tensor_value_info("y_scale", TensorProto.FLOAT, []),
            helper.make_tensor_value_info("y_zero_point", TensorProto.UINT8, []),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)


def dynamic_quantize_cases(path):
    """onnxruntime's DynamicQuantizeLinear on inputs with ties (scale 1:
    x.5 rounds to even), negatives (a nonzero zero point) and all zeros."""
    cases = {
        "ties": np.concatenate([[0.0, 255.0], np.arange(14) + 0.5]).astype(np.float32),
        "negatives": np.linspace(-1.3, 0.7, 16).astype(np.float32),
        "zeros": np.zeros(16, np.float32),
    }
    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    out = {}
    for name, x in cases.items():
        y, scale, zero = sess.run(None, {"x": x[None]})
        out[name] = {"x": [float(v) for v in x], "y": [int(v) for v in y.ravel()],
                     "y_scale": float(scale), "y_zero_point": int(zero)}
    return out


def op_counts(path):
    counts = {}
    for node in onnx.load(path).graph.node:
        counts[node.op_type] = counts.get(node.op_type, 0) + 1
    return counts


def main():
    path = lambda name: os.path.join(OUT, name)
    v8 = path("v8.onnx")
    quantize_dynamic(v8, path("v8_int8_dynamic.onnx"), weight_type=QuantType.QUInt8)
    quantize_dynamic(v8, path("v8_int8_dynamic_perchannel.onnx"), weight_type=QuantType.QInt8, per_channel=True)
    quantize_static(
        v8,
        path("v8_int8_qdq.onnx"),
        Calibration(),
        quant_format=QuantFormat.QDQ,
        activation_type=QuantType.QUInt8,
        weight_type=QuantType.QInt8,
        per_channel=True,
    )
    matmul_detector(path("matmul.onnx"))
    quantize_dynamic(path("matmul.onnx"), path("matmul_int8_dynamic.onnx"), weight_type=QuantType.QInt8)
    dynamic_batch(path("dynamic.onnx"), path("dynamic_batch.onnx"))
    dynamic_quantize_model(path("dynamic_quantize.onnx"))
    matmul_detector(path("normalised.onnx"), boxes="normalised")
    matmul_detector(path("offsets.onnx"), boxes="offsets")
    yolox_detector(path("yolox.onnx"))
    frame = yolox_frame()
    bgr = frame[..., ::-1].transpose(2, 0, 1)[None].astype(np.float32)
    raw_yolov5_detector(path("yolov5_raw.onnx"))
    rgb = frame.transpose(2, 0, 1)[None].astype(np.float32) / 255.0
    with open(path("yolox_reference.json"), "w") as f:
        json.dump({"frame": "tools/detector_graph_test_models.py yolox_frame()", "strides": list(YOLOX_STRIDES),
                   "decoded": [float(v) for v in yolox_decode(run_ort(path("yolox.onnx"), bgr)).ravel()],
                   "yolov5_anchors": [list(a) for a in V5_ANCHORS],
                   "yolov5_decoded": [float(v) for v in yolov5_decode(run_ort(path("yolov5_raw.onnx"), rgb)).ravel()]}, f)
        f.write("\n")

    x = reference_input(SIZE, SIZE)
    models = {}
    for name, float_model in (
        ("v8_int8_dynamic", "v8"),
        ("v8_int8_dynamic_perchannel", "v8"),
        ("v8_int8_qdq", "v8"),
        ("matmul", None),
        ("matmul_int8_dynamic", "matmul"),
    ):
        file = name + ".onnx"
        y = run_ort(path(file), x)
        entry = {
            "file": file,
            "ops": op_counts(path(file)),
            "output_shape": list(y.shape),
            "output": [float(v) for v in y.astype(np.float32).ravel()],
        }
        if float_model:
            y_float = run_ort(path(float_model + ".onnx"), x)
            entry["float_model"] = float_model + ".onnx"
            entry["max_abs_error_vs_float"] = float(np.abs(y.astype(np.float64) - y_float).max())
        models[name] = entry
    reference = {
        "generator": "tools/detector_graph_test_models.py",
        "onnx": onnx.__version__,
        "onnxruntime": ort.__version__,
        "numpy": np.__version__,
        "input": "the fixed input of reference.json at 64x64",
        "input_width": SIZE,
        "input_height": SIZE,
        "red_cell": list(RED_CELL),
        "green_cell": list(GREEN_CELL),
        "models": models,
        "dynamic_quantize": dynamic_quantize_cases(path("dynamic_quantize.onnx")),
    }
    with open(path("quantized_reference.json"), "w") as f:
        json.dump(reference, f, separators=(",", ":"))
        f.write("\n")
    for name, entry in models.items():
        print("%-28s %8d bytes  %s  vs float: %s" % (
            name, os.path.getsize(path(entry["file"])), entry["ops"], entry.get("max_abs_error_vs_float")))


if __name__ == "__main__":
    main()
