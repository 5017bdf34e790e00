"""Evaluates the shipped ONNX detector with onnxruntime on a validation set.

    python3 tools/detector/evaluate.py fixtures/detector/litter.onnx /work/scratch/detector_data/val \
        --out fixtures/detector [--train-info RUN/train_info.json] [--train-data TRAIN_DIR]

Each 640x360 JPEG is decoded (OpenCV), letterboxed to 320x320 (INTER_LINEAR
to 320x180, centred, padding 114, /255), run through the model, and
post-processed like ultralytics' val: best class per anchor, conf > 0.001,
class-aware NMS at IoU 0.7, at most 300 boxes. Detections that match no
ground truth but cover an `ignore` box (too small / mostly hidden item) are
dropped. mAP@0.5 and mAP@0.5:0.95 use COCO's 101-point interpolation;
precision/recall are reported at conf 0.25 and at the best-F1 confidence.

Writes OUT/metrics.json, OUT/confusion_matrix.json and OUT/confusion_matrix.png
(ultralytics' convention: conf 0.25, matching IoU 0.45 regardless of class,
rows = predicted, columns = true, last row/column = background).
"""

import argparse
import hashlib
import json
import os
import sys
import time

import numpy as np
import onnxruntime as ort

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
from model import NAMES  # noqa: E402


def plot_confusion(matrix, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = NAMES + ["background"]
    n = len(labels)
    # Column-normalised (share of each true class), counts annotated.
    col = matrix.sum(0, keepdims=True)
    norm = matrix / np.maximum(col, 1)
    fig, ax = plt.subplots(figsize=(6.4, 5.4), dpi=120)
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(n):
        for j in range(n):
            if matrix[i, j] == 0 and not (i == n - 1 and j == n - 1):
                continue
            txt = "" if (i == n - 1 and j == n - 1) else f"{norm[i, j]:.2f}\n({matrix[i, j]})"
            ax.text(j, i, txt, ha="center", va="center", fontsize=8, color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xticks(range(n), labels, rotation=30, ha="right")
    ax.set_yticks(range(n), labels)
    ax.set_xlabel("True")
    ax.set_ylabel("Predicted")
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("onnx")
    ap.add_argument("val")
    ap.add_argument("--out", default=None, help="directory for metrics.json and the confusion matrix")
    ap.add_argument("--train-info", default=None, help="train_info.json of the run (copied into metrics.json)")
    ap.add_argument("--train-data", default=None, help="training dataset directory (its summary.json is copied)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--conf", type=float, default=0.25, help="operating threshold for precision/recall")
    args = ap.parse_args()

    so = ort.SessionOptions()
    so.intra_op_num_threads = args.threads
    sess = ort.InferenceSession(args.onnx, so, providers=["CPUExecutionProvider"])
    files = common.list_images(args.val)
    outs, labels, ignore = [], [], []
    t0 = time.time()
    for f in files:
        rgb = common.read_rgb(f)
        lb, r, (px, py) = common.letterbox(rgb)
        out = sess.run(None, {"images": common.to_input(lb)})[0][0]
        outs.append(out)
        name = os.path.basename(f)[:-4]
        h, w = rgb.shape[:2]
        for lst, sub in ((labels, "labels"), (ignore, "ignore")):
            c, b = common.read_yolo(os.path.join(args.val, sub, name + ".txt"), w, h)
            lst.append(np.concatenate([c[:, None].astype(np.float32), b * r], 1))
    t_inf = time.time() - t0
    data = dict(labels=labels, ignore=ignore)
    metrics, cm = common.evaluate_outputs(outs, data, pad=(px, py), scale=1.0, conf_thr=args.conf)

    # Latency: one 320x320 inference, 1 thread, median of 50 after warm-up.
    so1 = ort.SessionOptions()
    so1.intra_op_num_threads = 1
    so1.inter_op_num_threads = 1
    s1 = ort.InferenceSession(args.onnx, so1, providers=["CPUExecutionProvider"])
    x = common.to_input(common.letterbox(common.read_rgb(files[0]))[0])
    for _ in range(5):
        s1.run(None, {"images": x})
    ts = []
    for _ in range(50):
        t = time.perf_counter()
        s1.run(None, {"images": x})
        ts.append(time.perf_counter() - t)

    import onnx

    meta = {p.key: p.value for p in onnx.load(args.onnx).metadata_props}
    model_bytes = open(args.onnx, "rb").read()
    summary_path = os.path.join(args.val, "summary.json")
    result = {
        "model": os.path.basename(args.onnx),
        "model_sha256": hashlib.sha256(model_bytes).hexdigest(),
        "model_bytes": len(model_bytes),
        "parameters": int(meta["params"]) if "params" in meta else None,
        "gflops_320x320": float(meta["gflops"]) if "gflops" in meta else None,
        "flops_note": "2 x multiply-accumulates of the convolutions (BatchNorm folded; activations, softmax and "
        "decoding not counted), one 320x320 image",
        "runtime": f"onnxruntime {ort.__version__} CPUExecutionProvider",
        "input": "letterbox 640x360 -> 320x320 (cv2 INTER_LINEAR to 320x180, centred, pad 114), RGB /255",
        "postprocess": "best class per anchor, conf > 0.001, class-aware NMS IoU 0.7, max 300; "
        "unmatched detections covering an ignore box (IoU >= 0.3 or >= 50 % inside) dropped",
        "ap_method": "COCO 101-point interpolation; mAP50_95 over IoU 0.50:0.05:0.95",
        **metrics,
        "confusion_matrix": {"conf": 0.25, "iou": 0.45, "file": "confusion_matrix.json"},
        "latency_ms_1thread": {
            "mean": float(np.mean(ts) * 1e3),
            "median": float(np.median(ts) * 1e3),
            "p90": float(np.percentile(ts, 90) * 1e3),
            "note": "one 320x320 inference, onnxruntime CPU EP, intra_op_num_threads=1, on a shared 2-core machine",
        },
        "eval_seconds": t_inf,
        "val_dataset": json.load(open(summary_path)) if os.path.exists(summary_path) else None,
    }
    if args.train_data and os.path.exists(os.path.join(args.train_data, "summary.json")):
        result["train_dataset"] = json.load(open(os.path.join(args.train_data, "summary.json")))
    if args.train_info and os.path.exists(args.train_info):
        result["training"] = json.load(open(args.train_info))
    print(json.dumps({k: result[k] for k in ("mAP50", "mAP50_95", "per_class", "at_conf", "best_f1")}, indent=1))
    print("confusion matrix (rows predicted, cols true; plastic glass carton metal background):")
    print(cm.matrix)
    print(f"latency (1 thread): mean {result['latency_ms_1thread']['mean']:.2f} ms, median {result['latency_ms_1thread']['median']:.2f} ms")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        json.dump(result, open(os.path.join(args.out, "metrics.json"), "w"), indent=1)
        cmj = {
            "names": NAMES + ["background"],
            "rows": "predicted",
            "columns": "true",
            "conf": 0.25,
            "iou": 0.45,
            "convention": "ultralytics ConfusionMatrix (detect): detections with conf > 0.25 matched to ground truth "
            "at IoU > 0.45 regardless of class, each gt and detection once (highest IoU first); unmatched gt -> "
            "background row, unmatched detection -> background column",
            "images": len(outs),
            "matrix": cm.matrix.tolist(),
        }
        json.dump(cmj, open(os.path.join(args.out, "confusion_matrix.json"), "w"), indent=1)
        plot_confusion(
            cm.matrix,
            os.path.join(args.out, "confusion_matrix.png"),
            f"litter.onnx on {len(outs)} validation frames (conf 0.25, IoU 0.45)",
        )


if __name__ == "__main__":
    main()
