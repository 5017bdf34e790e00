#!/usr/bin/env python3
"""Reference values from OpenCV for rovmap's camera model (crates/core/src/camera.rs).

Regenerate the fixture from the repository root with

    python3 tools/opencv_camera_reference.py

(needs `pip install opencv-python-headless numpy`). It writes
`fixtures/opencv/undistort_points.json`, which the tests in
`crates/core/src/camera.rs` load with `include_str!`. The file records the
OpenCV and NumPy versions and the exact calls used.

For each of the two lab calibrations (1920x1080, plumb_bob distortion) it
evaluates, on a pixel grid with a 60 px step that covers the whole image
including its last row and column:

  (a) `cv2.undistortPoints(pts, K, D)` with OpenCV's default termination
      criteria, which run exactly 5 fixed-point iterations and never check
      convergence;
  (b) the same fixed-point iteration run to convergence: 100 iterations or a
      reprojection error below 1e-15 px. OpenCV 4.x spells this
      `cv2.undistortPointsIter(pts, K, D, None, None, criteria)`; OpenCV 5
      dropped undistortPointsIter and takes the criteria as the last argument
      of `cv2.undistortPoints(pts, K, D, None, None, None, criteria)`. The
      script uses whichever exists and records which;
  (c) `cv2.projectPoints` of 3-D points in the camera frame (rvec = tvec = 0),
      a check of the forward model.

All points are float64 so that OpenCV computes and returns doubles; values are
written with Python's shortest round-trip float repr.
"""

import json
import os
import sys

import cv2
import numpy as np

WIDTH, HEIGHT = 1920, 1080
STEP = 60

# name -> (fx, fy, cx, cy, D = (k1, k2, p1, p2, k3))
CALIBRATIONS = {
    "overhead_gopro": (
        927.091270,
        919.995427,
        957.570804,
        533.540912,
        (0.05, 0.07, -0.11, 0.05, 0.0),
    ),
    "rov_camera": (
        1075.166267,
        1070.497776,
        948.291239,
        547.863205,
        (0.041068, -0.005382, 0.002886, -0.006773, 0.0),
    ),
}

CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)


def pixel_grid():
    """Every STEP px plus the last column/row, so borders and corners are in."""
    us = list(range(0, WIDTH, STEP))
    if us[-1] != WIDTH - 1:
        us.append(WIDTH - 1)
    vs = list(range(0, HEIGHT, STEP))
    if vs[-1] != HEIGHT - 1:
        vs.append(HEIGHT - 1)
    return [(float(u), float(v)) for v in vs for u in us]


def camera_points():
    """3-D camera-frame points (x right, y down, z forward) spread over the
    field of view, at several depths."""
    pts = []
    for z in (0.5, 2.0, 7.5):
        for a in (-0.95, -0.5, 0.0, 0.4, 0.9):
            for b in (-0.55, 0.0, 0.5):
                pts.append((a * z, b * z, z))
    pts.append((0.0, 0.0, 1.0))
    pts.append((1.0e-3, -2.0e-3, 1.0e3))
    return pts


def converged_call():
    if hasattr(cv2, "undistortPointsIter"):
        call = (
            "cv2.undistortPointsIter(pts, K, D, None, None, "
            "(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15))"
        )

        def run(pts, K, D):
            return cv2.undistortPointsIter(pts, K, D, None, None, CRITERIA)

    else:
        call = (
            "cv2.undistortPoints(pts, K, D, None, None, None, "
            "(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15))"
            "  # OpenCV 5: undistortPointsIter no longer exists"
        )

        def run(pts, K, D):
            return cv2.undistortPoints(pts, K, D, None, None, None, CRITERIA)

    return call, run


def as_pairs(a):
    return [[float(x), float(y)] for x, y in np.asarray(a, dtype=np.float64).reshape(-1, 2)]


def camera_record(name, K, D, default, converged, points, projected, model=None):
    """One camera of a reference file (the models script adds its `model`)."""
    record = {"name": name}
    if model is not None:
        record["model"] = model
    record.update(
        {
            "width": WIDTH,
            "height": HEIGHT,
            "k": K.reshape(-1).tolist(),
            "d": D.tolist(),
            "undistort_default": as_pairs(default),
            "undistort_converged": as_pairs(converged),
            "project_points_camera": [list(p) for p in points],
            "projected": as_pairs(projected),
        }
    )
    return record


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out_path = os.path.join(root, "fixtures", "opencv", "undistort_points.json")

    pixels = pixel_grid()
    pts = np.array(pixels, dtype=np.float64).reshape(-1, 1, 2)
    obj = np.array(camera_points(), dtype=np.float64).reshape(-1, 1, 3)
    conv_call, conv_run = converged_call()

    cameras = []
    for name, (fx, fy, cx, cy, dist) in CALIBRATIONS.items():
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=np.float64)
        D = np.array(dist, dtype=np.float64)
        default = cv2.undistortPoints(pts, K, D)
        converged = conv_run(pts, K, D)
        projected, _jac = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, D)
        cameras.append(camera_record(name, K, D, default, converged, camera_points(), projected))

    doc = {
        "generator": "tools/opencv_camera_reference.py",
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "python_version": sys.version.split()[0],
        "calls": {
            "undistort_default": "cv2.undistortPoints(pts, K, D)",
            "undistort_converged": conv_call,
            "projected": "cv2.projectPoints(points_camera, np.zeros(3), np.zeros(3), K, D)",
        },
        "notes": "pts are float64 pixel coordinates (N x 1 x 2); undistort_* are normalized "
        "coordinates (no P); projected are pixels. Pixel grid: every 60 px plus the last "
        "column/row of a 1920x1080 image, row-major.",
        "pixels": [[u, v] for u, v in pixels],
        "cameras": cameras,
    }
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    with open(out_path, "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {out_path} ({os.path.getsize(out_path)} bytes), OpenCV {cv2.__version__}")


if __name__ == "__main__":
    main()
