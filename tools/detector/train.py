"""Trains rovmap's litter detector on simulator frames (see README.md).

    python3 tools/detector/train.py --train /work/scratch/detector_data/train \
        --val /work/scratch/detector_data/val --epochs 30 --out /work/scratch/detector_runs/main

Frames are 640x360 JPEGs, letterboxed to 320x320 (320x180 centred, padding 114).
Most epochs train on a 320x192 crop of that canvas (the image plus 6 rows of
padding above and below, same stride phase as the full canvas: the network is
fully convolutional); the last `--full-epochs` epochs train on the full 320x320
canvas, exactly as at inference.

Loss: task-aligned assignment (alignment = score^0.5 * IoU^6, top 10 anchors
whose centre lies in the box grown to at least one stride), BCE class loss with
IoU-aware soft targets, CIoU box loss and distribution focal loss on the side
distances. Items the dataset marks as ignore (too small / mostly hidden) give no
class loss at the anchors inside them.
"""

import argparse
import json
import math
import os
import time

# Shared machine: sleeping (not spinning) OpenMP workers keep 2 threads fast
# while other jobs run (spinning made steps up to 8x slower under load).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import cv2
import numpy as np
import torch
import torch.nn.functional as F

import common
from model import NC, REG_MAX, STRIDES, Detector, ExportDetector, count_flops, count_params, flatten_outputs, make_anchors

# ---------------------------------------------------------------- augmentation


def augment(img, boxes, ign, rng, canvas_h, p_geo=0.5):
    """img uint8 [180, 320, 3] RGB; boxes/ign [k, 5] (cls, xyxy) in its pixels.
    Returns the canvas [canvas_h, 320, 3] and boxes in canvas pixels."""
    img = img.astype(np.float32)
    # Photometric: gain, contrast, saturation, a small hue rotation, gamma.
    gain = rng.uniform(0.7, 1.3)
    contrast = rng.uniform(0.75, 1.25)
    mean = img.mean()
    img = (img - mean) * contrast + mean * gain
    grey = img.mean(2, keepdims=True)
    img = grey + (img - grey) * rng.uniform(0.7, 1.3)
    if rng.random() < 0.5:
        # Channel gains (water colour): small.
        img = img * rng.uniform(0.9, 1.1, size=(1, 1, 3))
    img = np.clip(img, 0, 255)
    if rng.random() < 0.3:
        g = rng.uniform(0.8, 1.25)
        img = 255.0 * (img / 255.0) ** g
    if rng.random() < 0.25:
        img = img + rng.normal(0, rng.uniform(1, 5), img.shape)
    if rng.random() < 0.15:
        img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.4, 1.0))
    img = np.clip(img, 0, 255).astype(np.uint8)
    boxes = boxes.copy()
    ign = ign.copy()
    h, w = img.shape[:2]
    if rng.random() < 0.5:
        img = img[:, ::-1]
        for b in (boxes, ign):
            x1 = w - b[:, 3]
            x2 = w - b[:, 1]
            b[:, 1], b[:, 3] = x1, x2
    oy = (canvas_h - h) // 2  # 6 for 192, 70 for 320: same phase mod 32
    canvas = np.full((canvas_h, common.IMGSZ, 3), common.PAD_VALUE, dtype=np.uint8)
    if rng.random() < p_geo:
        s = rng.uniform(0.8, 1.25)
        nw, nh = int(round(w * s)), int(round(h * s))
        im = cv2.resize(np.ascontiguousarray(img), (nw, nh), interpolation=cv2.INTER_LINEAR)
        # Centre offset: up to 10 % of the width, the vertical room (keep most on canvas).
        dx = int(round((common.IMGSZ - nw) / 2 + rng.uniform(-0.1, 0.1) * common.IMGSZ))
        dy = int(round(oy + (h - nh) / 2 + rng.uniform(-0.08, 0.08) * h))
        x0, y0 = max(dx, 0), max(dy, 0)
        x1, y1 = min(dx + nw, common.IMGSZ), min(dy + nh, canvas_h)
        canvas[y0:y1, x0:x1] = im[y0 - dy : y1 - dy, x0 - dx : x1 - dx]
        # The letterbox frame's pad value outside the scaled image stays 114.
        out = []
        for b in (boxes, ign):
            b[:, 1:5] *= s
            b[:, [1, 3]] += dx
            b[:, [2, 4]] += dy
            area0 = (b[:, 3] - b[:, 1]) * (b[:, 4] - b[:, 2])
            b[:, [1, 3]] = b[:, [1, 3]].clip(x0, x1)
            b[:, [2, 4]] = b[:, [2, 4]].clip(y0, y1)
            area1 = (b[:, 3] - b[:, 1]) * (b[:, 4] - b[:, 2])
            out.append((b, area1 / np.maximum(area0, 1e-6)))
        (boxes, kb), (ign, ki) = out
        # Boxes cut to < 50 % by the new border become ignore regions.
        cut = (kb < 0.5) & (kb > 0)
        ign = np.concatenate([ign[ki > 0], boxes[cut]], 0)
        boxes = boxes[kb >= 0.5]
    else:
        canvas[oy : oy + h] = img
        boxes[:, [2, 4]] += oy
        ign[:, [2, 4]] += oy
    small = ((boxes[:, 3] - boxes[:, 1]) < 2) | ((boxes[:, 4] - boxes[:, 2]) < 2)
    if small.any():
        ign = np.concatenate([ign, boxes[small]], 0)
        boxes = boxes[~small]
    return canvas, boxes, ign


def make_batch(data, idx, rng, canvas_h, train=True):
    imgs, gts, igns = [], [], []
    for i in idx:
        img, lab, ign = data["images"][i], data["labels"][i], data["ignore"][i]
        if train:
            c, b, g = augment(img, lab, ign, rng, canvas_h)
        else:
            c = np.full((canvas_h, common.IMGSZ, 3), common.PAD_VALUE, dtype=np.uint8)
            oy = (canvas_h - img.shape[0]) // 2
            c[oy : oy + img.shape[0]] = img
            b, g = lab.copy(), ign.copy()
            b[:, [2, 4]] += oy
            g[:, [2, 4]] += oy
        imgs.append(c)
        gts.append(b)
        igns.append(g)
    x = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).float().div_(255.0)
    return x, gts, igns


def pad_targets(gts, device="cpu"):
    m = max([len(g) for g in gts] + [1])
    t = torch.zeros(len(gts), m, 5)
    mask = torch.zeros(len(gts), m, dtype=torch.bool)
    for i, g in enumerate(gts):
        if len(g):
            t[i, : len(g)] = torch.from_numpy(g.astype(np.float32))
            mask[i, : len(g)] = True
    return t, mask


# ---------------------------------------------------------------- loss


def bbox_iou_ciou(b1, b2, eps=1e-7):
    """CIoU of xyxy boxes (broadcast), returns (iou, ciou)."""
    (x1, y1, x2, y2), (X1, Y1, X2, Y2) = b1.unbind(-1), b2.unbind(-1)
    w1, h1 = (x2 - x1).clamp(min=eps), (y2 - y1).clamp(min=eps)
    w2, h2 = (X2 - X1).clamp(min=eps), (Y2 - Y1).clamp(min=eps)
    inter = (torch.min(x2, X2) - torch.max(x1, X1)).clamp(0) * (torch.min(y2, Y2) - torch.max(y1, Y1)).clamp(0)
    union = w1 * h1 + w2 * h2 - inter + eps
    iou = inter / union
    cw = torch.max(x2, X2) - torch.min(x1, X1)
    ch = torch.max(y2, Y2) - torch.min(y1, Y1)
    c2 = cw**2 + ch**2 + eps
    rho2 = ((X1 + X2 - x1 - x2) ** 2 + (Y1 + Y2 - y1 - y2) ** 2) / 4
    v = (4 / math.pi**2) * (torch.atan(w2 / h2) - torch.atan(w1 / h1)) ** 2
    with torch.no_grad():
        alpha = v / (v - iou + (1 + eps))
    return iou, iou - (rho2 / c2 + v * alpha)


def pairwise_iou(a, b, eps=1e-7):
    """a [B, M, 4], b [B, N, 4] xyxy -> [B, M, N]."""
    lt = torch.max(a[:, :, None, :2], b[:, None, :, :2])
    rb = torch.min(a[:, :, None, 2:], b[:, None, :, 2:])
    inter = (rb - lt).clamp(min=0).prod(-1)
    aa = (a[..., 2:] - a[..., :2]).clamp(min=0).prod(-1)
    ab = (b[..., 2:] - b[..., :2]).clamp(min=0).prod(-1)
    return inter / (aa[:, :, None] + ab[:, None, :] - inter + eps)


class DetLoss:
    def __init__(self, topk=10, alpha=0.5, beta=6.0, w_box=7.5, w_cls=0.5, w_dfl=1.5):
        self.topk, self.alpha, self.beta = topk, alpha, beta
        self.w_box, self.w_cls, self.w_dfl = w_box, w_cls, w_dfl

    @torch.no_grad()
    def assign(self, scores, pboxes, anchors, strides, gt, gmask):
        """scores [B, N, C] (sigmoid), pboxes [B, N, 4] xyxy, anchors [N, 2],
        strides [N, 1], gt [B, M, 5], gmask [B, M] -> target boxes [B, N, 4],
        target scores [B, N, C], foreground mask [B, N]."""
        B, N, C = scores.shape
        M = gt.shape[1]
        gcls = gt[..., 0].long().clamp(0, C - 1)
        gbox = gt[..., 1:5]
        # Candidates: anchor centre inside the box grown to >= 1 stride per side length.
        ax, ay = anchors[:, 0], anchors[:, 1]
        s = strides[:, 0]
        cx = (gbox[..., 0] + gbox[..., 2]) / 2
        cy = (gbox[..., 1] + gbox[..., 3]) / 2
        hw = torch.max((gbox[..., 2] - gbox[..., 0])[..., None] / 2, s / 2)  # [B, M, N]
        hh = torch.max((gbox[..., 3] - gbox[..., 1])[..., None] / 2, s / 2)
        cand = ((ax - cx[..., None]).abs() < hw) & ((ay - cy[..., None]).abs() < hh)
        cand &= gmask[..., None]
        iou = pairwise_iou(gbox, pboxes).clamp(0)  # [B, M, N]
        sc = torch.gather(scores.transpose(1, 2), 1, gcls[..., None].expand(B, M, N))  # [B, M, N]
        align = sc.pow(self.alpha) * iou.pow(self.beta) * cand
        # Top-k per gt (ties on zeros broken by the candidate mask).
        k = min(self.topk, N)
        top = torch.topk(align + cand * 1e-9, k, dim=-1).indices
        pos = torch.zeros_like(cand)
        pos.scatter_(-1, top, True)
        pos &= cand
        # An anchor taken by several gts keeps the one with the highest IoU.
        multi = pos.sum(1) > 1  # [B, N]
        if multi.any():
            best = (iou * pos).argmax(1)  # [B, N]
            onehot = F.one_hot(best, M).permute(0, 2, 1).bool()
            pos = torch.where(multi[:, None, :], onehot & pos, pos)
        fg = pos.any(1)  # [B, N]
        gi = pos.float().argmax(1)  # [B, N] which gt
        tbox = torch.gather(gbox, 1, gi[..., None].expand(B, N, 4))
        tcls = torch.gather(gcls, 1, gi)
        # Soft targets: align normalised per gt to the gt's best IoU.
        align = align * pos
        amax = align.amax(-1, keepdim=True)
        imax = (iou * pos).amax(-1, keepdim=True)
        norm = (align * imax / (amax + 1e-9)).amax(1)  # [B, N]
        tsc = F.one_hot(tcls, C).float() * (norm * fg)[..., None]
        return tbox, tsc, fg

    def __call__(self, outs, gts, igns):
        box_logits, cls_logits = flatten_outputs(outs)  # [B, N, 4, R], [B, N, C]
        B, N, C = cls_logits.shape
        shapes = [o[0].shape[2:] for o in outs]
        anchors, strides = make_anchors(shapes, dtype=cls_logits.dtype)
        dist = (box_logits.softmax(-1) * torch.arange(REG_MAX, dtype=box_logits.dtype)).sum(-1)  # [B, N, 4]
        pboxes = torch.cat([anchors - dist[..., :2] * strides, anchors + dist[..., 2:] * strides], -1)
        gt, gmask = pad_targets(gts)
        scores = cls_logits.detach().sigmoid()
        tbox, tsc, fg = self.assign(scores, pboxes.detach(), anchors, strides, gt, gmask)
        # Ignore regions: no class loss at non-positive anchors inside them.
        weight = torch.ones(B, N, 1)
        ig, imask = pad_targets(igns)
        if imask.any():
            ax, ay = anchors[:, 0], anchors[:, 1]
            inside = (
                (ax >= ig[..., 1:2]) & (ax <= ig[..., 3:4]) & (ay >= ig[..., 2:3]) & (ay <= ig[..., 4:5]) & imask[..., None]
            ).any(1)
            weight[(inside & ~fg)] = 0.0
        tss = max(tsc.sum().item(), 1.0)
        l_cls = (F.binary_cross_entropy_with_logits(cls_logits, tsc, reduction="none") * weight).sum() / tss
        if fg.any():
            w = tsc.sum(-1)[fg]  # [P]
            iou, ciou = bbox_iou_ciou(pboxes[fg], tbox[fg])
            l_box = ((1.0 - ciou) * w).sum() / tss
            # DFL: target distances in strides.
            a, s = anchors[None].expand(B, N, 2)[fg], strides[None].expand(B, N, 1)[fg]
            tb = tbox[fg]
            td = torch.cat([(a - tb[:, :2]) / s, (tb[:, 2:] - a) / s], -1).clamp(0, REG_MAX - 1 - 0.01)
            tl = td.long()
            wr = td - tl
            wl = 1 - wr
            logits = box_logits[fg]  # [P, 4, R]
            l_dfl = (
                F.cross_entropy(logits.reshape(-1, REG_MAX), tl.reshape(-1), reduction="none").view(tl.shape) * wl
                + F.cross_entropy(logits.reshape(-1, REG_MAX), (tl + 1).reshape(-1), reduction="none").view(tl.shape)
                * wr
            ).mean(-1)
            l_dfl = (l_dfl * w).sum() / tss
        else:
            l_box = box_logits.sum() * 0.0
            l_dfl = box_logits.sum() * 0.0
        loss = self.w_box * l_box + self.w_cls * l_cls + self.w_dfl * l_dfl
        return loss * B, torch.stack([l_box, l_cls, l_dfl]).detach()


# ---------------------------------------------------------------- EMA, eval


class EMA:
    def __init__(self, model, decay=0.9995, tau=400):
        import copy

        self.ema = copy.deepcopy(model).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, 0

    @torch.no_grad()
    def update(self, model):
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = model.state_dict()
        for k, v in self.ema.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1 - d)
            else:
                v.copy_(msd[k])


@torch.no_grad()
def quick_eval(model, val, batch=50):
    """mAP on the validation set with the PyTorch model on the full 320x320 letterbox."""
    exp = ExportDetector(model).eval()
    outs = []
    for i in range(0, len(val["images"]), batch):
        idx = range(i, min(i + batch, len(val["images"])))
        x, _, _ = make_batch(val, idx, None, common.IMGSZ, train=False)
        outs.extend(exp(x.contiguous(memory_format=torch.channels_last)).numpy())
    metrics, cm = common.evaluate_outputs(outs, val)
    return metrics


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", required=True)
    ap.add_argument("--val", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--full-epochs", type=int, default=3, help="last epochs on the full 320x320 canvas")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--wd", type=float, default=5e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--limit", type=int, default=0, help="use only the first N training images (smoke tests)")
    ap.add_argument("--eval-every", type=int, default=5)
    ap.add_argument("--time-limit-min", type=float, default=0, help="stop the crop epochs early (0: none)")
    ap.add_argument("--init", default="", help="start from this checkpoint's weights (a previous run's last.pt)")
    ap.add_argument("--warmup-steps", type=int, default=300, help="linear learning-rate warm-up, at most 2 epochs")
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    os.makedirs(args.out, exist_ok=True)
    log = open(os.path.join(args.out, "train_log.jsonl"), "a")
    t0 = time.time()
    train = common.load_dataset(args.train)
    if args.limit:
        train = {k: v[: args.limit] for k, v in train.items()}
    print(f"data: {len(train['images'])} train images ({time.time() - t0:.0f} s)", flush=True)
    val = None  # loaded at the first evaluation (it may still be rendering when training starts)

    model = Detector().to(memory_format=torch.channels_last)  # ~1.7x faster on CPU
    if args.init:
        # Fine-tuning: the previous run's EMA weights are the starting point of
        # both the model and its EMA.
        model.load_state_dict(torch.load(args.init, map_location="cpu")["model"])
        print(f"init: {args.init}", flush=True)
    print(f"model: {count_params(model) / 1e6:.3f} M params, {count_flops(model) / 1e9:.3f} GFLOPs", flush=True)
    decay, no_decay = [], []
    for n, p in model.named_parameters():
        (decay if p.ndim == 4 and "bn" not in n else no_decay).append(p)
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": args.wd}, {"params": no_decay, "weight_decay": 0.0}],
        lr=args.lr,
        betas=(0.9, 0.999),
    )
    ema = EMA(model)
    loss_fn = DetLoss()
    n = len(train["images"])
    steps_per_epoch = n // args.batch
    total = steps_per_epoch * args.epochs
    warm = min(steps_per_epoch * 2, args.warmup_steps)
    step = 0
    best = None
    t_train = time.time()
    epochs_run = []
    crop_total = steps_per_epoch * max(args.epochs - args.full_epochs, 1)
    full_total = steps_per_epoch * args.full_epochs
    full_step = 0

    def over_time():
        return args.time_limit_min and (time.time() - t_train) / 60 > args.time_limit_min

    def lr_at(step, full):
        """Warm-up, then cosine from the peak to 10 % over the crop epochs (their
        progress is the larger of the step and the wall-clock fraction when
        --time-limit-min is set, so a cut-short run still anneals), then linear
        from 10 % to 2 % over the full-canvas epochs."""
        if step < warm:
            return args.lr * (step + 1) / warm
        if full:
            return args.lr * (0.10 - 0.08 * min(full_step / max(full_total, 1), 1.0))
        p = (step - warm) / max(crop_total - warm, 1)
        if args.time_limit_min:
            p = max(p, (time.time() - t_train) / (60 * args.time_limit_min))
        p = min(p, 1.0)
        return args.lr * (0.10 + 0.90 * 0.5 * (1 + math.cos(math.pi * p)))

    for epoch in range(args.epochs):
        canvas_h = common.IMGSZ if epoch >= args.epochs - args.full_epochs else 192
        if canvas_h != common.IMGSZ and over_time():
            continue  # skip to the full-canvas epochs
        model.train()
        perm = rng.permutation(n)
        te = time.time()
        acc = torch.zeros(3)
        done_it = 0
        for it in range(steps_per_epoch):
            idx = perm[it * args.batch : (it + 1) * args.batch]
            x, gts, igns = make_batch(train, idx, rng, canvas_h)
            x = x.contiguous(memory_format=torch.channels_last)
            if canvas_h != common.IMGSZ and over_time():
                break  # the crop phase ran out of time mid-epoch
            lr = lr_at(step, canvas_h == common.IMGSZ)
            for g in opt.param_groups:
                g["lr"] = lr
            outs = model(x)
            loss, parts = loss_fn(outs, gts, igns)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            ema.update(model)
            acc += parts
            step += 1
            if canvas_h == common.IMGSZ:
                full_step += 1
            done_it = it + 1
            if it % 20 == 0:
                print(
                    f"  ep {epoch} it {it}/{steps_per_epoch} loss {loss.item() / args.batch:.3f} "
                    f"box {parts[0]:.3f} cls {parts[1]:.3f} dfl {parts[2]:.3f} lr {lr:.5f} "
                    f"{(time.time() - te) / (it + 1):.2f} s/it",
                    flush=True,
                )
        rec = {
            "epoch": epoch,
            "canvas_h": canvas_h,
            "steps": done_it,
            "loss_box_cls_dfl": (acc / max(done_it, 1)).tolist(),
            "epoch_s": time.time() - te,
            "elapsed_min": (time.time() - t0) / 60,
        }
        if (epoch + 1) % args.eval_every == 0 or epoch == args.epochs - 1:
            if val is None:
                val = common.load_dataset(args.val)
            m = quick_eval(ema.ema, val)
            rec["val_mAP50"] = m["mAP50"]
            rec["val_mAP50_95"] = m["mAP50_95"]
            rec["val_AP50"] = {k: v["AP50"] for k, v in m["per_class"].items()}
        epochs_run.append({"epoch": epoch, "canvas_h": canvas_h, "steps": done_it})
        print(json.dumps(rec), flush=True)
        log.write(json.dumps(rec) + "\n")
        log.flush()
        torch.save({"model": ema.ema.state_dict(), "epoch": epoch, "args": vars(args)}, os.path.join(args.out, "last.pt"))
    info = {
        "train_images": n,
        "val_images": len(val["images"]) if val is not None else None,
        "epochs": args.epochs,
        "epochs_run": epochs_run,
        "steps": step,
        "train_minutes": (time.time() - t_train) / 60,
        "total_minutes": (time.time() - t0) / 60,
        "args": vars(args),
    }
    json.dump(info, open(os.path.join(args.out, "train_info.json"), "w"), indent=1)
    print(json.dumps(info), flush=True)


if __name__ == "__main__":
    main()
