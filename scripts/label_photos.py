#!/usr/bin/env python3
"""Measure `vfmbench labels` on photographs with known contents.

Usage: scripts/label_photos.py BARCODE_FOLDER [--bin target/debug/vfmbench]

BARCODE_FOLDER holds manifest.json (keys: paths under images/, each with
'symbology' and 'expected'), as ../shared/real-photos/barcodes/ does. Prints,
per symbology, how many images had their expected text read (right), had only
other texts (wrong) or nothing (missed), and every wrong text. Exit 1 on any
wrong read.
"""
import argparse
import json
import os
import subprocess
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("folder")
    ap.add_argument("--bin", default="target/debug/vfmbench")
    a = ap.parse_args()
    man = json.load(open(os.path.join(a.folder, "manifest.json"), encoding="utf-8"))["images"]
    keys = sorted(man)
    paths = [os.path.join(a.folder, "images", k) for k in keys]
    out = subprocess.run([a.bin, "labels", "--json", *paths], capture_output=True, text=True)
    if out.returncode not in (0, 2):
        sys.exit(f"vfmbench labels failed: {out.stderr}")
    by_image = {}
    for line in out.stdout.splitlines():
        d = json.loads(line)
        by_image[d["image"]] = d["codes"]
    stats, wrong_list = {}, []
    for k, p in zip(keys, paths):
        sym, exp = man[k]["symbology"], man[k]["expected"]
        also = set(man[k].get("also_present", []))
        texts = [c["text"] for c in by_image.get(p, [])]
        s = stats.setdefault(sym, {"images": 0, "right": 0, "wrong": 0, "missed": 0, "unreadable_file": 0})
        s["images"] += 1
        if p not in by_image:
            s["unreadable_file"] += 1
        elif exp in texts:
            s["right"] += 1
        elif texts:
            s["wrong"] += 1
        else:
            s["missed"] += 1
        for t in texts:
            if t != exp and t not in also:
                wrong_list.append((k, t))
    print("symbology,images,right,wrong,missed,unreadable_file")
    for sym, s in sorted(stats.items()):
        print(f"{sym},{s['images']},{s['right']},{s['wrong']},{s['missed']},{s['unreadable_file']}")
    tot = {f: sum(s[f] for s in stats.values()) for f in ("images", "right", "wrong", "missed", "unreadable_file")}
    print(f"total,{tot['images']},{tot['right']},{tot['wrong']},{tot['missed']},{tot['unreadable_file']}")
    for k, t in wrong_list:
        print(f"wrong text: {k}: {t!r}")
    sys.exit(1 if wrong_list else 0)


if __name__ == "__main__":
    main()
