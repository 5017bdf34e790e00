#!/usr/bin/env python3
"""Reference values from OpenCV for rovmap's other distortion models
(crates/core/src/camera/distortion.rs): ROS `rational_polynomial` and
`equidistant` (OpenCV `fisheye`).

Regenerate from the repository root with

    python3 tools/opencv_camera_models_reference.py

(needs `pip install opencv-python-headless numpy`). It writes
`fixtures/opencv/camera_models.json`, loaded by the tests in
`crates/core/src/camera/mod.rs`.

For each camera, on a pixel grid with a 60 px step covering the whole
1920x1080 image (last row and column included):

  rational_polynomial (D = k1 k2 p1 p2 k3 k4 k5 k6):
    default   = cv2.undistortPoints(pts, K, D)             (5 fixed-point steps)
    converged = the same to convergence (criteria COUNT|EPS, 100, 1e-15)
    projected = cv2.projectPoints(points, 0, 0, K, D)
  equidistant (D = k1 k2 k3 k4):
    default   = cv2.fisheye.undistortPoints(pts, K, D)     (Newton, 10 steps or 1e-8)
    converged = cv2.fisheye.undistortPoints(..., criteria=(COUNT|EPS, 100, 1e-15))
    projected = cv2.fisheye.projectPoints(points, 0, 0, K, D)

Points are float64; values are written with Python's shortest round-trip repr.
"""

import json
import os
import sys

import cv2
import numpy as np

# The plumb_bob reference's grid and record layout (same directory).
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from opencv_camera_reference import camera_record, pixel_grid  # noqa: E402

CONVERGED = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)

# name -> (model, fx, fy, cx, cy, D)
CAMERAS = {
    # A wide-angle lens calibrated with CALIB_RATIONAL_MODEL.
    "wide_rational": (
        "rational_polynomial",
        1010.5,
        1008.25,
        961.25,
        541.75,
        (0.21, -0.052, 0.0012, -0.0007, 0.011, 0.26, -0.041, 0.0095),
    ),
    # A GoPro-style fisheye overhead camera calibrated with cv2.fisheye.
    "gopro_fisheye": (
        "equidistant",
        880.0,
        878.5,
        958.0,
        539.0,
        (0.041, -0.0105, 0.0031, -0.00052),
    ),
}


def camera_points():
    """Camera-frame points (x right, y down, z forward) over a wide field of view."""
    pts = []
    for z in (0.5, 2.0, 7.5):
        for a in (-1.4, -0.95, -0.5, 0.0, 0.4, 0.9, 1.3):
            for b in (-0.8, -0.55, 0.0, 0.5, 0.75):
                pts.append((a * z, b * z, z))
    pts.append((0.0, 0.0, 1.0))
    pts.append((1.0e-3, -2.0e-3, 1.0e3))
    return pts


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out_path = os.path.join(root, "fixtures", "opencv", "camera_models.json")
    pixels = pixel_grid()
    pts = np.array(pixels, dtype=np.float64).reshape(-1, 1, 2)
    obj = np.array(camera_points(), dtype=np.float64).reshape(-1, 1, 3)
    cameras = []
    for name, (model, fx, fy, cx, cy, dist) in CAMERAS.items():
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
        D = np.array(dist, dtype=np.float64)
        if model == "equidistant":
            default = cv2.fisheye.undistortPoints(pts, K, D)
            converged = cv2.fisheye.undistortPoints(pts, K, D, criteria=CONVERGED)
            projected, _ = cv2.fisheye.projectPoints(obj, np.zeros(3), np.zeros(3), K, D)
        else:
            default = cv2.undistortPoints(pts, K, D)
            converged = cv2.undistortPoints(pts, K, D, None, None, None, CONVERGED)
            projected, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, D)
        cameras.append(camera_record(name, K, D, default, converged, camera_points(), projected, model))
    doc = {
        "generator": "tools/opencv_camera_models_reference.py",
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "python_version": sys.version.split()[0],
        "notes": "undistort_* are normalized coordinates (no R, no P); (-1e6, -1e6) is OpenCV "
        "fisheye's mark for a point it could not undistort; projected are pixels.",
        "pixels": [[u, v] for u, v in pixels],
        "cameras": cameras,
    }
    with open(out_path, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {out_path} ({os.path.getsize(out_path)} bytes), OpenCV {cv2.__version__}")


if __name__ == "__main__":
    main()
