"""Exports a trained checkpoint to ONNX (YOLOv8 layout, decoding inside).

    python3 tools/detector/export.py CKPT.pt fixtures/detector/litter.onnx

Input `images` float32 [1, 3, 320, 320] (RGB, 0..1, letterboxed with 114);
output `output0` float32 [1, 8, 2100]: rows 0-3 cx, cy, w, h in input pixels,
rows 4-7 the sigmoid class scores (plastic, glass, carton, metal); anchors
ordered stride 8 (40x40, row-major), 16 (20x20), 32 (10x10). No NMS.
BatchNorm folded into the convolutions, opset 17, static shapes, constants
folded; metadata like ultralytics' exports.
"""

import argparse
import hashlib
import os
import sys

import numpy as np
import onnx
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from model import NAMES, Detector, ExportDetector, count_flops, count_params, fuse_conv_bn  # noqa: E402

ALLOWED = {
    "Conv", "Sigmoid", "Mul", "MaxPool", "Concat", "Resize", "Reshape", "Transpose", "Add", "Sub",
    "Softmax", "Split", "Slice", "Exp", "Div",
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ckpt")
    ap.add_argument("out")
    ap.add_argument("--opset", type=int, default=17)
    args = ap.parse_args()
    torch.set_num_threads(2)
    ck = torch.load(args.ckpt, map_location="cpu", weights_only=False)
    det = Detector()
    det.load_state_dict(ck["model"])
    det.eval()
    params = count_params(det)
    flops = count_flops(det)
    fuse_conv_bn(det)
    model = ExportDetector(det).eval()
    x = torch.rand(1, 3, 320, 320, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        ref = model(x).numpy()
    torch.onnx.export(
        model,
        (x,),
        args.out,
        input_names=["images"],
        output_names=["output0"],
        opset_version=args.opset,
        do_constant_folding=True,
        dynamo=False,
    )
    m = onnx.load(args.out)
    # Constant nodes -> initializers (plain weights for every runtime).
    keep = []
    for node in m.graph.node:
        if node.op_type == "Constant" and len(node.attribute) == 1 and node.attribute[0].name == "value":
            t = onnx.TensorProto()
            t.CopyFrom(node.attribute[0].t)
            t.name = node.output[0]
            m.graph.initializer.append(t)
        else:
            keep.append(node)
    # Identity of an initializer (the exporter deduplicates equal weights): a
    # copy of the initializer under the Identity's output name instead.
    inits = {t.name: t for t in m.graph.initializer}
    keep2 = []
    for node in keep:
        if node.op_type == "Identity" and node.input[0] in inits:
            t = onnx.TensorProto()
            t.CopyFrom(inits[node.input[0]])
            t.name = node.output[0]
            m.graph.initializer.append(t)
        else:
            keep2.append(node)
    del m.graph.node[:]
    m.graph.node.extend(keep2)
    del m.metadata_props[:]
    meta = {
        "description": "rovmap litter detector (plastic, glass, carton, metal) trained on rovmap-sim ROV-camera frames; "
        "YOLOv8 output layout [1, 4 + 4, 2100], boxes cx cy w h in input pixels, sigmoid scores, no NMS",
        "author": "rovmap",
        "version": "1",
        "license": "same as rovmap",
        "stride": "32",
        "task": "detect",
        "batch": "1",
        "imgsz": "[320, 320]",
        "names": str({i: n for i, n in enumerate(NAMES)}),
        "channels": "3",
        "params": str(params),
        "gflops": f"{flops / 1e9:.3f}",
    }
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    m.producer_name = "rovmap"
    onnx.checker.check_model(m, full_check=True)
    ops = sorted({n.op_type for n in m.graph.node})
    bad = [o for o in ops if o not in ALLOWED]
    if bad:
        print(f"warning: ops outside the tract-safe list: {bad}")
    onnx.save(m, args.out)
    import onnxruntime as ort

    sess = ort.InferenceSession(args.out, providers=["CPUExecutionProvider"])
    out = sess.run(None, {"images": x.numpy()})[0]
    err = float(np.abs(out - ref).max())
    err_box = float(np.abs(out[:, :4] - ref[:, :4]).max())
    err_cls = float(np.abs(out[:, 4:] - ref[:, 4:]).max())
    data = open(args.out, "rb").read()
    print(
        f"{args.out}: {len(data) / 1e6:.2f} MB, sha256 {hashlib.sha256(data).hexdigest()}, opset {args.opset}, "
        f"ops {ops}, output {out.shape}, max |ort - torch| boxes {err_box:.2e} px, scores {err_cls:.2e}, {params / 1e6:.3f} M params, "
        f"{flops / 1e9:.3f} GFLOPs"
    )
    assert out.shape == (1, 8, 2100), out.shape
    assert err < 1e-3, err


if __name__ == "__main__":
    main()
