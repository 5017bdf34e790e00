#!/usr/bin/env python3
"""Reference letterbox outputs for rovmap's `detect::letterbox`
(crates/core/src/detect/letterbox.rs), computed exactly as ultralytics'
`ultralytics.data.augment.LetterBox(auto=False, scaleup=True, center=True)`
prepares model input.

Regenerate the fixtures from the repository root with

    python3 tools/letterbox_reference.py

(needs `pip install opencv-python-headless numpy`; ultralytics itself is not
needed: its `LetterBox.__call__` is reproduced below line for line). It writes
into `fixtures/detector/letterbox/`:

  * `<name>.png`: the source images, RGB PNG, drawn here deterministically
    (`np.random.RandomState(20261214)` noise over smooth gradients, a few
    flat rectangles with sharp edges so the bilinear taps matter).
  * `<name>__<W>x<H>.png`: the letterboxed image at target (W, H), RGB PNG.
  * `reference.json`: versions, and per case the source and target sizes,
    ultralytics' ratio `r`, the resized size and the four pads.

OpenCV's resize does not depend on the channel order, so the RGB arrays are
resized as they are; they are converted to BGR only for `cv2.imwrite`, so
the PNG files hold true RGB.
"""

import json
import os

import cv2
import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "detector", "letterbox")
SEED = 20261214

# (name, width, height): odd sizes, landscape and portrait, one exact 2x.
SOURCES = [("odd_37x23", 37, 23), ("odd_50x81", 50, 81), ("even_128x96", 128, 96)]
# Targets (width, height): square down/up-scaling and a non-square target.
TARGETS = [(64, 64), (96, 64), (32, 48)]


def draw(width, height, rng):
    """A deterministic RGB image: gradients + noise + flat rectangles."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    img = np.stack(
        [
            255.0 * x / max(width - 1, 1),
            255.0 * y / max(height - 1, 1),
            127.5 + 127.5 * np.sin(0.37 * x + 0.21 * y),
        ],
        axis=-1,
    )
    img += rng.normal(0.0, 25.0, img.shape)
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    for _ in range(3):
        x0, y0 = rng.randint(0, width - 4), rng.randint(0, height - 4)
        x1, y1 = rng.randint(x0 + 2, width + 1), rng.randint(y0 + 2, height + 1)
        img[y0:y1, x0:x1] = rng.randint(0, 256, 3).astype(np.uint8)
    return img


def ultralytics_letterbox(img, new_shape_hw):
    """ultralytics LetterBox(auto=False, scaleup=True, center=True, stride=32)
    on an HWC uint8 image; returns the image and the placement."""
    shape = img.shape[:2]  # current shape [height, width]
    r = min(new_shape_hw[0] / shape[0], new_shape_hw[1] / shape[1])
    ratio = r, r
    new_unpad = int(round(shape[1] * r)), int(round(shape[0] * r))
    dw, dh = new_shape_hw[1] - new_unpad[0], new_shape_hw[0] - new_unpad[1]
    dw /= 2
    dh /= 2
    if shape[::-1] != new_unpad:
        img = cv2.resize(img, new_unpad, interpolation=cv2.INTER_LINEAR)
    top, bottom = int(round(dh - 0.1)), int(round(dh + 0.1))
    left, right = int(round(dw - 0.1)), int(round(dw + 0.1))
    img = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(114, 114, 114))
    return img, {
        "ratio": ratio[0],
        "resized_width": new_unpad[0],
        "resized_height": new_unpad[1],
        "pad_left": left,
        "pad_right": right,
        "pad_top": top,
        "pad_bottom": bottom,
    }


def write_rgb_png(path, rgb):
    if not cv2.imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise SystemExit("cv2.imwrite failed: " + path)


def main():
    os.makedirs(OUT, exist_ok=True)
    rng = np.random.RandomState(SEED)
    cases = []
    for name, width, height in SOURCES:
        src = draw(width, height, rng)
        write_rgb_png(os.path.join(OUT, name + ".png"), src)
        for tw, th in TARGETS:
            boxed, placement = ultralytics_letterbox(src, (th, tw))
            assert boxed.shape == (th, tw, 3), boxed.shape
            out_name = "%s__%dx%d.png" % (name, tw, th)
            write_rgb_png(os.path.join(OUT, out_name), boxed)
            cases.append(
                dict(
                    source=name + ".png",
                    output=out_name,
                    source_width=width,
                    source_height=height,
                    target_width=tw,
                    target_height=th,
                    **placement,
                )
            )
    reference = {
        "generator": "tools/letterbox_reference.py",
        "opencv": cv2.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "pad_value": 114,
        "interpolation": "cv2.INTER_LINEAR",
        "cases": cases,
    }
    with open(os.path.join(OUT, "reference.json"), "w") as f:
        json.dump(reference, f, indent=1)
        f.write("\n")
    print("wrote %d cases to %s" % (len(cases), os.path.normpath(OUT)))


if __name__ == "__main__":
    main()
