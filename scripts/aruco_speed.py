#!/usr/bin/env python3
"""vfmbench's ArUco detector beside OpenCV's ``ArucoDetector`` (default
parameters, DICT_6X6_250), on the same images in one run: per image the
median over ``--reps`` runs of

- vfmbench: ``vfmbench detect --json --timing`` (decode = read + grey,
  detect = the detector), one process for all images per repetition;
- OpenCV: ``cv2.imread`` + ``cvtColor`` (decode) and ``detectMarkers`` (detect);
  with ``--cv-read gray``, ``cv2.imread(IMREAD_GRAYSCALE)`` as the decode (for a
  colour JPEG libjpeg then decodes the luma channel only, as vfmbench does),

and the number of markers each finds. ``--size WxH`` first resizes every image
to that size (``INTER_AREA``, written as PNG to a temporary folder) so both
read the same resized files. Prints a table and the medians over images.
Run by hand (CI does not run Python)::

    python3 scripts/aruco_speed.py --vfmbench target/debug/vfmbench IMAGES...
    python3 scripts/aruco_speed.py --vfmbench target/debug/vfmbench --size 640x480 IMAGES...
    python3 scripts/aruco_speed.py --vfmbench target/debug/vfmbench --cv-read gray IMAGES...
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("images", nargs="+", type=Path)
    ap.add_argument("--vfmbench", required=True, type=Path, help="the vfmbench binary")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--size", help="resize every image to WxH first")
    ap.add_argument("--threads", type=int, help="worker threads for both (default: all cores)")
    ap.add_argument("--cv-read", choices=["color", "gray"], default="color", help="OpenCV's decode: imread colour + cvtColor (default) or IMREAD_GRAYSCALE")
    a = ap.parse_args()
    if a.threads:
        cv2.setNumThreads(a.threads)
    with tempfile.TemporaryDirectory() as tmp:
        images = a.images
        if a.size:
            w, h = (int(x) for x in a.size.lower().split("x"))
            images = []
            for i, p in enumerate(a.images):
                img = cv2.imread(str(p), cv2.IMREAD_COLOR)
                if img is None:
                    sys.exit(f"{p}: OpenCV cannot read it")
                q = Path(tmp) / f"{i:03d}_{p.stem}.png"
                cv2.imwrite(str(q), cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))
                images.append(q)
        ours = {str(p): [] for p in images}
        theirs = {str(p): [] for p in images}
        found = {}
        det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250), cv2.aruco.DetectorParameters())
        for _ in range(a.reps):
            cmd = [str(a.vfmbench)] + (["--threads", str(a.threads)] if a.threads else []) + ["detect", "--json", "--timing"] + [str(p) for p in images]
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            for line in out.splitlines():
                r = json.loads(line)
                ours[r["image"]].append((r["decode_ms"], r["detect_ms"]))
                found.setdefault(r["image"], [0, 0])[0] = len(r["markers"])
            for p in images:
                t0 = time.perf_counter()
                if a.cv_read == "gray":
                    gray = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
                else:
                    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
                    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
                t1 = time.perf_counter()
                _, ids, _ = det.detectMarkers(gray)
                t2 = time.perf_counter()
                theirs[str(p)].append(((t1 - t0) * 1e3, (t2 - t1) * 1e3))
                found.setdefault(str(p), [0, 0])[1] = 0 if ids is None else len(ids)
        med = lambda xs, k: statistics.median(x[k] for x in xs)
        tot = lambda xs: statistics.median(x[0] + x[1] for x in xs)
        print(f"{'image':40} {'size':>11} | {'ours dec':>8} {'det':>8} {'total':>8} | {'cv dec':>8} {'det':>8} {'total':>8} | {'ratio':>5} | markers ours/cv")
        ratios, rows = [], []
        for p in images:
            o, t = ours[str(p)], theirs[str(p)]
            img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            size = f"{img.shape[1]}x{img.shape[0]}"
            r = tot(o) / tot(t)
            ratios.append(r)
            rows.append((tot(o), tot(t), med(o, 1), med(t, 1)))
            print(f"{p.name[:40]:40} {size:>11} | {med(o, 0):8.2f} {med(o, 1):8.2f} {tot(o):8.2f} | {med(t, 0):8.2f} {med(t, 1):8.2f} {tot(t):8.2f} | {r:5.2f} | {found[str(p)][0]}/{found[str(p)][1]}")
        m = lambda k: statistics.median(r[k] for r in rows)
        print(f"median over {len(images)} images (ms): ours total {m(0):.2f}, OpenCV total {m(1):.2f}; detect only: ours {m(2):.2f}, OpenCV {m(3):.2f}; median ratio ours/OpenCV {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
