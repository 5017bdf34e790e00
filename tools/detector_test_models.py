#!/usr/bin/env python3
"""Tiny ONNX models that exercise rovmap's YOLO loader and decoder
(crates/core/src/detect/), and onnxruntime's outputs for them.

Regenerate the fixtures from the repository root with

    python3 tools/detector_test_models.py

(needs `pip install torch onnx onnxruntime numpy`). Everything is
deterministic: the weights are set by hand (the classifier's random layer is
drawn after `torch.manual_seed(SEED)`), and the models are exported with
torch's TorchScript exporter (`dynamo=False`) at opset 17 without
training-mode ops. It writes into `fixtures/detector/test_models/`:

| file | input | output | what it tests |
|---|---|---|---|
| `v8.onnx` | `images` [1,3,64,64] f32 | [1,4+2,64] | YOLOv8 layout, `names` metadata `{0: 'red', 1: 'green'}` |
| `v8_fp16.onnx` | [1,3,64,64] f16 | [1,6,64] f16 | the same graph in float16 |
| `v5.onnx` | [1,3,64,64] f32 | [1,64,5+2] | YOLOv5 layout (objectness x class) |
| `e2e.onnx` | [1,3,64,64] f32 | [1,300,6] | end-to-end rows (x1,y1,x2,y2,score,class), metadata `end2end: True` |
| `dynamic.onnx` | [1,3,height,width] f32 | [1,4+3,anchors] | symbolic H/W, metadata `imgsz` [48, 80], `stride` 8, no `names` |
| `dynamic.yaml`, `dynamic.txt` | | | sidecar names for it (ultralytics data yaml; one per line) |
| `nhwc.onnx` | [1,64,64,3] f32 | [1,6,64] | channels-last input: must be rejected |
| `classifier.onnx` | [1,3,64,64] f32 | [1,1000] | not a detector |
| `v8_truncated.onnx` | | | the first half of `v8.onnx`'s bytes: not ONNX |
| `reference.json` | | | onnxruntime's raw outputs on a fixed input |

# What the detectors compute

All of them share one deterministic "head" on a stride-8 grid. The input is
average-pooled over 8x8 cells (`m_R, m_G, m_B` per cell, in `[0, 1]`); cell
`(row, col)` is anchor `row * W/8 + col`, centred at `(8 col + 4, 8 row + 4)`
in input pixels. For class `k` (channel k: 0 red, 1 green, 2 blue):

    score_k = sigmoid(20 (2 m_k - (m_R + m_G + m_B)) - 10)
    w = h   = 8 + 8 (m_R + m_G + m_B)

so a pure red 8x8 cell gives class 0 with score sigmoid(10) = 0.9999546 and a
16x16 box centred on the cell, a pure green cell class 1, and grey padding
(114/255 everywhere) or black score ~0 for every class. YOLOv5 adds
objectness `sigmoid(20 m_R + 20 m_G - 40 m_B - 10)` (grey: sigmoid(-10)), its
class scores being the same `score_k`. The end-to-end model takes, per
anchor, the best class and its score, the box as corners, sorts anchors by
score (TopK), and pads with zero rows to 300.

# The reference input

`reference.json` holds, per model, the fixed NCHW input's recipe and
onnxruntime's (CPU, 1 thread) output, row-major, as float32 values
(float16 outputs widened). The input, for a model input of W x H:

    x[c, y, x] = ((31 c + 7 y + 3 x) mod 256) / 255
    then cell (row 1, col 5) set to pure red (1, 0, 0)
    and  cell (row 4, col 1) set to pure green (0, 1, 0)

(cells are 8x8 input pixels). `dynamic.onnx` is run at 80x48 (W x H), its
metadata size.
"""

import json
import os

import numpy as np
import onnx
import onnxruntime as ort
import torch
import torch.nn as nn
import torch.nn.functional as F
from onnx import numpy_helper

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "detector", "test_models")
SEED = 20261214
STRIDE = 8
SIZE = 64  # fixed models: 64x64
OPSET = 17
DYNAMIC_SIZE_WH = (80, 48)
RED_CELL = (1, 5)  # (row, col)
GREEN_CELL = (4, 1)


class Head(nn.Module):
    """The shared stride-8 colour head (see the module docstring)."""

    def __init__(self, nc, fixed_hw=None):
        super().__init__()
        self.nc = nc
        self.pool = nn.AvgPool2d(STRIDE, STRIDE)
        self.cls = nn.Conv2d(3, nc, 1)
        self.wh = nn.Conv2d(3, 1, 1)
        self.obj = nn.Conv2d(3, 1, 1)
        with torch.no_grad():
            w = torch.full((nc, 3), -20.0)
            for k in range(nc):
                w[k, k] = 20.0
            self.cls.weight.copy_(w.view(nc, 3, 1, 1))
            self.cls.bias.fill_(-10.0)
            self.wh.weight.fill_(8.0)
            self.wh.bias.fill_(8.0)
            self.obj.weight.copy_(torch.tensor([20.0, 20.0, -40.0]).view(1, 3, 1, 1))
            self.obj.bias.fill_(-10.0)
        if fixed_hw is not None:
            gh, gw = fixed_hw[0] // STRIDE, fixed_hw[1] // STRIDE
            cy, cx = torch.meshgrid(torch.arange(gh), torch.arange(gw), indexing="ij")
            centres = torch.stack([cx, cy]).float().mul(STRIDE).add(STRIDE / 2).reshape(1, 2, -1)
            self.register_buffer("centres", centres)
        else:
            self.centres = None

    def grid(self, p):
        if self.centres is not None:
            return self.centres.to(p.dtype)
        gh, gw = p.shape[2], p.shape[3]
        ys = torch.arange(gh, dtype=torch.float32) * STRIDE + STRIDE / 2
        xs = torch.arange(gw, dtype=torch.float32) * STRIDE + STRIDE / 2
        cy = ys.view(-1, 1).expand(gh, gw).reshape(1, 1, -1)
        cx = xs.view(1, -1).expand(gh, gw).reshape(1, 1, -1)
        return torch.cat([cx, cy], 1).to(p.dtype)

    def forward(self, x):
        p = self.pool(x)
        centres = self.grid(p)  # [1, 2, N]
        wh = self.wh(p).flatten(2)  # [1, 1, N]
        scores = torch.sigmoid(self.cls(p)).flatten(2)  # [1, nc, N]
        obj = torch.sigmoid(self.obj(p)).flatten(2)  # [1, 1, N]
        return centres, wh, scores, obj


class V8(nn.Module):
    def __init__(self, nc, fixed_hw=None, nhwc=False):
        super().__init__()
        self.head = Head(nc, fixed_hw)
        self.nhwc = nhwc

    def forward(self, x):
        if self.nhwc:
            x = x.permute(0, 3, 1, 2)
        centres, wh, scores, _ = self.head(x)
        return torch.cat([centres, wh, wh, scores], 1)


class V5(nn.Module):
    def __init__(self, nc):
        super().__init__()
        self.head = Head(nc, (SIZE, SIZE))

    def forward(self, x):
        centres, wh, scores, obj = self.head(x)
        return torch.cat([centres, wh, wh, obj, scores], 1).transpose(1, 2)


class EndToEnd(nn.Module):
    def __init__(self, nc, max_det=300):
        super().__init__()
        self.head = Head(nc, (SIZE, SIZE))
        self.max_det = max_det

    def forward(self, x):
        centres, wh, scores, _ = self.head(x)
        half = wh / 2
        boxes = torch.cat([centres - half, centres + half], 1).transpose(1, 2)  # [1, N, 4]
        score, cls = scores.max(1)  # [1, N]
        n = score.shape[1]
        top, idx = score.topk(n, dim=1)
        boxes = boxes.gather(1, idx.unsqueeze(-1).expand(-1, -1, 4))
        cls = cls.gather(1, idx).to(boxes.dtype)
        rows = torch.cat([boxes, top.unsqueeze(-1), cls.unsqueeze(-1)], -1)  # [1, N, 6]
        return F.pad(rows, (0, 0, 0, self.max_det - n))


class Classifier(nn.Module):
    def __init__(self):
        super().__init__()
        self.fc = nn.Linear(3, 1000)

    def forward(self, x):
        return torch.softmax(self.fc(x.mean(dim=(2, 3))), dim=1)


def export(model, path, input_shape, output_name="output0", dynamic_hw=False, metadata=None):
    model.eval()
    dummy = torch.zeros(input_shape)
    kwargs = {}
    if dynamic_hw:
        kwargs["dynamic_axes"] = {"images": {2: "height", 3: "width"}, output_name: {2: "anchors"}}
    torch.onnx.export(
        model,
        (dummy,),
        path,
        input_names=["images"],
        output_names=[output_name],
        opset_version=OPSET,
        do_constant_folding=True,
        dynamo=False,
        **kwargs,
    )
    m = onnx.load(path)
    m.producer_name = "rovmap tools/detector_test_models.py"
    for key, value in (metadata or {}).items():
        m.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(m)
    onnx.save(m, path)
    return m


def to_float16(src, dst):
    """Converts a float32 model to float16 end to end (input, output,
    initialisers, Constant nodes), as ultralytics' `half=True` export does."""
    m = onnx.load(src)
    g = m.graph
    for vi in list(g.input) + list(g.output) + list(g.value_info):
        if vi.type.tensor_type.elem_type == onnx.TensorProto.FLOAT:
            vi.type.tensor_type.elem_type = onnx.TensorProto.FLOAT16
    for i, t in enumerate(g.initializer):
        if t.data_type == onnx.TensorProto.FLOAT:
            arr = numpy_helper.to_array(t).astype(np.float16)
            g.initializer[i].CopyFrom(numpy_helper.from_array(arr, t.name))
    for node in g.node:
        for attr in node.attribute:
            if attr.type == onnx.AttributeProto.TENSOR and attr.t.data_type == onnx.TensorProto.FLOAT:
                arr = numpy_helper.to_array(attr.t).astype(np.float16)
                attr.t.CopyFrom(numpy_helper.from_array(arr, attr.t.name))
            if node.op_type == "Cast" and attr.name == "to" and attr.i == onnx.TensorProto.FLOAT:
                attr.i = onnx.TensorProto.FLOAT16
    del g.value_info[:]
    onnx.checker.check_model(m)
    onnx.save(m, dst)


def reference_input(width, height, nhwc=False):
    c, y, x = np.mgrid[0:3, 0:height, 0:width]
    img = (((31 * c + 7 * y + 3 * x) % 256) / 255.0).astype(np.float32)
    for (row, col), colour in ((RED_CELL, (1, 0, 0)), (GREEN_CELL, (0, 1, 0))):
        for ch in range(3):
            img[ch, row * STRIDE:(row + 1) * STRIDE, col * STRIDE:(col + 1) * STRIDE] = colour[ch]
    img = img[None]
    return img.transpose(0, 2, 3, 1).copy() if nhwc else img


def run_ort(path, x):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    inp = sess.get_inputs()[0]
    if inp.type == "tensor(float16)":
        x = x.astype(np.float16)
    (y,) = sess.run(None, {inp.name: x})
    return y


def main():
    os.makedirs(OUT, exist_ok=True)
    torch.manual_seed(SEED)
    path = lambda name: os.path.join(OUT, name)
    detect_meta = {
        "description": "rovmap test model (tools/detector_test_models.py)",
        "author": "rovmap",
        "stride": str(STRIDE),
        "task": "detect",
        "batch": "1",
        "imgsz": "[%d, %d]" % (SIZE, SIZE),
    }
    names2 = "{0: 'red', 1: 'green'}"

    export(V8(2, (SIZE, SIZE)), path("v8.onnx"), (1, 3, SIZE, SIZE), metadata={**detect_meta, "names": names2})
    to_float16(path("v8.onnx"), path("v8_fp16.onnx"))
    export(V5(2), path("v5.onnx"), (1, 3, SIZE, SIZE), metadata={**detect_meta, "names": names2})
    export(
        EndToEnd(2),
        path("e2e.onnx"),
        (1, 3, SIZE, SIZE),
        metadata={**detect_meta, "names": names2, "end2end": "True"},
    )
    dw, dh = DYNAMIC_SIZE_WH
    export(
        V8(3),
        path("dynamic.onnx"),
        (1, 3, dh, dw),
        dynamic_hw=True,
        metadata={**detect_meta, "imgsz": "[%d, %d]" % (dh, dw)},
    )
    with open(path("dynamic.yaml"), "w") as f:
        f.write(
            "# ultralytics dataset yaml (only `nc` and `names` matter to rovmap)\n"
            "path: ../datasets/colours\ntrain: images/train\nval: images/val\n"
            "nc: 3\nnames:\n  0: red\n  1: green\n  2: blue\n"
        )
    with open(path("dynamic.txt"), "w") as f:
        f.write("red\ngreen\nblue\n")
    export(V8(2, (SIZE, SIZE), nhwc=True), path("nhwc.onnx"), (1, SIZE, SIZE, 3), metadata=detect_meta)
    export(
        Classifier(),
        path("classifier.onnx"),
        (1, 3, SIZE, SIZE),
        # No `task` key, so the loader must recognise it by its output shape.
        metadata={"description": "rovmap test classifier", "imgsz": "[64, 64]"},
    )
    data = open(path("v8.onnx"), "rb").read()
    with open(path("v8_truncated.onnx"), "wb") as f:
        f.write(data[: len(data) // 2])

    models = {}
    for name, (w, h) in (
        ("v8", (SIZE, SIZE)),
        ("v8_fp16", (SIZE, SIZE)),
        ("v5", (SIZE, SIZE)),
        ("e2e", (SIZE, SIZE)),
        ("dynamic", DYNAMIC_SIZE_WH),
    ):
        y = run_ort(path(name + ".onnx"), reference_input(w, h))
        models[name] = {
            "file": name + ".onnx",
            "bytes": os.path.getsize(path(name + ".onnx")),
            "input_width": w,
            "input_height": h,
            "output_shape": list(y.shape),
            "output_dtype": str(y.dtype),
            "output": [float(v) for v in y.astype(np.float32).ravel()],
        }
    reference = {
        "generator": "tools/detector_test_models.py",
        "torch": torch.__version__,
        "onnx": onnx.__version__,
        "onnxruntime": ort.__version__,
        "numpy": np.__version__,
        "opset": OPSET,
        "input": "x[c, y, x] = ((31 c + 7 y + 3 x) mod 256) / 255, NCHW f32; 8x8 cell (row %d, col %d) "
        "pure red, cell (row %d, col %d) pure green" % (RED_CELL + GREEN_CELL),
        "red_cell": list(RED_CELL),
        "green_cell": list(GREEN_CELL),
        "models": models,
    }
    with open(path("reference.json"), "w") as f:
        json.dump(reference, f, separators=(",", ":"))
        f.write("\n")
    for name in sorted(os.listdir(OUT)):
        print("%8d  %s" % (os.path.getsize(path(name)), name))


if __name__ == "__main__":
    main()
