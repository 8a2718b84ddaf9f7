#!/usr/bin/env python3
"""OpenCV reference files for the camera-file tests (src/footage/camera.rs).

Writes, with OpenCV itself:

- ``OUT_DIR/opencv_calibration.yaml``: a camera as ``cv::FileStorage`` writes a
  calibration (``%YAML:1.0`` header, ``!!opencv-matrix`` tags, plus the extra
  keys OpenCV's calibration sample writes, which a reader must skip);
- ``OUT_DIR/opencv4_calibration.yaml``: the same file with the header OpenCV
  4.x writes (``%YAML:1.0``; 5.x writes ``%YAML 1.2``), checked to read back
  in OpenCV;
- ``OUT_DIR/undistort.json``: pixel points and what
  ``cv2.undistortPoints(points, K, D, P=K)`` returns for them (the reference of
  vfmbench's radial-tangential undistortion), with K and D.

Run by hand (CI does not run Python)::

    python3 scripts/camera_fixture.py tests/fixtures/camera
"""

import json
import sys
from pathlib import Path

import cv2
import numpy as np


def main(out_dir: str) -> None:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    k = np.array([[612.5, 0.0, 319.75], [0.0, 610.25, 241.5], [0.0, 0.0, 1.0]])
    d = np.array([[-0.28, 0.09, 0.0012, -0.0008, -0.012]])
    fs = cv2.FileStorage(str(out / "opencv_calibration.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Thu Dec 17 23:40:00 2026")
    fs.write("nr_of_frames", 25)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("board_width", 9)
    fs.write("board_height", 6)
    fs.write("square_size", 0.025)
    fs.write("flags", 0)
    fs.write("camera_matrix", k)
    fs.write("distortion_coefficients", d)
    fs.write("avg_reprojection_error", 0.21)
    fs.release()
    # OpenCV 4.x opens the same file with `%YAML:1.0` (5.x writes `%YAML 1.2`):
    # the older header, for the reader's test of both.
    text = (out / "opencv_calibration.yaml").read_text()
    first, rest = text.split("\n", 1)
    assert first.startswith("%YAML"), first
    (out / "opencv4_calibration.yaml").write_text("%YAML:1.0\n" + rest)
    check = cv2.FileStorage(str(out / "opencv4_calibration.yaml"), cv2.FILE_STORAGE_READ)
    assert np.array_equal(check.getNode("camera_matrix").mat(), k)

    # Points across the whole image, corners included (where distortion is largest).
    pts = [[u, v] for v in (0.0, 60.5, 241.5, 400.25, 479.0) for u in (0.0, 100.0, 319.75, 500.5, 639.0)]
    src = np.array(pts, dtype=np.float64).reshape(-1, 1, 2)
    # undistortPoints' default stops after 5 fixed-point iterations (not
    # converged in the corners of a strongly distorted image); with a tight
    # criterion it gives the converged point vfmbench computes.
    und = cv2.undistortPoints(src, k, d, P=k).reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    conv = cv2.undistortPoints(src, k, d, R=None, P=k, criteria=crit).reshape(-1, 2)
    ref = {
        "opencv": cv2.__version__,
        "camera_matrix": k.tolist(),
        "distortion_coefficients": d.ravel().tolist(),
        "distorted": pts,
        "undistorted_default": und.tolist(),
        "undistorted_converged": conv.tolist(),
    }
    (out / "undistort.json").write_text(json.dumps(ref) + "\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: camera_fixture.py OUT_DIR")
    main(sys.argv[1])
