#!/usr/bin/env python3
"""Reference values from OpenCV for rovmap's colour segmentation
(crates/core/src/segmentation.rs).

Regenerate the fixtures from the repository root with

    python3 tools/opencv_segmentation_reference.py

(needs `pip install opencv-python-headless numpy scikit-image`; the photographs
are the sample images that scikit-image ships inside its package, loaded from
disk, never downloaded). It writes into `fixtures/segmentation/`:

  * `<image>.png`: the input frames as RGB PNG. Five photographs from
    `skimage.data` (astronaut, coffee, chelsea, rocket, hubble_deep_field, at
    their native size) and one synthetic 1920x1080 pool frame drawn here
    deterministically (`synthetic_pool.png`: a blue-green gradient, a rotated
    yellow rectangle, a smaller yellowish ellipse, yellow 1-3 px specks that
    mimic reflections, and sparse random-colour salt noise).
  * `<image>__<bounds>.png`: `cv2.inRange` masks (0/255, single channel) of
    `cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)` for each bound set of that image.
  * `synthetic_pool__lab__open<r>.png`: the lab mask after
    `cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2r+1, 2r+1)))`.
  * `hsv_samples.bin`: OpenCV's 8-bit BGR2HSV of 200,000 random colours
    (`np.random.RandomState(20240611)`) plus every colour on the 12 edges of
    the RGB cube. Layout: 8-byte magic `RVHSV001`, u32 little-endian record
    count, then per record 6 bytes `r g b h s v`.
  * `chelsea_hsv.png`: the HSV image of one photo, stored as a 3-channel PNG
    whose channels are H, S, V (not RGB).
  * `reference.json`: OpenCV/NumPy versions, the bounds used, and for each mask
    the `cv2.connectedComponentsWithStats(mask, connectivity=8)` figures of
    the largest component (area, centroid = exact pixel mean, inclusive bbox),
    the component count and the second-largest area, plus the largest contour
    of `cv2.findContours(mask, RETR_EXTERNAL, CHAIN_APPROX_NONE)` by
    `cv2.contourArea` and its `cv2.moments` centroid (m10/m00, m01/m00).

Bound sets. `lab` is the paper's H 20-50, S 98-255, V 115-255 for every image.
`photo` is one set per photograph chosen (by a small grid search, see
PHOTO_BOUNDS) so that the largest component is nontrivial, unique, and its
contour-moments centroid lies within 0.5 px of its pixel-mean centroid.
`broad` (H 5-30, S 60-255, V 60-255) is the same for every photo and is NOT
chosen that way: its largest regions have holes and ragged borders, and the
contour centroid is recorded to show how far it drifts from the pixel mean
(`contour.check_applies` is false there, so the Rust test only reports it).
`wrap` (H 165-15, S 80-255, V 60-255) exercises rovmap's hue wrap-around
extension; OpenCV has no such mode, so its mask is the OR of two inRange
calls (H 165-179 and H 0-15).

Why the contour centroid can differ from the pixel mean: a RETR_EXTERNAL
contour is the polygon through the centres of the outer boundary pixels. Its
Green's-theorem moments count the holes as filled and drop half a pixel
along the border, so for a solid blob the two centroids agree to a fraction
of a pixel, while a region with large holes can differ by many pixels.
"""

import json
import glob
import os
import sys

import cv2
import numpy as np
import skimage
from skimage import data as skdata

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "segmentation")

LAB = {"h": [20, 50], "s": [98, 255], "v": [115, 255]}
BROAD = {"h": [5, 30], "s": [60, 255], "v": [60, 255]}
WRAP = {"h": [165, 15], "s": [80, 255], "v": [60, 255]}
PHOTO_BOUNDS = {
    "astronaut": {"h": [110, 150], "s": [120, 255], "v": [40, 255]},
    "coffee": {"h": [0, 40], "s": [20, 255], "v": [160, 255]},
    "chelsea": {"h": [20, 40], "s": [40, 255], "v": [40, 255]},
    "rocket": {"h": [80, 120], "s": [40, 255], "v": [40, 255]},
    "hubble_deep_field": {"h": [0, 40], "s": [40, 255], "v": [40, 255]},
}
OPEN_RADII = [1, 2]
N_RANDOM = 200_000
SEED = 20240611


def synthetic_pool():
    """1920x1080 BGR frame: the ROV's yellow patch seen from above, plus clutter."""
    w, h = 1920, 1080
    rng = np.random.RandomState(SEED)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    # Blue-green water with a gentle gradient and smooth caustic ripples.
    ripple = 6.0 * np.sin(xx / 37.0) * np.sin(yy / 53.0)
    b = 170.0 + 30.0 * xx / w + ripple
    g = 130.0 + 25.0 * yy / h + ripple
    r = 40.0 + 10.0 * (xx + yy) / (w + h)
    img = np.dstack([b, g, r]).round().clip(0, 255).astype(np.uint8)
    # The ROV's yellow patch: a rotated rectangle, anti-aliased edges.
    box = cv2.boxPoints(((1130.5, 610.25), (150.0, 95.0), 23.0))
    cv2.fillPoly(img, [np.round(box * 16).astype(np.int32)], (40, 205, 235), cv2.LINE_AA, 4)
    # A smaller yellowish blob elsewhere (a float, a reflection).
    cv2.ellipse(img, (420, 300), (34, 21), 40.0, 0, 360, (70, 190, 205), -1, cv2.LINE_AA)
    # Yellow specks, 1-3 px, like sun glints.
    for _ in range(400):
        x, y = rng.randint(0, w - 3), rng.randint(0, h - 3)
        s = rng.randint(1, 4)
        img[y : y + s, x : x + s] = (30 + rng.randint(0, 40), 200 + rng.randint(0, 40), 220 + rng.randint(0, 35))
    # Sparse salt noise of random colours (0.2 % of pixels).
    n = w * h // 500
    ys, xs = rng.randint(0, h, n), rng.randint(0, w, n)
    img[ys, xs] = rng.randint(0, 256, (n, 3)).astype(np.uint8)
    # Mild noise on the patch itself so its pixels are not all one colour.
    patch = cv2.inRange(img, (35, 195, 225), (45, 215, 245)) > 0
    noise = rng.randint(-6, 7, (h, w, 3))
    img = np.where(patch[..., None], (img.astype(np.int32) + noise).clip(0, 255), img).astype(np.uint8)
    return img


def in_range(hsv, bounds):
    (h0, h1), (s0, s1), (v0, v1) = bounds["h"], bounds["s"], bounds["v"]
    if h0 <= h1:
        return cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))
    a = cv2.inRange(hsv, (h0, s0, v0), (179, s1, v1))
    b = cv2.inRange(hsv, (0, s0, v0), (h1, s1, v1))
    return cv2.bitwise_or(a, b)


def analyse(mask):
    k, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = {"mask_pixels": int(np.count_nonzero(mask)), "components": int(k - 1)}
    if k < 2:
        out.update(largest=None, second_largest_area=0, unique_largest=True, contour=None)
        return out
    areas = stats[1:, cv2.CC_STAT_AREA]
    i = 1 + int(np.argmax(areas))
    srt = np.sort(areas)
    x, y, bw, bh, area = (int(v) for v in stats[i])
    comp = (labels == i).astype(np.uint8) * 255
    ext, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    filled = np.zeros_like(comp)
    cv2.drawContours(filled, ext, -1, 255, -1)
    out["largest"] = {
        "area": area,
        "centroid": [float(cents[i][0]), float(cents[i][1])],
        "bbox": [x, y, x + bw - 1, y + bh - 1],
        "hole_pixels": int(np.count_nonzero(filled)) - area,
    }
    out["second_largest_area"] = int(srt[-2]) if len(srt) > 1 else 0
    out["unique_largest"] = bool(len(srt) < 2 or srt[-2] < srt[-1])

    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    areas_c = [cv2.contourArea(c) for c in contours]
    j = int(np.argmax(areas_c))
    m = cv2.moments(contours[j])
    cx, cy, bx, by, bw2, bh2 = None, None, *cv2.boundingRect(contours[j])
    if m["m00"] != 0:
        cx, cy = m["m10"] / m["m00"], m["m01"] / m["m00"]
    same = [bx, by, bx + bw2 - 1, by + bh2 - 1] == out["largest"]["bbox"]
    dist = None if cx is None else float(np.hypot(cx - cents[i][0], cy - cents[i][1]))
    out["contour"] = {
        "count": len(contours),
        "largest_area": float(areas_c[j]),
        "moments_centroid": None if cx is None else [cx, cy],
        "same_region_as_largest_component": bool(same),
        "distance_to_pixel_mean_px": dist,
    }
    return out


def main():
    os.makedirs(OUT, exist_ok=True)
    images = {}
    for name in PHOTO_BOUNDS:
        images[name] = cv2.cvtColor(getattr(skdata, name)(), cv2.COLOR_RGB2BGR)
    images["synthetic_pool"] = synthetic_pool()
    # Simulator frames: overhead views decoded from fixtures/demo.mcap (rendered
    # by rovmap-sim from fixtures/scenarios/demo.toml), committed as PNG inputs.
    for path in sorted(glob.glob(os.path.join(OUT, "sim_*.png"))):
        name = os.path.basename(path)[:-4]
        if "__" not in name:
            images[name] = cv2.imread(path, cv2.IMREAD_COLOR)

    cases = []
    for name, bgr in images.items():
        cv2.imwrite(os.path.join(OUT, name + ".png"), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        if name == "chelsea":
            # Channels H, S, V written as if they were R, G, B.
            cv2.imwrite(os.path.join(OUT, "chelsea_hsv.png"), hsv[..., ::-1].copy(), [cv2.IMWRITE_PNG_COMPRESSION, 9])
        sets = [("lab", LAB)]
        if name in PHOTO_BOUNDS:
            sets += [("photo", PHOTO_BOUNDS[name]), ("broad", BROAD), ("wrap", WRAP)]
        for bname, bounds in sets:
            mask = in_range(hsv, bounds)
            variants = [(0, mask)]
            if name == "synthetic_pool" and bname == "lab":
                for r in OPEN_RADII:
                    kernel = np.ones((2 * r + 1, 2 * r + 1), np.uint8)
                    variants.append((r, cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel)))
            for radius, m in variants:
                fname = f"{name}__{bname}" + (f"__open{radius}" if radius else "") + ".png"
                cv2.imwrite(os.path.join(OUT, fname), m, [cv2.IMWRITE_PNG_COMPRESSION, 9])
                a = analyse(m)
                c = a["contour"]
                # The 0.5 px contour check is meaningful only where the largest
                # contour outlines the largest component and the bounds were
                # chosen for it (lab on the synthetic frame, photo sets).
                a["contour_check_applies"] = bool(
                    c is not None
                    and c["moments_centroid"] is not None
                    and c["same_region_as_largest_component"]
                    and a["unique_largest"]
                    and (bname == "photo" or name == "synthetic_pool" or name.startswith("sim_"))
                )
                cases.append(
                    {
                        "image": name + ".png",
                        "width": int(bgr.shape[1]),
                        "height": int(bgr.shape[0]),
                        "bounds_name": bname,
                        "bounds": bounds,
                        "opening_radius_px": radius,
                        "opening_kernel": None if radius == 0 else f"np.ones(({2*radius+1},{2*radius+1})) MORPH_OPEN",
                        "mask": fname,
                        **a,
                    }
                )

    # HSV of sample colours: random ones plus the 12 edges of the RGB cube.
    rng = np.random.RandomState(SEED)
    rand = rng.randint(0, 256, (N_RANDOM, 3)).astype(np.uint8)
    t = np.arange(256, dtype=np.uint8)
    z, f = np.zeros(256, np.uint8), np.full(256, 255, np.uint8)
    edges = []
    for fixed in [(z, z), (z, f), (f, z), (f, f)]:
        a, b = fixed
        edges += [np.stack([t, a, b], 1), np.stack([a, t, b], 1), np.stack([a, b, t], 1)]
    rgb = np.concatenate([rand] + edges, 0)
    hsv = cv2.cvtColor(rgb[None, :, ::-1].copy(), cv2.COLOR_BGR2HSV)[0]
    with open(os.path.join(OUT, "hsv_samples.bin"), "wb") as fh:
        fh.write(b"RVHSV001")
        fh.write(np.uint32(len(rgb)).astype("<u4").tobytes())
        fh.write(np.concatenate([rgb, hsv], 1).astype(np.uint8).tobytes())

    ref = {
        "generator": "tools/opencv_segmentation_reference.py",
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "skimage_version": skimage.__version__,
        "python_version": sys.version.split()[0],
        "calls": {
            "hsv": "cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)",
            "mask": "cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1)); wrap (h0 > h1): OR of [h0,179] and [0,h1]",
            "components": "cv2.connectedComponentsWithStats(mask, connectivity=8), largest by CC_STAT_AREA",
            "contour": "cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE), largest by cv2.contourArea, cv2.moments",
            "opening": "cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2r+1, 2r+1), np.uint8))",
        },
        "hsv_samples": {"file": "hsv_samples.bin", "records": int(len(rgb)), "random": N_RANDOM, "seed": SEED},
        "hsv_image": {"file": "chelsea_hsv.png", "of": "chelsea.png", "channels": "H,S,V"},
        "cases": cases,
    }
    with open(os.path.join(OUT, "reference.json"), "w") as fh:
        json.dump(ref, fh, indent=1)
        fh.write("\n")
    for c in cases:
        lg = c["largest"]
        d = c["contour"]["distance_to_pixel_mean_px"] if c["contour"] else None
        print(
            f"{c['mask']:45s} comps {c['components']:5d} largest {lg['area'] if lg else 0:7d}"
            f" holes {lg['hole_pixels'] if lg else 0:6d} contour d {d if d is not None else float('nan'):8.3f}"
            f" check {c['contour_check_applies']}"
        )


if __name__ == "__main__":
    main()
