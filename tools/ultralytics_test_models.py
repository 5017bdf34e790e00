#!/usr/bin/env python3
"""Tiny detectors trained and exported by ultralytics itself, one per export
option a user can pick, with ultralytics' and onnxruntime's answers on a
fixed frame: what rovmap must reproduce (tests/ultralytics_exports.rs).

Regenerate from the repository root, in a tool venv:

    python3 -m venv /tmp/ul && /tmp/ul/bin/pip install ultralytics onnx onnxruntime onnxslim
    /tmp/ul/bin/python tools/ultralytics_test_models.py

(set ROVMAP_ULTRALYTICS_WORK=DIR to keep the data set and the trained
weights there between runs; torch comes with ultralytics, a few GB; nothing else is downloaded: the
models are built from ultralytics' own yaml files at a tiny width and
trained for a minute on a synthetic data set of red and green squares that
this script draws). It writes `fixtures/detector/ultralytics/`:

| file | export | what it tests |
|---|---|---|
| `v8.onnx` | `format=onnx imgsz=128` (YOLOv8, DFL head) | the plain export |
| `v8_dynamic.onnx` | `dynamic=True` | symbolic batch, height and width; run at the metadata's imgsz |
| `v8_nms.onnx` | `nms=True` | NonMaxSuppression inside the graph, rows `x1 y1 x2 y2 score class` |
| `v8_half.onnx` | `half=True` (on CPU: float16 weights and activations, float32 input and output) | fp16 |
| `v8_rect.onnx` | `imgsz=[96,160]` | a rectangular input |
| `v8_int8_qdq.onnx` | `int8=True data=...` (static QDQ, onnxruntime's quantiser, calibrated on the data set) | static int8 |
| `v8_int8_dynamic.onnx` | `onnxruntime.quantization.quantize_dynamic` on `v8.onnx` (what most int8 scripts do) | ConvInteger + DynamicQuantizeLinear |
| `v10.onnx` | YOLOv10 (`v10Detect`, end-to-end, top-k in the graph) | end2end rows |
| `yolo26.onnx` | YOLO26 (end-to-end, reg_max 1) | end2end rows |
| `rtdetr.onnx` | RT-DETR (`RTDETRDecoder`, a tiny decoder) | normalised cx cy w h rows, stretched input |
| `scene.png` | | the fixed 200x150 frame every model sees |
| `reference.json` | | per model: ultralytics' `predict` detections on `scene.png` (conf 0.25, IoU 0.45), and onnxruntime's raw output on ultralytics' own preprocessing of it |

Ultralytics' version and each model's metadata are written into
`reference.json`, so a test failure can be traced to an export change.
"""

import json
import os
import shutil
import tempfile

import cv2
import numpy as np
import onnx
import onnxruntime as ort
import torch
import ultralytics
import yaml
from onnxruntime.quantization import QuantType, quantize_dynamic
from ultralytics import RTDETR, YOLO
from ultralytics.data.augment import LetterBox

OUT = os.path.join("fixtures", "detector", "ultralytics")
NAMES = ["red", "green"]
COLOURS_BGR = [(40, 40, 230), (40, 210, 40)]
IMGSZ = 128
SEED = 0
CONF, IOU = 0.25, 0.45
CFG = os.path.join(os.path.dirname(ultralytics.__file__), "cfg", "models")


def draw_scene(rng, width, height):
    """A blue-grey noisy pool floor with 1-3 red or green squares; YOLO labels."""
    img = np.empty((height, width, 3), np.uint8)
    img[:] = (150, 120, 90)
    img = np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)
    labels = []
    for _ in range(rng.integers(1, 4)):
        cls = int(rng.integers(0, 2))
        side = int(rng.integers(14, 40))
        x0, y0 = int(rng.integers(0, width - side)), int(rng.integers(0, height - side))
        cv2.rectangle(img, (x0, y0), (x0 + side - 1, y0 + side - 1), COLOURS_BGR[cls], -1)
        labels.append((cls, (x0 + side / 2) / width, (y0 + side / 2) / height, side / width, side / height))
    return img, labels


def fixed_scene():
    """The 200x150 test frame: two red and two green squares of 18-34 px,
    one touching the right edge, on the data set's floor."""
    img, _ = draw_scene(np.random.default_rng(1234), 200, 150)
    img[:] = np.clip(np.random.default_rng(99).normal(0, 8, img.shape) + (150, 120, 90), 0, 255).astype(np.uint8)
    for cls, (x0, y0, side) in ((0, (20, 18, 30)), (1, (140, 40, 34)), (1, (40, 108, 26)), (0, (182, 96, 18))):
        cv2.rectangle(img, (x0, y0), (x0 + side - 1, y0 + side - 1), COLOURS_BGR[cls], -1)
    return img


def write_dataset(root, count=96):
    rng = np.random.default_rng(SEED)
    for split in ("train", "val"):
        os.makedirs(os.path.join(root, "images", split), exist_ok=True)
        os.makedirs(os.path.join(root, "labels", split), exist_ok=True)
    for i in range(count):
        split = "val" if i % 8 == 0 else "train"
        img, labels = draw_scene(rng, 160, 120)
        cv2.imwrite(os.path.join(root, "images", split, f"{i:03d}.png"), img)
        with open(os.path.join(root, "labels", split, f"{i:03d}.txt"), "w") as f:
            f.writelines(f"{c} {x:.6f} {y:.6f} {w:.6f} {h:.6f}\n" for c, x, y, w, h in labels)
    data = os.path.join(root, "squares.yaml")
    with open(data, "w") as f:
        yaml.safe_dump({"path": root, "train": "images/train", "val": "images/val", "names": dict(enumerate(NAMES))}, f)
    return data


def tiny_yaml(root, source, name, width=0.0625, depth=0.33, head=None):
    """Ultralytics' own model yaml at a tiny scale `t` (8-16 channels)."""
    with open(os.path.join(CFG, source)) as f:
        cfg = yaml.safe_load(f)
    cfg["nc"] = len(NAMES)
    cfg["scales"] = {"t": [depth, width, 256]}
    if head is not None:
        cfg["head"][-1] = head
    path = os.path.join(root, name)
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f)
    return path


def tiny_rtdetr_yaml(root):
    """RT-DETR-l's structure (convolutional backbone, AIFI encoder on P5,
    FPN/PAN of RepC3, RTDETRDecoder) at 16-32 channels, with a one-layer
    32-wide decoder of 50 queries: RT-DETR-l itself is 30 MB at any width
    (its HGBlocks are not scaled)."""
    cfg = {
        "nc": len(NAMES),
        "scales": {"t": [1.0, 1.0, 256]},
        "backbone": [
            [-1, 1, "Conv", [16, 3, 2]],  # 0 P1/2
            [-1, 1, "Conv", [16, 3, 2]],  # 1 P2/4
            [-1, 1, "Conv", [32, 3, 2]],  # 2 P3/8
            [-1, 1, "Conv", [32, 3, 2]],  # 3 P4/16
            [-1, 1, "Conv", [32, 3, 2]],  # 4 P5/32
        ],
        "head": [
            [-1, 1, "Conv", [32, 1, 1, None, 1, 1, False]],  # 5
            [-1, 1, "AIFI", [64, 4]],  # 6
            [-1, 1, "Conv", [32, 1, 1]],  # 7 Y5
            [-1, 1, "nn.Upsample", [None, 2, "nearest"]],
            [3, 1, "Conv", [32, 1, 1, None, 1, 1, False]],
            [[-2, -1], 1, "Concat", [1]],
            [-1, 1, "RepC3", [32]],
            [-1, 1, "Conv", [32, 1, 1]],  # 12 Y4
            [-1, 1, "nn.Upsample", [None, 2, "nearest"]],
            [2, 1, "Conv", [32, 1, 1, None, 1, 1, False]],
            [[-2, -1], 1, "Concat", [1]],
            [-1, 1, "RepC3", [32]],  # 16 X3
            [-1, 1, "Conv", [32, 3, 2]],
            [[-1, 12], 1, "Concat", [1]],
            [-1, 1, "RepC3", [32]],  # 19 F4
            [-1, 1, "Conv", [32, 3, 2]],
            [[-1, 7], 1, "Concat", [1]],
            [-1, 1, "RepC3", [32]],  # 22 F5
            [[16, 19, 22], 1, "RTDETRDecoder", ["nc", 32, 50, 4, 4, 1, 64]],
        ],
    }
    path = os.path.join(root, "rtdetr-t.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f)
    return path


def train(model, data, root, name, epochs):
    weights = os.path.join(root, name, "weights", "last.pt")
    if os.path.exists(weights):  # a kept work folder (ROVMAP_ULTRALYTICS_WORK)
        return weights
    model.train(
        data=data, imgsz=IMGSZ, epochs=epochs, batch=16, workers=0, device="cpu", seed=SEED, deterministic=True,
        project=root, name=name, exist_ok=True, plots=False, verbose=False, amp=False, mosaic=0.0, val=False,
    )
    return weights


def export(weights, name, cls=YOLO, **args):
    path = cls(weights).export(format="onnx", device="cpu", **args)
    target = os.path.join(OUT, name)
    shutil.move(path, target)
    return target


def run_ort(path, x):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(path, opts, providers=["CPUExecutionProvider"])
    (y, *_) = sess.run(None, {sess.get_inputs()[0].name: x})
    return y


def ultralytics_input(scene_bgr, width, height, stretch):
    """Ultralytics' predict preprocessing: letterbox (or stretch, RT-DETR), BGR->RGB, /255, NCHW."""
    boxed = LetterBox((height, width), auto=False, scale_fill=stretch)(image=scene_bgr)
    return np.ascontiguousarray(boxed[..., ::-1].transpose(2, 0, 1)[None]).astype(np.float32) / 255.0


def reference(path, scene_path, scene_bgr, cls=YOLO, stretch=False):
    meta = {p.key: p.value for p in onnx.load(path).metadata_props}
    height, width = eval(meta["imgsz"])  # noqa: S307 (our own export's text)
    x = ultralytics_input(scene_bgr, width, height, stretch)
    raw = run_ort(path, x)
    # rect=False: a dynamic export runs at its imgsz, as rovmap runs it (by
    # default ultralytics shrinks its input to the frame's aspect ratio).
    model = cls(path) if cls is RTDETR else cls(path, task="detect")
    result = model.predict(scene_path, imgsz=[height, width], conf=CONF, iou=IOU, device="cpu", rect=False,
                           verbose=False)[0]
    boxes = result.boxes
    return {
        "imgsz": [height, width],
        "metadata": meta,
        "input_mean": float(x.mean()),
        "raw_shape": list(raw.shape),
        "raw": raw.astype(np.float32).ravel().tolist(),
        "detections": [
            {"bbox": [round(float(v), 4) for v in b], "score": round(float(s), 6), "class_id": int(c)}
            for b, s, c in zip(boxes.xyxy.tolist(), boxes.conf.tolist(), boxes.cls.tolist())
        ],
    }


def main():
    torch.manual_seed(SEED)
    os.makedirs(OUT, exist_ok=True)
    keep = os.environ.get("ROVMAP_ULTRALYTICS_WORK")
    root = keep or tempfile.mkdtemp(prefix="rovmap-ultralytics-")
    data = os.path.join(root, "squares.yaml") if keep and os.path.exists(os.path.join(root, "squares.yaml")) \
        else write_dataset(root)
    scene = fixed_scene()
    scene_path = os.path.join(OUT, "scene.png")
    cv2.imwrite(scene_path, scene)

    v8 = train(YOLO(tiny_yaml(root, "v8/yolov8.yaml", "yolov8t.yaml")), data, root, "v8", epochs=60)
    v10 = train(YOLO(tiny_yaml(root, "v10/yolov10n.yaml", "yolov10t.yaml")), data, root, "v10", epochs=60)
    y26 = train(YOLO(tiny_yaml(root, "26/yolo26.yaml", "yolo26t.yaml")), data, root, "y26", epochs=60)
    detr = train(RTDETR(tiny_rtdetr_yaml(root)), data, root, "detr", epochs=80)

    models = {
        "v8.onnx": export(v8, "v8.onnx", imgsz=IMGSZ),
        "v8_dynamic.onnx": export(v8, "v8_dynamic.onnx", imgsz=IMGSZ, dynamic=True),
        "v8_nms.onnx": export(v8, "v8_nms.onnx", imgsz=IMGSZ, nms=True, conf=0.01, iou=IOU),
        "v8_half.onnx": export(v8, "v8_half.onnx", imgsz=IMGSZ, half=True),
        "v8_rect.onnx": export(v8, "v8_rect.onnx", imgsz=[96, 160]),
        "v8_int8_qdq.onnx": export(v8, "v8_int8_qdq.onnx", imgsz=IMGSZ, int8=True, data=data, fraction=1.0),
        # nms=False asks for the NMS-free (one-to-one) head of an end-to-end model.
        "v10.onnx": export(v10, "v10.onnx", imgsz=IMGSZ, nms=False),
        "yolo26.onnx": export(y26, "yolo26.onnx", imgsz=IMGSZ, nms=False),
        "rtdetr.onnx": export(detr, "rtdetr.onnx", cls=RTDETR, imgsz=IMGSZ),
    }
    dynamic_int8 = os.path.join(OUT, "v8_int8_dynamic.onnx")
    quantize_dynamic(models["v8.onnx"], dynamic_int8, weight_type=QuantType.QUInt8)
    # quantize_dynamic keeps the metadata; AutoBackend needs it to predict.
    models["v8_int8_dynamic.onnx"] = dynamic_int8

    refs = {"ultralytics": ultralytics.__version__, "onnxruntime": ort.__version__, "conf": CONF, "iou": IOU,
            "names": NAMES, "models": {}}
    for name, path in sorted(models.items()):
        cls = RTDETR if name.startswith("rtdetr") else YOLO
        refs["models"][name] = reference(path, scene_path, scene, cls=cls, stretch=cls is RTDETR)
        print(name, os.path.getsize(path), "bytes,", len(refs["models"][name]["detections"]), "detections")
    with open(os.path.join(OUT, "reference.json"), "w") as f:
        json.dump(refs, f, separators=(",", ":"))
    if not keep:
        shutil.rmtree(root)


if __name__ == "__main__":
    main()
