"""Shared by train.py, evaluate.py and onnxruntime_reference.py: the dataset
(images + YOLO labels + ignore boxes from `detector_dataset`), the letterbox,
NMS and the mAP / confusion-matrix metrics."""

import os
import glob

import cv2
import numpy as np

from model import NAMES

IMGSZ = 320
PAD_VALUE = 114
FRAME_W, FRAME_H = 640, 360


def resize_frame(rgb):
    """640x360 -> 320x180, cv2 INTER_LINEAR (half-pixel centres; for this exact
    2x reduction every output pixel is the mean of a 2x2 block). Ultralytics'
    LetterBox uses the same call."""
    h, w = rgb.shape[:2]
    r = min(IMGSZ / h, IMGSZ / w)
    nw, nh = int(round(w * r)), int(round(h * r))
    if (nw, nh) == (w, h):
        return rgb
    return cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)


def letterbox(rgb):
    """RGB uint8 frame -> (uint8 [320, 320, 3] letterboxed, scale, (pad_x, pad_y)).
    Ultralytics' LetterBox(auto=False, center=True), padding 114."""
    h, w = rgb.shape[:2]
    r = min(IMGSZ / h, IMGSZ / w)
    small = resize_frame(rgb)
    nh, nw = small.shape[:2]
    dw, dh = (IMGSZ - nw) / 2, (IMGSZ - nh) / 2
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    out = cv2.copyMakeBorder(small, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(PAD_VALUE,) * 3)
    return out, r, (left, top)


def to_input(lb):
    """uint8 HWC RGB -> float32 [1, 3, H, W] in 0..1."""
    return np.ascontiguousarray(lb.transpose(2, 0, 1)[None].astype(np.float32) / 255.0)


def read_rgb(path):
    bgr = cv2.imread(path, cv2.IMREAD_COLOR)
    if bgr is None:
        raise IOError(path)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_yolo(path, w, h):
    """YOLO label file -> (classes int [k], boxes float [k, 4] xyxy pixels of a w x h image)."""
    cls, boxes = [], []
    if os.path.exists(path):
        for line in open(path):
            p = line.split()
            if len(p) != 5:
                continue
            c, cx, cy, bw, bh = int(p[0]), *map(float, p[1:])
            cls.append(c)
            boxes.append([(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h])
    return np.array(cls, dtype=np.int64), np.array(boxes, dtype=np.float32).reshape(-1, 4)


def list_images(root):
    return sorted(glob.glob(os.path.join(root, "images", "*.jpg")))


def load_dataset(root, cache=True):
    """All frames of a dataset directory, resized to 320x180 (uint8 [N, 180, 320, 3]),
    labels and ignore boxes in 320x180 pixels. Cached as .npz next to the data."""
    cache_path = os.path.join(root, "cache_320.npz")
    files = list_images(root)
    names = [os.path.basename(f)[:-4] for f in files]
    if cache and os.path.exists(cache_path):
        z = np.load(cache_path, allow_pickle=True)
        if list(z["names"]) == names:
            return dict(names=names, images=z["images"], labels=list(z["labels"]), ignore=list(z["ignore"]))
    images, labels, ignore = [], [], []
    for f, n in zip(files, names):
        rgb = read_rgb(f)
        h, w = rgb.shape[:2]
        small = resize_frame(rgb)
        s = small.shape[1] / w
        images.append(small)
        c, b = read_yolo(os.path.join(root, "labels", n + ".txt"), w, h)
        labels.append(np.concatenate([c[:, None].astype(np.float32), b * s], 1))
        c, b = read_yolo(os.path.join(root, "ignore", n + ".txt"), w, h)
        ignore.append(np.concatenate([c[:, None].astype(np.float32), b * s], 1))
    images = np.stack(images)
    lab = np.empty(len(labels), dtype=object)
    ign = np.empty(len(ignore), dtype=object)
    lab[:] = labels
    ign[:] = ignore
    if cache:
        np.savez(cache_path, names=np.array(names), images=images, labels=lab, ignore=ign)
    return dict(names=names, images=images, labels=labels, ignore=ignore)


# ---------------------------------------------------------------- boxes, NMS


def xywh2xyxy(b):
    out = np.empty_like(b)
    out[..., 0] = b[..., 0] - b[..., 2] / 2
    out[..., 1] = b[..., 1] - b[..., 3] / 2
    out[..., 2] = b[..., 0] + b[..., 2] / 2
    out[..., 3] = b[..., 1] + b[..., 3] / 2
    return out


def _intersections(a, b):
    """Areas of intersection of xyxy boxes a [n, 4] and b [m, 4], [n, m]."""
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    return np.clip(rb - lt, 0, None).prod(2)


def _areas(a):
    return (a[:, 2:] - a[:, :2]).clip(0).prod(1)


def box_iou(a, b):
    """IoU matrix of xyxy boxes a [n, 4] and b [m, 4]."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), dtype=np.float32)
    inter = _intersections(a, b)
    return inter / (_areas(a)[:, None] + _areas(b)[None, :] - inter + 1e-9)


def box_ioa(a, b):
    """Intersection over a's area, [n, m]."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)), dtype=np.float32)
    return _intersections(a, b) / (_areas(a)[:, None] + 1e-9)


def nms(boxes, scores, iou_thres):
    order = scores.argsort()[::-1]
    keep = []
    while order.size:
        i = order[0]
        keep.append(i)
        if order.size == 1:
            break
        iou = box_iou(boxes[i : i + 1], boxes[order[1:]])[0]
        order = order[1:][iou <= iou_thres]
    return np.array(keep, dtype=np.int64)


def postprocess(out, conf=0.001, iou=0.7, max_det=300, max_nms=30000):
    """[4 + NC, N] model output -> detections [k, 6] (x1, y1, x2, y2, score, class)
    in input pixels: one box per anchor with its best class (ultralytics'
    multi_label=False), class-aware NMS (class offsets)."""
    boxes = xywh2xyxy(out[:4].T)
    scores_all = out[4:].T
    cls = scores_all.argmax(1)
    score = scores_all[np.arange(len(cls)), cls]
    m = score > conf
    boxes, score, cls = boxes[m], score[m], cls[m]
    if len(score) > max_nms:
        o = score.argsort()[::-1][:max_nms]
        boxes, score, cls = boxes[o], score[o], cls[o]
    keep = nms(boxes + cls[:, None] * 4096.0, score, iou)[:max_det]
    return np.concatenate([boxes[keep], score[keep, None], cls[keep, None].astype(np.float32)], 1)


def drop_ignored(det, gt, ignore, iou_match=0.5, ign_iou=0.3, ign_ioa=0.5):
    """Removes detections that match no ground-truth box (IoU >= iou_match,
    any class) but cover an ignore box (IoU >= ign_iou or >= ign_ioa of the
    detection inside it): the too-small / mostly hidden items are neither
    positives nor false positives."""
    if len(det) == 0 or len(ignore) == 0:
        return det
    keep = np.ones(len(det), dtype=bool)
    gt_iou = box_iou(det[:, :4], gt[:, 1:5]).max(1) if len(gt) else np.zeros(len(det))
    iou_i = box_iou(det[:, :4], ignore[:, 1:5]).max(1)
    ioa_i = box_ioa(det[:, :4], ignore[:, 1:5]).max(1)
    keep &= ~((gt_iou < iou_match) & ((iou_i >= ign_iou) | (ioa_i >= ign_ioa)))
    return det[keep]


# ---------------------------------------------------------------- metrics

IOUV = np.linspace(0.5, 0.95, 10)


def match_predictions(det, gt):
    """[k, 10] bool: detection i is a true positive at IoU threshold j
    (class-aware, each gt matched once, highest IoU first), as ultralytics."""
    correct = np.zeros((len(det), len(IOUV)), dtype=bool)
    if len(det) == 0 or len(gt) == 0:
        return correct
    iou = box_iou(gt[:, 1:5], det[:, :4])  # [g, k]
    iou = iou * (gt[:, 0:1] == det[None, :, 5])
    for j, t in enumerate(IOUV):
        g, d = np.nonzero(iou >= t)
        if len(g) == 0:
            continue
        v = iou[g, d]
        o = v.argsort()[::-1]
        g, d = g[o], d[o]
        _, u = np.unique(d, return_index=True)
        g, d = g[u], d[u]
        o = iou[g, d].argsort()[::-1]
        g, d = g[o], d[o]
        _, u = np.unique(g, return_index=True)
        correct[d[u], j] = True
    return correct


def compute_ap(recall, precision):
    """COCO 101-point interpolated AP."""
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[1.0], precision, [0.0]])
    mpre = np.flip(np.maximum.accumulate(np.flip(mpre)))
    x = np.linspace(0, 1, 101)
    return float(np.trapezoid(np.interp(x, mrec, mpre), x))


def ap_per_class(tp, conf, pred_cls, target_cls, nc=len(NAMES)):
    """Per-class AP at the 10 IoU thresholds [nc, 10]; recall/precision curves at IoU 0.5."""
    o = np.argsort(-conf)
    tp, conf, pred_cls = tp[o], conf[o], pred_cls[o]
    ap = np.zeros((nc, tp.shape[1]))
    curves = []
    for c in range(nc):
        i = pred_cls == c
        n_l = int((target_cls == c).sum())
        n_p = int(i.sum())
        if n_p == 0 or n_l == 0:
            curves.append((np.zeros(0), np.zeros(0), np.zeros(0)))
            continue
        fpc = (1 - tp[i]).cumsum(0)
        tpc = tp[i].cumsum(0)
        recall = tpc / (n_l + 1e-16)
        precision = tpc / (tpc + fpc)
        for j in range(tp.shape[1]):
            ap[c, j] = compute_ap(recall[:, j], precision[:, j])
        curves.append((conf[i], recall[:, 0], precision[:, 0]))
    return ap, curves


def pr_at(tp50, conf, pred_cls, target_cls, thr, nc=len(NAMES)):
    """Precision/recall per class and overall at a confidence threshold (IoU 0.5)."""
    res = {}
    m = conf >= thr
    tot_tp = tot_p = tot_l = 0
    for c in range(nc):
        i = m & (pred_cls == c)
        tp_c = int(tp50[i].sum())
        p_c = int(i.sum())
        l_c = int((target_cls == c).sum())
        res[NAMES[c]] = dict(
            precision=tp_c / p_c if p_c else 0.0, recall=tp_c / l_c if l_c else 0.0, tp=tp_c, fp=p_c - tp_c, fn=l_c - tp_c
        )
        tot_tp += tp_c
        tot_p += p_c
        tot_l += l_c
    res["all"] = dict(
        precision=tot_tp / tot_p if tot_p else 0.0,
        recall=tot_tp / tot_l if tot_l else 0.0,
        tp=tot_tp,
        fp=tot_p - tot_tp,
        fn=tot_l - tot_tp,
    )
    return res


class ConfusionMatrix:
    """Ultralytics' detection confusion matrix: rows = predicted class
    (+ background), columns = true class (+ background); detections with
    conf > conf, matched to ground truth at IoU > iou_thres regardless of class."""

    def __init__(self, nc=len(NAMES), conf=0.25, iou_thres=0.45):
        self.nc, self.conf, self.iou_thres = nc, conf, iou_thres
        self.matrix = np.zeros((nc + 1, nc + 1), dtype=np.int64)

    def process(self, det, gt):
        gt_cls = gt[:, 0].astype(int)
        det = det[det[:, 4] > self.conf]
        if len(gt) == 0:
            for dc in det[:, 5].astype(int):
                self.matrix[dc, self.nc] += 1
            return
        if len(det) == 0:
            for gc in gt_cls:
                self.matrix[self.nc, gc] += 1
            return
        det_cls = det[:, 5].astype(int)
        iou = box_iou(gt[:, 1:5], det[:, :4])
        g, d = np.nonzero(iou > self.iou_thres)
        if len(g):
            v = iou[g, d]
            m = np.stack([g, d, v], 1)
            m = m[m[:, 2].argsort()[::-1]]
            m = m[np.unique(m[:, 1], return_index=True)[1]]
            m = m[m[:, 2].argsort()[::-1]]
            m = m[np.unique(m[:, 0], return_index=True)[1]]
        else:
            m = np.zeros((0, 3))
        mg, md = m[:, 0].astype(int), m[:, 1].astype(int)
        for i, gc in enumerate(gt_cls):
            j = np.nonzero(mg == i)[0]
            if len(j) == 1:
                self.matrix[det_cls[md[j[0]]], gc] += 1
            else:
                self.matrix[self.nc, gc] += 1
        for i, dc in enumerate(det_cls):
            if not (md == i).any():
                self.matrix[dc, self.nc] += 1


def evaluate_outputs(outputs, dataset, pad=(0, 70), scale=1.0, conf_thr=0.25):
    """outputs: list of [4 + NC, N] arrays (letterboxed 320x320 input pixels) for
    the dataset's frames (labels in 320x180 pixels). Returns a metrics dict and
    the confusion matrix."""
    stats_tp, stats_conf, stats_cls, target_cls = [], [], [], []
    cm = ConfusionMatrix(conf=0.25, iou_thres=0.45)
    for out, gt, ign in zip(outputs, dataset["labels"], dataset["ignore"]):
        gt = gt.copy()
        ign = ign.copy()
        gt[:, 1:5] = gt[:, 1:5] * scale + np.array([pad[0], pad[1], pad[0], pad[1]])
        ign[:, 1:5] = ign[:, 1:5] * scale + np.array([pad[0], pad[1], pad[0], pad[1]])
        det = postprocess(out)
        det = drop_ignored(det, gt, ign)
        cm.process(det, gt)
        stats_tp.append(match_predictions(det, gt))
        stats_conf.append(det[:, 4])
        stats_cls.append(det[:, 5].astype(int))
        target_cls.append(gt[:, 0].astype(int))
    tp = np.concatenate(stats_tp)
    conf = np.concatenate(stats_conf)
    pcls = np.concatenate(stats_cls)
    tcls = np.concatenate(target_cls)
    ap, curves = ap_per_class(tp, conf, pcls, tcls)
    # Best-F1 confidence over all classes (IoU 0.5).
    o = np.argsort(-conf)
    tps = tp[o, 0].cumsum()
    ps = np.arange(1, len(o) + 1)
    f1 = 2 * tps / (ps + len(tcls))
    best = int(f1.argmax()) if len(f1) else 0
    best_thr = float(conf[o][best]) if len(f1) else 0.25
    metrics = {
        "mAP50": float(ap[:, 0].mean()),
        "mAP50_95": float(ap.mean()),
        "per_class": {
            NAMES[c]: {"AP50": float(ap[c, 0]), "AP50_95": float(ap[c].mean()), "instances": int((tcls == c).sum())}
            for c in range(len(NAMES))
        },
        "images": len(outputs),
        "instances": int(len(tcls)),
        "at_conf": {"conf": conf_thr, **pr_at(tp[:, 0], conf, pcls, tcls, conf_thr)},
        "best_f1": {"conf": best_thr, **pr_at(tp[:, 0], conf, pcls, tcls, best_thr)},
    }
    return metrics, cm
