#!/usr/bin/env bash
# Compare two metrics.csv files on every column but the wall-time ones
# (fit_s, predict_s), selected by header name, not position.
#
# Usage: scripts/compare_metrics.sh COMMITTED.csv PRODUCED.csv
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 COMMITTED.csv PRODUCED.csv" >&2; exit 2; }
strip_times() {
  awk -F, -v OFS=, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i != "fit_s" && $i != "predict_s") keep[++n] = i }
                    { line = ""; for (j = 1; j <= n; j++) line = line (j > 1 ? OFS : "") $keep[j]; print line }' "$1"
}
if ! diff <(strip_times "$1") <(strip_times "$2"); then
  echo "$1 differs from $2 (time columns aside): rerun the experiment and 'vfmbench report', and commit"
  exit 1
fi
echo "$1: identical to $2 apart from the time columns"
