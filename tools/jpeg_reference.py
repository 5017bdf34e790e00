#!/usr/bin/env python3
"""JPEG files of every kind a camera driver or a user's tool writes, and what
libjpeg-turbo (OpenCV's `cv2.imdecode`, as cv_bridge and PIL decode) makes of
them, for rovmap's decoder parity test (tests/jpeg_parity.rs).

Regenerate from the repository root with

    target/release/rovmap cat fixtures/demo.mcap --topic /overhead/image_raw/compressed --limit 120 > /tmp/overhead.jsonl
    target/release/rovmap cat fixtures/demo.mcap --topic /rov/camera/image_raw/compressed --limit 80 > /tmp/rov.jsonl
    python3 tools/jpeg_reference.py /tmp/overhead.jsonl /tmp/rov.jsonl

(needs `pip install opencv-python-headless numpy pillow`). It takes the last
frame of each file (the overhead camera with the ROV's yellow patch in view,
the ROV camera looking at litter), crops a region whose size is not a multiple
of the MCU (edge blocks matter), encodes it with PIL (libjpeg-turbo) as
4:2:0, 4:2:2, 4:4:4, progressive, with restart markers and as grayscale, and
writes `fixtures/jpeg/NAME.jpg` with `NAME.opencv.png`, the RGB pixels
`cv2.imdecode` returns (converted BGR -> RGB; grayscale replicated to RGB).
It also writes `fixtures/jpeg/demo_frames.json`: the SHA-256 of OpenCV's
decode of every 10th frame of both cameras in the demo recording (full-size
frames from the simulator's encoder).
"""

import base64
import io
import json
import os
import sys

import cv2
import numpy as np
from PIL import Image


def last_frame(path):
    with open(path) as f:
        lines = [l for l in f if l.strip()]
    data = base64.b64decode(json.loads(lines[-1])["message"]["data"])
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def patch_crop(rgb, w, h):
    """A w x h crop centred on the largest yellow region (the lab's HSV bounds)."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, (20, 100, 100), (30, 255, 255))
    ys, xs = np.nonzero(mask)
    cx, cy = (int(xs.mean()), int(ys.mean())) if len(xs) else (rgb.shape[1] // 2, rgb.shape[0] // 2)
    x0 = min(max(cx - w // 2, 0), rgb.shape[1] - w)
    y0 = min(max(cy - h // 2, 0), rgb.shape[0] - h)
    return rgb[y0 : y0 + h, x0 : x0 + w]


def centre_crop(rgb, w, h):
    y0, x0 = (rgb.shape[0] - h) // 2, (rgb.shape[1] - w) // 2
    return rgb[y0 : y0 + h, x0 : x0 + w]


KINDS = {
    "420": dict(quality=85, subsampling=2),
    "422": dict(quality=85, subsampling=1),
    "444": dict(quality=85, subsampling=0),
    "progressive": dict(quality=85, subsampling=2, progressive=True),
    "restart": dict(quality=85, subsampling=2, restart_marker_blocks=7),
    "gray": dict(quality=85),
}


def main():
    overhead_path, rov_path = sys.argv[1], sys.argv[2]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = os.path.join(root, "fixtures", "jpeg")
    os.makedirs(out, exist_ok=True)
    sources = {
        "overhead": patch_crop(last_frame(overhead_path), 250, 190),
        "rov": centre_crop(last_frame(rov_path), 330, 250),
    }
    for source, rgb in sources.items():
        for kind, options in KINDS.items():
            image = Image.fromarray(rgb)
            if kind == "gray":
                image = image.convert("L")
            buf = io.BytesIO()
            image.save(buf, "JPEG", **options)
            data = buf.getvalue()
            name = f"{source}_{kind}"
            with open(os.path.join(out, name + ".jpg"), "wb") as f:
                f.write(data)
            decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
            if decoded.ndim == 2:
                decoded = cv2.cvtColor(decoded, cv2.COLOR_GRAY2RGB)
            else:
                decoded = cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
            # Written as BGR so that the PNG holds RGB.
            cv2.imwrite(os.path.join(out, name + ".opencv.png"), cv2.cvtColor(decoded, cv2.COLOR_RGB2BGR))
            pil = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
            print(f"{name}: {len(data)} bytes, {decoded.shape[1]}x{decoded.shape[0]}, "
                  f"PIL == OpenCV: {bool((pil == decoded).all())}")
    print(f"OpenCV {cv2.__version__}, Pillow {Image.__version__}")




def recording_digests(jsonl_paths, out_path, every=10):
    """SHA-256 of OpenCV's RGB decode of every `every`-th frame of `rovmap cat`
    outputs (the simulator's own encoder, not libjpeg's: full-size 4:2:0 frames)."""
    import hashlib

    digests = []
    for path in jsonl_paths:
        with open(path) as f:
            lines = [l for l in f if l.strip()]
        for i in range(0, len(lines), every):
            m = json.loads(lines[i])
            data = base64.b64decode(m["message"]["data"])
            rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
            digests.append({"topic": m["topic"], "log_time": m["log_time"], "width": rgb.shape[1],
                            "height": rgb.shape[0], "sha256": hashlib.sha256(rgb.tobytes()).hexdigest()})
    with open(out_path, "w") as f:
        json.dump({"generator": "tools/jpeg_reference.py", "opencv_version": cv2.__version__, "frames": digests}, f, indent=1)
        f.write("\n")
    print(f"wrote {out_path}: {len(digests)} frames")


if __name__ == "__main__":
    main()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    recording_digests(sys.argv[1:3], os.path.join(root, "fixtures", "jpeg", "demo_frames.json"))
