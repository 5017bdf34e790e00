#!/usr/bin/env python3
"""The native peers of rovmap's benchmark harness (bench/run.mjs): OpenCV for
HSV segmentation and onnxruntime for detection, timed on the inputs `rovmap
bench --inputs DIR` wrote, in the same run. Prints one JSON object.

    python3 bench/peers.py DIR --bounds H0 H1 S0 S1 V0 V1 --runs N --model M.onnx [--model ...]

Segmentation: the same work rovmap's segmenter does on a 1920x1080 RGB frame:
cv2.cvtColor(RGB2HSV) + cv2.inRange + the largest 8-connected component
(cv2.connectedComponentsWithStats) and its centroid.
Detection: onnxruntime's CPU provider with all graph optimisations, on one
thread (intra_op = inter_op = 1) and on all cores (onnxruntime's default),
on the harness's fixed input x[i] = (i mod 255) / 255 (as rovmap's).
Each figure: one warm-up, then the median (and minimum) of N calls.
"""
import argparse
import json
import os
import time

import cv2
import numpy as np
import onnxruntime as ort


def timed(runs, f):
    f()
    ms = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ms.append((time.perf_counter() - t) * 1e3)
    ms.sort()
    return {"samples": runs, "median_ms": ms[len(ms) // 2], "min_ms": ms[0]}


def segment(rgb, lo, hi):
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, lo, hi)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n < 2:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return int(stats[best, cv2.CC_STAT_AREA]), centroids[best].tolist()


def session(model, threads):
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    if threads:
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
    return ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("inputs")
    ap.add_argument("--bounds", type=int, nargs=6, required=True)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--model", action="append", default=[])
    a = ap.parse_args()
    cv2.setNumThreads(1)  # rovmap's segmenter runs on one thread
    out = {"opencv": cv2.__version__, "onnxruntime": ort.__version__, "cores": os.cpu_count()}
    meta = json.load(open(os.path.join(a.inputs, "frame1080.json")))
    rgb = np.fromfile(os.path.join(a.inputs, "frame1080.rgb"), dtype=np.uint8).reshape(meta["height"], meta["width"], 3)
    h0, h1, s0, s1, v0, v1 = a.bounds
    lo, hi = np.array([h0, s0, v0], np.uint8), np.array([h1, s1, v1], np.uint8)
    largest = segment(rgb, lo, hi)
    out["segmentation"] = dict(timed(a.runs, lambda: segment(rgb, lo, hi)), frame=[meta["width"], meta["height"]],
                               largest_area_px=largest and largest[0], centroid_px=largest and largest[1])
    out["detection"] = []
    for model in a.model:
        row = {"model": model}
        for label, threads in (("one_thread", 1), ("all_threads", 0)):
            sess = session(model, threads)
            inp = sess.get_inputs()[0]
            shape = [int(d) for d in inp.shape]
            x = (np.arange(np.prod(shape)) % 255 / 255).astype(np.float32).reshape(shape)
            feed = {inp.name: x}
            row[label] = timed(a.runs, lambda: sess.run(None, feed))
            row["output_head"] = sess.run(None, feed)[0].ravel()[:8].tolist()
        out["detection"].append(row)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
