#!/usr/bin/env python3
"""Does a detector's set of ids depend on where the markers sit on the pixel grid?

Runs OpenCV's ArucoDetector (DICT_6X6_250, default parameters) and, if given, the
`vfmbench detect --json` binary on every image shifted by 0..S px in x and y (the
first dx columns and dy rows cropped off; no pixel is invented), and on a crop
around each marker OpenCV finds in the unshifted image (margins of 1..3 marker
sides). Prints, per image, the ids each detector finds in every position, and the
ids that are found in some positions but lost in others.

Run by hand (not by CI), for example from the repository root:

    python3 scripts/aruco_shift_compare.py --vfmbench target/release/vfmbench \
        ../shared/real-photos/aruco/images/*.jpg

Options:
    --vfmbench PATH   the vfmbench binary (omit to run OpenCV alone)
    --shifts S        largest shift in px (default 3)
    --no-crops        skip the crops around markers
    --tmp DIR         where the shifted images are written (default: a new temp dir)

Needs opencv-python(-headless) >= 4.7 and numpy. Images are read as grey with
cv2.IMREAD_GRAYSCALE and written as lossless PNG, so both detectors see the same pixels.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

DICT = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)


def opencv_ids(det, img):
    corners, ids, _ = det.detectMarkers(img)
    return sorted(int(i) for i in ids.ravel()) if ids is not None else [], corners


def vfm_ids(binary, paths):
    """Ids per path from one `vfmbench detect --json` run over many files."""
    out = subprocess.run([binary, "detect", "--json", *paths], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"vfmbench detect failed ({out.returncode}): {out.stderr.strip()}")
    got = {}
    for line in out.stdout.splitlines():
        rec = json.loads(line)
        got[rec["image"]] = sorted(m["id"] for m in rec["markers"])
    return [got[p] for p in paths]


def variants(img, ids, corners, shifts, crops):
    """(label, expected id or None, image): the shifts, then crops around each marker."""
    h, w = img.shape
    out = []
    for dy in range(shifts + 1):
        for dx in range(shifts + 1):
            out.append((f"shift {dx},{dy}", None, img[dy:, dx:]))
    if crops:
        for mid, c in zip(ids, corners):
            c = c.reshape(4, 2)
            x0, y0 = c.min(axis=0)
            x1, y1 = c.max(axis=0)
            side = max(x1 - x0, y1 - y0)
            for m in (1.0, 2.0, 3.0):
                for off in range(shifts + 1):
                    a = int(max(0, np.floor(x0 - m * side)) + off)
                    b = int(max(0, np.floor(y0 - m * side)) + off)
                    e = int(min(w, np.ceil(x1 + m * side)))
                    f = int(min(h, np.ceil(y1 + m * side)))
                    out.append((f"crop id {mid} x{m:g} +{off}", mid, img[b:f, a:e]))
    return out


def summarise(name, vs, per):
    """Ids found in some shift of the whole image but lost in another; crops that lose
    the marker they were cut around."""
    whole = [i for i, v in enumerate(vs) if v[1] is None]
    union = sorted(set().union(*(per[i] for i in whole)))
    lost = {vs[i][0]: sorted(set(union) - set(per[i])) for i in whole if set(union) - set(per[i])}
    crops = [i for i, v in enumerate(vs) if v[1] is not None]
    crop_lost = [vs[i][0] for i in crops if vs[i][1] not in per[i]]
    print(f"  {name}: ids in any shift {len(union)}; shifts losing one: {len(lost)}/{len(whole)}; crops losing their marker: {len(crop_lost)}/{len(crops)}")
    for label, ids in lost.items():
        print(f"    {label}: lost {ids}")
    for label in crop_lost[:10]:
        print(f"    {label}: lost")
    return len(union), len(lost), len(crop_lost), len(crops)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("images", nargs="+")
    ap.add_argument("--vfmbench")
    ap.add_argument("--shifts", type=int, default=3)
    ap.add_argument("--no-crops", action="store_true")
    ap.add_argument("--tmp")
    a = ap.parse_args()
    det = cv2.aruco.ArucoDetector(DICT, cv2.aruco.DetectorParameters())
    tmp = a.tmp or tempfile.mkdtemp(prefix="aruco_shift_")
    os.makedirs(tmp, exist_ok=True)
    print(f"OpenCV {cv2.__version__}; shifted images in {tmp}")
    totals = {"opencv": [0, 0, 0, 0], "vfmbench": [0, 0, 0, 0]}
    same = variants_total = 0
    for path in a.images:
        img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
        if img is None:
            print(f"{path}: cannot read")
            continue
        base_ids, corners = opencv_ids(det, img)
        _, ids_raw, _ = det.detectMarkers(img)
        ids_order = [int(i) for i in ids_raw.ravel()] if ids_raw is not None else []
        vs = variants(img, ids_order, corners, a.shifts, not a.no_crops)
        print(f"{os.path.basename(path)} ({img.shape[1]}x{img.shape[0]}): OpenCV unshifted {base_ids}")
        cv_per = [opencv_ids(det, np.ascontiguousarray(v[2]))[0] for v in vs]
        rows = [("opencv", cv_per)]
        if a.vfmbench:
            stem = os.path.splitext(os.path.basename(path))[0]
            files = []
            for k, v in enumerate(vs):
                f = os.path.join(tmp, f"{stem}_{k:03}.png")
                cv2.imwrite(f, v[2])
                files.append(f)
            vf_per = vfm_ids(a.vfmbench, files)
            rows.append(("vfmbench", vf_per))
            same += sum(1 for x, y in zip(cv_per, vf_per) if x == y)
            variants_total += len(vs)
        for name, per in rows:
            r = summarise(name, vs, per)
            totals[name] = [t + x for t, x in zip(totals[name], r)]
    for name, t in totals.items():
        if name == "vfmbench" and not a.vfmbench:
            continue
        print(f"TOTAL {name}: ids {t[0]}, shifted positions losing an id {t[1]}, crops losing their marker {t[2]}/{t[3]}")
    if a.vfmbench:
        print(f"TOTAL images where both give the same ids: {same}/{variants_total}")

if __name__ == "__main__":
    main()
