"""onnxruntime's outputs of the shipped detector on three fixed inputs, for the
Rust (tract) check:

    python3 tools/detector/onnxruntime_reference.py fixtures/detector/litter.onnx \
        /work/scratch/detector_data/val/images/val_900003_016.jpg fixtures/detector/reference

Inputs, all float32 [1, 3, 320, 320] NCHW:
  0. the validation frame (copied as `image_0.jpg`), decoded by OpenCV and
     letterboxed (cv2 INTER_LINEAR to 320x180, centred, pad 114, /255);
  1. every value 114/255 (pure padding);
  2. uniform in [0, 1): splitmix64 seeded with 20240601, value k =
     (next() >> 40) / 2^24 (exact in f32), in NCHW order.

Inputs 0 and 2 are stored as raw little-endian f32 NCHW (`input_0.f32`,
`input_2.f32`, 1.2 MB each, what the Rust check feeds tract); input 0 is also
kept as its source JPEG. Input 1 is only described (a constant), and
`--raw-f32-inputs` writes it too. `reference.json` gives the sha256 of every
input's little-endian f32 bytes so a consumer that rebuilds one can check it
bit for bit. The directory stays under 3 MB.
Outputs: `output_K.f32`, onnxruntime's raw [1, 8, 2100] little-endian f32
(CPU EP, default graph optimisations).
"""

import argparse
import hashlib
import json
import os
import shutil
import sys

import cv2
import numpy as np
import onnx
import onnxruntime as ort

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

SEED = 20240601
MASK = (1 << 64) - 1


def splitmix64_uniform(n, seed):
    """n floats (exact f32) in [0, 1): (splitmix64 >> 40) / 2^24."""
    out = np.empty(n, dtype=np.float32)
    s = seed & MASK
    for i in range(n):
        s = (s + 0x9E3779B97F4A7C15) & MASK
        z = s
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        out[i] = np.float32(z >> 40) / np.float32(1 << 24)
    return out


def sha(b):
    return hashlib.sha256(b).hexdigest()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("onnx")
    ap.add_argument("image", help="a 640x360 validation JPEG (<= 60 KB)")
    ap.add_argument("out")
    ap.add_argument("--raw-f32-inputs", action="store_true", help="also write input_K.f32 (1.2 MB each)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    assert os.path.getsize(args.image) <= 60_000, "source JPEG over 60 KB"
    shutil.copyfile(args.image, os.path.join(args.out, "image_0.jpg"))

    lb, _, pad = common.letterbox(common.read_rgb(args.image))
    u8 = np.ascontiguousarray(lb.transpose(2, 0, 1)[None])  # [1, 3, 320, 320] uint8
    shape = [1, 3, 320, 320]
    n = int(np.prod(shape))
    x0 = u8.astype(np.float32) / np.float32(255.0)
    x1 = np.full(shape, np.float32(114) / np.float32(255.0), dtype=np.float32)
    x2 = splitmix64_uniform(n, SEED).reshape(shape)
    inputs = [x0, x1, x2]
    for stale in ("input_0.u8", "input_1.f32"):
        if os.path.exists(os.path.join(args.out, stale)):
            os.remove(os.path.join(args.out, stale))

    sess = ort.InferenceSession(args.onnx, providers=["CPUExecutionProvider"])
    so = ort.SessionOptions()
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    sess_plain = ort.InferenceSession(args.onnx, so, providers=["CPUExecutionProvider"])
    model_bytes = open(args.onnx, "rb").read()
    meta = {p.key: p.value for p in onnx.load(args.onnx).metadata_props}
    cases = []
    descr = [
        f"letterboxed validation frame image_0.jpg (OpenCV decode, INTER_LINEAR 640x360 -> 320x180, pad 114 at "
        f"x {pad[0]}, y {pad[1]}, /255 in f32 arithmetic), NCHW RGB",
        "every value float32(114) / float32(255) (bits 0x%08x)" % np.float32(114 / 255).view(np.uint32),
        f"uniform [0, 1): splitmix64 seed {SEED}, value k = float32(next() >> 40) / 2^24, NCHW order",
    ]
    for k, x in enumerate(inputs):
        x = np.ascontiguousarray(x, dtype="<f4")
        y = sess.run(None, {"images": x})[0].astype("<f4")
        y_plain = sess_plain.run(None, {"images": x})[0]
        y.tofile(os.path.join(args.out, f"output_{k}.f32"))
        stored = k != 1 or args.raw_f32_inputs
        if stored:
            x.tofile(os.path.join(args.out, f"input_{k}.f32"))
        case = {
            "input": {
                "file": f"input_{k}.f32" if stored else None,
                "shape": shape,
                "dtype": "float32 little-endian",
                "layout": "NCHW, RGB",
                "description": descr[k],
                "sha256_f32_le": sha(x.tobytes()),
                "min": float(x.min()),
                "max": float(x.max()),
            },
            "output": {
                "file": f"output_{k}.f32",
                "name": "output0",
                "shape": list(y.shape),
                "dtype": "float32 little-endian",
                "sha256": sha(y.tobytes()),
                "max_score": float(y[0, 4:].max()),
                "anchors_over_0.25": int((y[0, 4:].max(0) > 0.25).sum()),
                "max_abs_diff_vs_ort_no_graph_optimisation": {
                    "boxes_px": float(np.abs(y[:, :4] - y_plain[:, :4]).max()),
                    "scores": float(np.abs(y[:, 4:] - y_plain[:, 4:]).max()),
                },
            },
        }
        if k == 0:
            case["input"]["source_jpeg"] = "image_0.jpg"
            case["input"]["source_jpeg_sha256"] = sha(open(args.image, "rb").read())
            case["input"]["decode"] = (
                f"cv2.imread (OpenCV {cv2.__version__}, libjpeg-turbo) -> BGR2RGB -> cv2.resize INTER_LINEAR to 320x180 "
                "-> copyMakeBorder 70 rows top/bottom value 114 -> HWC->CHW -> float32 / 255"
            )
            det = common.postprocess(y[0], conf=0.25, iou=0.7)
            case["output"]["detections_conf_0.25"] = [
                {"box_xyxy": [round(float(v), 2) for v in d[:4]], "score": round(float(d[4]), 4), "class": int(d[5])}
                for d in det
            ]
        cases.append(case)
    ref = {
        "command": "python3 " + " ".join(sys.argv),
        "model": "litter.onnx",
        "model_sha256": sha(model_bytes),
        "model_metadata": meta,
        "onnxruntime": ort.__version__,
        "execution_provider": "CPUExecutionProvider",
        "graph_optimization_level": "default (ORT_ENABLE_ALL)",
        "input_name": "images",
        "output_name": "output0",
        "output_layout": "[1, 8, 2100]: rows 0-3 cx, cy, w, h (input pixels), rows 4-7 sigmoid scores "
        "(plastic, glass, carton, metal); anchors stride 8 (40x40), 16 (20x20), 32 (10x10), row-major",
        "tolerance_note": "boxes are in pixels (up to ~320, f32 ulp 3e-5 there): compare with "
        "|a - b| <= 1e-4 * max(1, |b|) on rows 0-3 and 1e-4 absolute on scores",
        "cases": cases,
    }
    json.dump(ref, open(os.path.join(args.out, "reference.json"), "w"), indent=1)
    total = sum(os.path.getsize(os.path.join(args.out, f)) for f in os.listdir(args.out))
    print(f"{args.out}: {len(os.listdir(args.out))} files, {total / 1e3:.0f} KB")
    for c in cases:
        print(c["input"]["description"][:60], "->", c["output"]["max_score"], c["output"]["max_abs_diff_vs_ort_no_graph_optimisation"])


if __name__ == "__main__":
    main()
