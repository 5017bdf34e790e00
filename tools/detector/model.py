"""rovmap's litter detector: a small anchor-free YOLO-style network.

Backbone: conv-BN-SiLU stages with CSP blocks (split, a chain of residual
bottlenecks, concatenate every intermediate, 1x1 fuse) and SPPF at stride 32.
Neck: a top-down + bottom-up path aggregation (FPN/PAN) over strides 8/16/32.
Head: per level, decoupled box and class branches; the box branch predicts
each side's distance (left, top, right, bottom) as a discrete distribution
over REG_MAX bins (softmax, expectation), the class branch one logit per class.

`Detector.forward(x)` returns the raw per-level maps (for the loss);
`ExportDetector` wraps it with the decoding (grid offsets, strides, softmax
expectation, sigmoid) so the exported ONNX graph outputs
[1, 4 + NC, N]: cx, cy, w, h in input pixels and per-class scores
(the YOLOv8 layout), N = sum over strides of (H/s)*(W/s).
"""

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

NAMES = ["plastic", "glass", "carton", "metal"]
NC = len(NAMES)
REG_MAX = 16
STRIDES = (8, 16, 32)


class ConvBN(nn.Module):
    """Conv2d (no bias) + BatchNorm + SiLU."""

    def __init__(self, c_in, c_out, k=1, s=1, groups=1, act=True):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, k, s, k // 2, groups=groups, bias=False)
        self.bn = nn.BatchNorm2d(c_out, eps=1e-3, momentum=0.03)
        self.act = nn.SiLU() if act else nn.Identity()

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    def __init__(self, c, shortcut=True):
        super().__init__()
        self.cv1 = ConvBN(c, c, 3)
        self.cv2 = ConvBN(c, c, 3)
        self.add = shortcut

    def forward(self, x):
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class CSP(nn.Module):
    """1x1 to 2h channels, split in two halves, n bottlenecks on the second,
    concatenate all (2 + n) h-channel tensors, 1x1 to c_out."""

    def __init__(self, c_in, c_out, n=1, shortcut=True):
        super().__init__()
        h = c_out // 2
        self.h = h
        self.cv1 = ConvBN(c_in, 2 * h, 1)
        self.blocks = nn.ModuleList(Bottleneck(h, shortcut) for _ in range(n))
        self.cv2 = ConvBN((2 + n) * h, c_out, 1)

    def forward(self, x):
        y = self.cv1(x)
        a, b = y[:, : self.h], y[:, self.h :]
        ys = [a, b]
        for m in self.blocks:
            b = m(b)
            ys.append(b)
        return self.cv2(torch.cat(ys, 1))


class SPPF(nn.Module):
    def __init__(self, c_in, c_out, k=5):
        super().__init__()
        h = c_in // 2
        self.cv1 = ConvBN(c_in, h, 1)
        self.cv2 = ConvBN(4 * h, c_out, 1)
        self.pool = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x):
        x = self.cv1(x)
        y1 = self.pool(x)
        y2 = self.pool(y1)
        y3 = self.pool(y2)
        return self.cv2(torch.cat([x, y1, y2, y3], 1))


class DWSep(nn.Sequential):
    """Depthwise 3x3 conv-BN-SiLU then pointwise 1x1 conv-BN-SiLU."""

    def __init__(self, c_in, c_out):
        super().__init__(ConvBN(c_in, c_in, 3, groups=c_in), ConvBN(c_in, c_out, 1))


class Head(nn.Module):
    """Decoupled head of one level: two depthwise-separable blocks per branch."""

    def __init__(self, c_in, c_box, c_cls, nc=NC):
        super().__init__()
        self.box = nn.Sequential(DWSep(c_in, c_box), DWSep(c_box, c_box), nn.Conv2d(c_box, 4 * REG_MAX, 1))
        self.cls = nn.Sequential(DWSep(c_in, c_cls), DWSep(c_cls, c_cls), nn.Conv2d(c_cls, nc, 1))

    def forward(self, x):
        return self.box(x), self.cls(x)


class Detector(nn.Module):
    def __init__(self, width=(16, 24, 48, 80, 128), depth=(1, 1, 1, 1), nc=NC):
        super().__init__()
        c1, c2, c3, c4, c5 = width
        self.nc = nc
        self.stem = ConvBN(3, c1, 3, 2)  # /2
        n2, n3, n4, n5 = depth
        self.stage2 = nn.Sequential(ConvBN(c1, c2, 3, 2), *([CSP(c2, c2, n2)] if n2 else []))  # /4
        self.stage3 = nn.Sequential(ConvBN(c2, c3, 3, 2), CSP(c3, c3, n3))  # /8
        self.stage4 = nn.Sequential(ConvBN(c3, c4, 3, 2), CSP(c4, c4, n4))  # /16
        self.stage5 = nn.Sequential(ConvBN(c4, c5, 3, 2), CSP(c5, c5, n5), SPPF(c5, c5))  # /32
        # Top-down.
        self.td4 = CSP(c5 + c4, c4, 1, shortcut=False)
        self.td3 = CSP(c4 + c3, c3, 1, shortcut=False)
        # Bottom-up.
        self.down3 = ConvBN(c3, c3, 3, 2)
        self.bu4 = CSP(c3 + c4, c4, 1, shortcut=False)
        self.down4 = ConvBN(c4, c4, 3, 2)
        self.bu5 = CSP(c4 + c5, c5, 1, shortcut=False)
        c_box = 32
        c_cls = 32
        self.heads = nn.ModuleList(Head(c, c_box, c_cls, nc) for c in (c3, c4, c5))
        self._init_bias()

    def _init_bias(self):
        # Class logits start at a low prior (~5 objects per 320x320 image over
        # the level's anchors and classes); box bins flat.
        for h, s in zip(self.heads, STRIDES):
            h.box[-1].bias.data.fill_(1.0)
            h.cls[-1].bias.data.fill_(math.log(5 / self.nc / (320 / s) ** 2))

    def features(self, x):
        x = self.stem(x)
        x = self.stage2(x)
        p3 = self.stage3(x)
        p4 = self.stage4(p3)
        p5 = self.stage5(p4)
        t4 = self.td4(torch.cat([F.interpolate(p5, scale_factor=2.0, mode="nearest"), p4], 1))
        t3 = self.td3(torch.cat([F.interpolate(t4, scale_factor=2.0, mode="nearest"), p3], 1))
        b4 = self.bu4(torch.cat([self.down3(t3), t4], 1))
        b5 = self.bu5(torch.cat([self.down4(b4), p5], 1))
        return [t3, b4, b5]

    def forward(self, x):
        """Per level (box_logits [B, 4*REG_MAX, H, W], cls_logits [B, NC, H, W])."""
        return [h(f) for h, f in zip(self.heads, self.features(x))]


def make_anchors(shapes, device=None, dtype=torch.float32):
    """Anchor centres (in input pixels) and their strides for level shapes [(H, W), ...]."""
    pts, strides = [], []
    for (h, w), s in zip(shapes, STRIDES):
        ys = (torch.arange(h, device=device, dtype=dtype) + 0.5) * s
        xs = (torch.arange(w, device=device, dtype=dtype) + 0.5) * s
        yy, xx = torch.meshgrid(ys, xs, indexing="ij")
        pts.append(torch.stack([xx.reshape(-1), yy.reshape(-1)], 1))
        strides.append(torch.full((h * w, 1), float(s), device=device, dtype=dtype))
    return torch.cat(pts), torch.cat(strides)


def flatten_outputs(outs):
    """[(box, cls), ...] -> box logits [B, N, 4, REG_MAX], cls logits [B, N, NC]."""
    boxes, clss = [], []
    for b, c in outs:
        B = b.shape[0]
        boxes.append(b.reshape(B, 4, REG_MAX, -1))
        clss.append(c.reshape(B, c.shape[1], -1))
    box = torch.cat(boxes, 3).permute(0, 3, 1, 2)
    cls = torch.cat(clss, 2).permute(0, 2, 1)
    return box, cls


def dist_expectation(box_logits):
    """[..., 4, REG_MAX] logits -> [..., 4] expected distances in strides."""
    bins = torch.arange(REG_MAX, dtype=box_logits.dtype, device=box_logits.device)
    return (box_logits.softmax(-1) * bins).sum(-1)


class ExportDetector(nn.Module):
    """The detector with the decoding, for ONNX: [1, 3, H, W] -> [1, 4 + NC, N]."""

    def __init__(self, det: Detector, imgsz=(320, 320)):
        super().__init__()
        self.det = det
        h, w = imgsz
        shapes = [(h // s, w // s) for s in STRIDES]
        pts, strides = make_anchors(shapes)
        # [1, 2, N] and [1, 1, N] constants.
        self.register_buffer("anchor_xy", pts.t().unsqueeze(0).contiguous())
        self.register_buffer("anchor_stride", strides.t().unsqueeze(0).contiguous())
        # Expectation over the bins as a 1x1 convolution (like ultralytics' DFL).
        self.dfl = nn.Conv2d(REG_MAX, 1, 1, bias=False)
        self.dfl.weight.data[:] = torch.arange(REG_MAX, dtype=torch.float32).view(1, REG_MAX, 1, 1)
        self.dfl.requires_grad_(False)

    def forward(self, x):
        outs = self.det(x)
        B = x.shape[0]
        box = torch.cat([b.reshape(B, 4 * REG_MAX, -1) for b, _ in outs], 2)  # [B, 64, N]
        cls = torch.cat([c.reshape(B, c.shape[1], -1) for _, c in outs], 2)  # [B, NC, N]
        n = box.shape[2]
        # [B, 4, 16, N] -> softmax over the bins -> [B, 16, 4, N] -> 1x1 conv -> [B, 1, 4, N]
        d = box.reshape(B, 4, REG_MAX, n).softmax(2).transpose(1, 2)
        d = self.dfl(d).reshape(B, 4, n)
        lt, rb = d[:, :2], d[:, 2:]
        x1y1 = self.anchor_xy - lt * self.anchor_stride
        x2y2 = self.anchor_xy + rb * self.anchor_stride
        cxcy = (x1y1 + x2y2) * 0.5
        wh = x2y2 - x1y1
        return torch.cat([cxcy, wh, cls.sigmoid()], 1)


def fuse_conv_bn(model: nn.Module) -> nn.Module:
    """Folds every ConvBN's BatchNorm into its convolution (in place, eval only)."""
    for m in model.modules():
        if isinstance(m, ConvBN) and isinstance(m.bn, nn.BatchNorm2d):
            conv, bn = m.conv, m.bn
            fused = nn.Conv2d(
                conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding,
                groups=conv.groups, bias=True,
            )
            std = (bn.running_var + bn.eps).sqrt()
            w = conv.weight * (bn.weight / std).view(-1, 1, 1, 1)
            b = bn.bias - bn.weight * bn.running_mean / std
            fused.weight.data.copy_(w.detach())
            fused.bias.data.copy_(b.detach())
            m.conv = fused
            m.bn = nn.Identity()
    return model


def count_params(model):
    return sum(p.numel() for p in model.parameters())


def count_flops(model, imgsz=(320, 320)):
    """Multiply-accumulates x 2 of the convolutions (the bulk), for one image."""
    total = [0]

    def hook(m, inp, out):
        k = m.kernel_size[0] * m.kernel_size[1] * (m.in_channels // m.groups)
        total[0] += 2 * k * out.numel()

    hs = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    was = model.training
    model.eval()
    with torch.no_grad():
        model(torch.zeros(1, 3, *imgsz))
    model.train(was)
    for h in hs:
        h.remove()
    return total[0]


if __name__ == "__main__":
    m = Detector()
    print(f"params {count_params(m) / 1e6:.3f} M, {count_flops(m) / 1e9:.3f} GFLOPs at 320x320")
