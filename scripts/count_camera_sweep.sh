#!/usr/bin/env bash
# Label read rate and blob-count accuracy against the counting camera's resolution
# and the survey stand-off, on a few racks (default 5,10,22).
# Usage: scripts/count_camera_sweep.sh [RACKS] [BIN]  → CSV on stdout.
set -euo pipefail
racks="${1:-5,10,22}"
bin="${2:-target/debug/vfmbench}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "width,height,standoff_m,labels_in_view,labels_read,read_rate_pct,wrong_reads,blob_exact_pct,label_exact_pct,compartments_seen"
for res in "1600 1200" "2400 1800" "3200 2400" "4000 3000" "5200 3900"; do
  set -- $res
  for d in 1.0 1.5; do
    printf 'name: sweep\nseed: 2023\nworld:\n  island_faces: y\ncount:\n  standoff_m: %s\n  camera:\n    resolution_px: [%s, %s]\n' "$d" "$1" "$2" > "$tmp/sweep.yaml"
    "$bin" -q count "$tmp/sweep.yaml" --racks "$racks" --figure6 "${racks%%,*}" --results "$tmp/res" > /dev/null
    python3 - "$tmp/res/sweep/run.json" "$1" "$2" "$d" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
l = r["labels"]; c = {x["counter"]: x for x in r["counters"]}
f = lambda v: "" if v is None else f"{v:.1f}"  # NaN (nothing seen) is null in run.json
print(f'{sys.argv[2]},{sys.argv[3]},{sys.argv[4]},{l["in_view"]},{l["read_right"]},{f(l["read_rate_pct"])},{l["wrong_reads"]},{f(c["blobs"]["exact_pct"])},{f(c["labels"]["exact_pct"])},{c["labels"]["compartments_seen"]}')
PY
  done
done
