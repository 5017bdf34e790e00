#!/usr/bin/env python3
"""Build a YOLOv8n-sized ONNX detector with seeded random weights.

A benchmark input for comparing tract (Rust) with onnxruntime: the graph has the
structure and cost of ultralytics' YOLOv8n export (`yolo export format=onnx
imgsz=640 opset=17 simplify`): BatchNorm folded into every Conv (weight + bias),
SiLU written as x * Sigmoid(x), Resize-nearest upsampling, and the exported
Detect head (DFL softmax + fixed arange(16) 1x1 conv, dist2bbox with constant
anchors/strides, Sigmoid on classes) -> output0 [1, 84, 8400].
Only numpy and onnx are needed (no torch / ultralytics), so CI can run it.

Usage: python3 bench/make_yolov8n.py OUT.onnx [--imgsz 640] [--seed 0]
Prints one JSON line: parameter count, GFLOPs (2 x conv MACs), shapes, sha256.
Reference: ultralytics reports yolov8n (fused) as 3,151,904 parameters, 8.7 GFLOPs.
"""
import argparse
import hashlib
import json

import numpy as np
import onnx
from numpy.lib.stride_tricks import sliding_window_view
from onnx import TensorProto, helper, numpy_helper

COCO = ("person bicycle car motorcycle airplane bus train truck boat traffic_light fire_hydrant "
        "stop_sign parking_meter bench bird cat dog horse sheep cow elephant bear zebra giraffe "
        "backpack umbrella handbag tie suitcase frisbee skis snowboard sports_ball kite "
        "baseball_bat baseball_glove skateboard surfboard tennis_racket bottle wine_glass cup "
        "fork knife spoon bowl banana apple sandwich orange broccoli carrot hot_dog pizza donut "
        "cake chair couch potted_plant bed dining_table toilet tv laptop mouse remote keyboard "
        "cell_phone microwave oven toaster sink refrigerator book clock vase scissors teddy_bear "
        "hair_drier toothbrush").split()
COCO = [n.replace("_", " ") for n in COCO]
NC, REG_MAX = 80, 16
BETA_STD = 0.1   # folded-BN shifts: pre-activations ~ N(beta, 1), beta ~ N(0, 0.1^2)
SMOOTH = np.outer([1, 2, 1], [1, 2, 1]) / 6.0  # unit-norm 3x3 binomial (low-pass) kernel
CLS_BIAS = -5.0  # class logits ~ N(-5, 1) on the calibration batch (see detect())


def q(v, step):
    """Round to a coarse grid so float noise (BLAS, thread count) cannot change the weights:
    the file's sha256 is then the same on any machine with the same numpy RNG stream."""
    return np.round(v / step) * step


class Graph:
    """Collects ONNX nodes and initializers, tracks each activation's (C, H, W) for MAC
    counting, and its value (float64) on a small calibration batch (see build()).

    Random weights in a deep SiLU net make activations fade or blow up. A trained net's
    BatchNorm prevents that, so we emulate it: every conv's raw output on the calibration
    batch is scaled per channel to RMS 1, shifted by a random beta, and that affine map is
    folded into the conv's weight and bias -- BN folding with calibration statistics. Scales
    are powers of 2^(1/16) and biases multiples of 1/256 (see q())."""

    def __init__(self, rng, calib):
        self.rng, self.nodes, self.inits, self.used = rng, [], [], {}
        self.shape, self.val = {"images": None}, {"images": calib}
        self.params = self.macs = 0

    def unique(self, name):
        """torch-export style de-duplication: name, name_1, name_2, ..."""
        n = self.used.get(name, 0)
        self.used[name] = n + 1
        return name if n == 0 else f"{name}_{n}"

    def const(self, name, array):
        name = self.unique(name)
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(array), name))
        return name

    def op(self, op_type, inputs, name, out=None, shape=None, val=None, **attrs):
        node = self.unique(f"{name}/{op_type}")
        out = out or f"{node}_output_0"
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=node, **attrs))
        self.shape[out], self.val[out] = shape, val
        return out

    def conv2d(self, x, c2, k, s, name, std=1.0, mean=None):
        """Conv2d with bias, padding k//2 (ultralytics autopad). Each output channel is scaled
        to RMS `std` on the calibration batch, plus `mean` (default: random folded-BN betas)."""
        (c1, h, w), v = self.shape[x], self.val[x]
        wt = self.rng.standard_normal((c2, c1, k, k))
        if k > 1:  # plus a smooth (low-pass) part, as trained filters have, so that white
            # noise is not amplified much more than natural images are
            wt += self.rng.standard_normal((c2, c1, 1, 1)) * SMOOTH
        p = k // 2
        win = sliding_window_view(np.pad(v, ((0, 0), (0, 0), (p, p), (p, p))), (k, k), axis=(2, 3))
        y = np.tensordot(win[:, :, ::s, ::s], wt, axes=([1, 4, 5], [1, 2, 3])).transpose(0, 3, 1, 2)
        scale = 2.0 ** q(np.log2(std / (np.sqrt((y**2).mean(axis=(0, 2, 3))) + 1e-12)), 1 / 16)
        if mean is None:
            mean = self.rng.standard_normal(c2) * BETA_STD
        bias = q(mean, 1 / 256)
        wt, bias = (wt * scale[:, None, None, None]).astype(np.float32), bias.astype(np.float32)
        key = name[1:].replace("/", ".")  # initializer names as in ultralytics' state_dict
        ho, wo = (h + 2 * p - k) // s + 1, (w + 2 * p - k) // s + 1
        self.params += wt.size + bias.size
        self.macs += c2 * ho * wo * c1 * k * k
        return self.op("Conv", [x, self.const(f"{key}.weight", wt), self.const(f"{key}.bias", bias)],
                       name, shape=(c2, ho, wo),
                       val=y * scale[:, None, None] + bias[:, None, None].astype(np.float64),
                       dilations=[1, 1], group=1, kernel_shape=[k, k], pads=[p] * 4, strides=[s, s])

    def conv(self, x, c2, k, s, name):
        """ultralytics Conv = Conv2d (+ folded BN) + SiLU, exported as Sigmoid and Mul."""
        y = self.conv2d(x, c2, k, s, f"{name}/conv")
        v = self.val[y]
        sig = self.op("Sigmoid", [y], f"{name}/act", shape=self.shape[y], val=1 / (1 + np.exp(-v)))
        out = self.op("Mul", [y, sig], f"{name}/act", shape=self.shape[y], val=v * self.val[sig])
        self.val[y] = self.val[sig] = None  # only the SiLU output is used again: free memory
        return out

    def concat(self, xs, name):
        c = sum(self.shape[x][0] for x in xs)
        return self.op("Concat", xs, name, shape=(c,) + self.shape[xs[0]][1:],
                       val=np.concatenate([self.val[x] for x in xs], 1), axis=1)

    def add(self, a, b, name):
        return self.op("Add", [a, b], name, shape=self.shape[a], val=self.val[a] + self.val[b])

    def split(self, x, sizes, name, axis=1):
        """Split (opset 13+: sizes are an int64 input); returns the output names."""
        sz = self.const(f"{name}/split_sizes", np.array(sizes, np.int64))
        node = self.unique(f"{name}/Split")
        outs = [f"{node}_output_{i}" for i in range(len(sizes))]
        self.nodes.append(helper.make_node("Split", [x, sz], outs, name=node, axis=axis))
        if axis == 1 and self.val.get(x) is not None:  # channel split of a feature map
            for o, v in zip(outs, np.split(self.val[x], np.cumsum(sizes)[:-1], axis=1)):
                self.shape[o], self.val[o] = (v.shape[1],) + self.shape[x][1:], v
        return outs

    def reshape(self, x, shape, name):
        return self.op("Reshape", [x, self.const(f"{name}/shape", np.array(shape, np.int64))], name)


def c2f(g, x, c2, n, shortcut, name):
    """C2f: 1x1 cv1 to 2c, Split into halves, n Bottlenecks (3x3, 3x3, e=1.0, residual Add
    if shortcut) chained on the last chunk, Concat all 2+n chunks, 1x1 cv2 to c2."""
    c = c2 // 2
    ys = g.split(g.conv(x, 2 * c, 1, 1, f"{name}/cv1"), [c, c], name)
    for i in range(n):
        b = f"{name}/m.{i}"
        t = g.conv(g.conv(ys[-1], c, 3, 1, f"{b}/cv1"), c, 3, 1, f"{b}/cv2")
        ys.append(g.add(ys[-1], t, b) if shortcut else t)
    return g.conv(g.concat(ys, name), c2, 1, 1, f"{name}/cv2")


def sppf(g, x, c2, name, k=5):
    """SPPF: 1x1 to c/2, three chained MaxPool(k, stride 1, pad k//2), Concat the 4, 1x1 to c2."""
    ys = [g.conv(x, g.shape[x][0] // 2, 1, 1, f"{name}/cv1")]
    for i in range(3):
        v = np.pad(g.val[ys[-1]], ((0, 0), (0, 0)) + ((k // 2,) * 2,) * 2, constant_values=-np.inf)
        ys.append(g.op("MaxPool", [ys[-1]], f"{name}/m", shape=g.shape[ys[-1]],
                       val=sliding_window_view(v, (k, k), axis=(2, 3)).max(axis=(4, 5)),
                       ceil_mode=0, dilations=[1, 1], kernel_shape=[k, k], pads=[k // 2] * 4,
                       strides=[1, 1]))
    return g.conv(g.concat(ys, name), c2, 1, 1, f"{name}/cv2")


def upsample(g, x, name):
    """nn.Upsample(scale_factor=2, mode='nearest') as torch exports it: Resize(X, '', scales)."""
    (c, h, w), v = g.shape[x], g.val[x]
    return g.op("Resize", [x, "", g.const(f"{name}/scales", np.array([1, 1, 2, 2], np.float32))],
                name, shape=(c, 2 * h, 2 * w), val=v.repeat(2, axis=2).repeat(2, axis=3),
                coordinate_transformation_mode="asymmetric", cubic_coeff_a=-0.75,
                mode="nearest", nearest_mode="floor")


def detect(g, feats, strides, name):
    """Exported YOLOv8 Detect head: per level a box branch (cv2 -> 64 = 4 x 16 DFL bins) and a
    class branch (cv3 -> 80), concat -> [1, 144, H*W], concat levels -> [1, 144, A], then DFL
    decode, dist2bbox (xywh) * stride and Sigmoid on the class logits."""
    c2 = max(16, g.shape[feats[0]][0] // 4, 4 * REG_MAX)  # 64
    c3 = max(g.shape[feats[0]][0], min(NC, 100))          # 80
    flat, anchors, stride_row = [], [], []
    for i, (x, s) in enumerate(zip(feats, strides)):
        b, c = f"{name}/cv2.{i}/cv2.{i}", f"{name}/cv3.{i}/cv3.{i}"
        bx = g.conv2d(g.conv(g.conv(x, c2, 3, 1, f"{b}.0"), c2, 3, 1, f"{b}.1"),
                      4 * REG_MAX, 1, 1, f"{b}.2", mean=np.zeros(4 * REG_MAX))
        cl = g.conv2d(g.conv(g.conv(x, c3, 3, 1, f"{c}.0"), c3, 3, 1, f"{c}.1"),
                      NC, 1, 1, f"{c}.2", mean=np.full(NC, CLS_BIAS))  # a class prior, as
        # ultralytics' bias_init: few anchors pass a 0.25 confidence threshold, not all or none
        cat = g.concat([bx, cl], f"{name}/level_{i}")
        _, h, w = g.shape[cat]
        flat.append(g.reshape(cat, [1, 4 * REG_MAX + NC, h * w], f"{name}/level_{i}"))
        # make_anchors: cell centres (x + 0.5, y + 0.5) in grid units, row-major over (y, x)
        yy, xx = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
        anchors.append(np.stack([xx.ravel(), yy.ravel()]))
        stride_row.append(np.full(h * w, s))
    a = sum(x.shape[1] for x in anchors)
    box, cls = g.split(g.op("Concat", flat, name, axis=2), [4 * REG_MAX, NC], name)
    # DFL: [1,64,A] -> [1,4,16,A] -> Transpose [1,16,4,A] -> Softmax over the 16 bins ->
    # 1x1 Conv with fixed weights 0..15 (expected distance) -> [1,4,A]
    t = g.op("Transpose", [g.reshape(box, [1, 4, REG_MAX, a], f"{name}/dfl")], f"{name}/dfl",
             perm=[0, 2, 1, 3])
    t = g.op("Softmax", [t], f"{name}/dfl", axis=1)
    dw = g.const("model.22.dfl.conv.weight", np.arange(REG_MAX, dtype=np.float32).reshape(1, REG_MAX, 1, 1))
    t = g.op("Conv", [t, dw], f"{name}/dfl/conv", dilations=[1, 1], group=1, kernel_shape=[1, 1],
             pads=[0, 0, 0, 0], strides=[1, 1])
    g.params += REG_MAX
    g.macs += REG_MAX * 4 * a
    # dist2bbox: left-top / right-bottom distances around each anchor -> centre xy and wh
    lt, rb = g.split(g.reshape(t, [1, 4, a], f"{name}/dfl"), [2, 2], f"{name}/dist2bbox")
    anc = g.const(f"{name}/anchors", np.concatenate(anchors, 1)[None].astype(np.float32))
    x1y1 = g.op("Sub", [anc, lt], f"{name}/dist2bbox")
    x2y2 = g.op("Add", [anc, rb], f"{name}/dist2bbox")
    cxy = g.op("Div", [g.op("Add", [x1y1, x2y2], f"{name}/dist2bbox"),
                       g.const(f"{name}/two", np.array(2, np.float32))], f"{name}/dist2bbox")
    wh = g.op("Sub", [x2y2, x1y1], f"{name}/dist2bbox")
    dbox = g.op("Concat", [cxy, wh], f"{name}/dist2bbox", axis=1)
    st = g.const(f"{name}/strides", np.concatenate(stride_row)[None].astype(np.float32))
    dbox = g.op("Mul", [dbox, st], name)  # grid units -> input pixels
    return g.op("Concat", [dbox, g.op("Sigmoid", [cls], name)], name, out="output0", axis=1), a


def build(imgsz, seed):
    # Calibration batch at the export size, pixels in [0, 1]: a "dead leaves" image (300
    # random-colour rectangles, power-law sizes: flat regions and sharp edges at all scales,
    # the classic model of natural-image statistics) and white noise (what benchmarks feed).
    # Normalising every conv on both keeps photos' and noise's activations O(1) to the end.
    crng, n = np.random.default_rng([seed, 1]), imgsz
    leaves = np.empty((3, n, n))
    leaves[:] = crng.random((3, 1, 1))
    for _ in range(300):
        (h, w), (y0, x0) = (n / 2 * crng.random(2) ** 2 + 4).astype(int), (crng.random(2) * n).astype(int)
        leaves[:, y0:y0 + h, x0:x0 + w] = crng.random((3, 1, 1))
    g = Graph(np.random.default_rng(seed), np.stack([leaves, crng.random((3, n, n))]))
    g.shape["images"] = (3, imgsz, imgsz)
    m = lambda i: f"/model.{i}"  # ultralytics-style node names: /model.N/...
    # backbone (yolov8.yaml at scale n: depth 0.33, width 0.25)
    x = g.conv("images", 16, 3, 2, m(0))         # P1/2
    x = g.conv(x, 32, 3, 2, m(1))                 # P2/4
    x = c2f(g, x, 32, 1, True, m(2))
    x = g.conv(x, 64, 3, 2, m(3))                 # P3/8
    p3 = x = c2f(g, x, 64, 2, True, m(4))
    x = g.conv(x, 128, 3, 2, m(5))                # P4/16
    p4 = x = c2f(g, x, 128, 2, True, m(6))
    x = g.conv(x, 256, 3, 2, m(7))                # P5/32
    x = c2f(g, x, 256, 1, True, m(8))
    p5 = x = sppf(g, x, 256, m(9))
    # head (PAN-FPN): top-down then bottom-up, C2f without shortcut
    x = g.concat([upsample(g, x, m(10)), p4], m(11))
    h12 = x = c2f(g, x, 128, 1, False, m(12))
    x = g.concat([upsample(g, x, m(13)), p3], m(14))
    o3 = x = c2f(g, x, 64, 1, False, m(15))       # P3 out, stride 8
    x = g.concat([g.conv(x, 64, 3, 2, m(16)), h12], m(17))
    o4 = x = c2f(g, x, 128, 1, False, m(18))      # P4 out, stride 16
    x = g.concat([g.conv(x, 128, 3, 2, m(19)), p5], m(20))
    o5 = c2f(g, x, 256, 1, False, m(21))          # P5 out, stride 32
    _, a = detect(g, [o3, o4, o5], [8, 16, 32], m(22))

    graph = helper.make_graph(
        g.nodes, "main_graph",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, imgsz, imgsz])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + NC, a])],
        initializer=g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)],
                              producer_name="bench/make_yolov8n.py", ir_version=8)
    helper.set_model_props(model, {
        "description": "YOLOv8n-sized random-weight benchmark model made by bench/make_yolov8n.py",
        "stride": "32", "task": "detect", "batch": "1", "imgsz": f"[{imgsz}, {imgsz}]",
        "names": str(dict(enumerate(COCO)))})
    onnx.checker.check_model(model, full_check=True)  # full_check also runs shape inference
    return model, g, a


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", help="output .onnx path")
    ap.add_argument("--imgsz", type=int, default=640)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.imgsz % 32 or args.imgsz < 64:
        ap.error("--imgsz must be a multiple of 32 (the largest stride), at least 64")
    model, g, a = build(args.imgsz, args.seed)
    data = model.SerializeToString()
    with open(args.out, "wb") as f:
        f.write(data)
    print(json.dumps({"path": args.out, "params": int(g.params), "gflops": round(2 * g.macs / 1e9, 3),
                      "input": [1, 3, args.imgsz, args.imgsz], "output": [1, 4 + NC, a],
                      "nodes": len(g.nodes), "seed": args.seed,
                      "sha256": hashlib.sha256(data).hexdigest()}))


if __name__ == "__main__":
    main()
