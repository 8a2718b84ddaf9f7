#!/usr/bin/env python3
"""OpenCV reference poses for the PnP parity test (tests/pnp_parity.rs).

Reads the corner cases written by ``cargo run --example pnp_corners`` (one row
per marker corner: ``case,id,corner,X,Y,Z,u,v,fx,fy,cx,cy``; world corners in
metres in the detector's order, clockwise from the marker's top-left, and
their pixels) and writes, per case, what OpenCV's ``solvePnP`` family returns:

- ``ippe_square`` (cases with one marker): both solutions of
  ``solvePnPGeneric(..., SOLVEPNP_IPPE_SQUARE)`` in the marker's own frame
  (OpenCV's canonical square: corner 0 at (-s/2, s/2, 0), 1 at (s/2, s/2, 0),
  2 at (s/2, -s/2, 0), 3 at (-s/2, -s/2, 0); x right, y up, z out of the
  front face), unrefined, in OpenCV's order (lower reprojection error first),
  with OpenCV's RMS reprojection error;
- ``ippe_refined`` (cases with one marker): both IPPE_SQUARE solutions moved
  to the world frame and refined with ``solvePnPRefineLM`` on the world
  corners; the one with the lower reprojection error (the same recipe as
  vfmbench's ``pose::estimate``, with OpenCV's parts);
- ``iterative`` (every case): ``solvePnP(..., SOLVEPNP_ITERATIVE)`` on all
  world corners of the case, no initial guess.

Poses are OpenCV's ``rvec``/``tvec``: ``X_cam = R(rvec) X + tvec``. No lens
distortion. Run by hand (CI does not run Python)::

    cargo run --example pnp_corners -- tests/fixtures/pnp/corners.csv
    python3 scripts/pnp_fixture.py tests/fixtures/pnp/corners.csv tests/fixtures/pnp/opencv.json
"""

import csv
import json
import sys
from collections import OrderedDict

import cv2
import numpy as np


def read_cases(path):
    cases = OrderedDict()
    k = None
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            case = int(row["case"])
            k = (float(row["fx"]), float(row["fy"]), float(row["cx"]), float(row["cy"]))
            markers = cases.setdefault(case, (k, OrderedDict()))[1]
            m = markers.setdefault(int(row["id"]), ([None] * 4, [None] * 4))
            c = int(row["corner"])
            m[0][c] = [float(row["X"]), float(row["Y"]), float(row["Z"])]
            m[1][c] = [float(row["u"]), float(row["v"])]
    return cases


def camera_matrix(k):
    fx, fy, cx, cy = k
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def marker_frame(world):
    """Marker frame → world: origin at the corners' mean, x along the top edge,
    y up (bottom-left → top-left), z = x × y out of the front face."""
    w = np.asarray(world)
    x = w[1] - w[0]
    x /= np.linalg.norm(x)
    y = w[0] - w[3]
    y -= x * np.dot(x, y)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)]), w.mean(axis=0), float(np.linalg.norm(w[1] - w[0]))


def rms(obj, img, K, rvec, tvec):
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, None)
    d = proj.reshape(-1, 2) - img
    return float(np.sqrt((d**2).sum(axis=1).mean()))


def pose(rvec, tvec, obj, img, K):
    return {"rvec": [float(v) for v in np.ravel(rvec)], "tvec": [float(v) for v in np.ravel(tvec)], "rms_px": rms(obj, img, K, rvec, tvec)}


def main(argv):
    if len(argv) != 3:
        sys.exit("usage: pnp_fixture.py CORNERS.csv OUT.json")
    cases = read_cases(argv[1])
    out = []
    for case, (k, markers) in cases.items():
        K = camera_matrix(k)
        obj = np.array([p for m in markers.values() for p in m[0]], dtype=np.float64)
        img = np.array([p for m in markers.values() for p in m[1]], dtype=np.float64)
        entry = {"case": case, "ids": list(markers.keys())}
        if len(markers) == 1:
            world, px = next(iter(markers.values()))
            F, origin, side = marker_frame(world)
            h = side / 2.0
            square = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
            px = np.array(px, dtype=np.float64)
            n, rvecs, tvecs, errs = cv2.solvePnPGeneric(square, px, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            entry["ippe_square"] = [
                {"rvec": [float(v) for v in np.ravel(r)], "tvec": [float(v) for v in np.ravel(t)], "rms_px": float(np.ravel(e)[0])}
                for r, t, e in zip(rvecs, tvecs, errs)
            ]
            refined = []
            for r, t in zip(rvecs, tvecs):
                # X_c = R_m (Fᵀ (X_w - O)) + t_m = (R_m Fᵀ) X_w + (t_m - R_m Fᵀ O).
                Rw = cv2.Rodrigues(r)[0] @ F.T
                tw = np.ravel(t) - Rw @ origin
                rw, tw = cv2.solvePnPRefineLM(obj, img, K, None, cv2.Rodrigues(Rw)[0], tw.reshape(3, 1).copy())
                refined.append(pose(rw, tw, obj, img, K))
            entry["ippe_refined"] = min(refined, key=lambda p: p["rms_px"])
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            sys.exit(f"case {case}: solvePnP ITERATIVE failed")
        entry["iterative"] = pose(rvec, tvec, obj, img, K)
        out.append(entry)
    doc = {"opencv": cv2.__version__, "numpy": np.__version__, "corners": "corners.csv", "cases": out}
    with open(argv[2], "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"{argv[2]}: {len(out)} cases, OpenCV {cv2.__version__}")


if __name__ == "__main__":
    main(sys.argv)
