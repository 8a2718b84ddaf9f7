#!/usr/bin/env bash
# Compare two metrics.csv files on every column of the committed one but the
# wall-time ones (fit_s, predict_s), selected by header name, not position.
# Columns are only ever appended to metrics.csv: a column the produced file has
# and the committed one does not (e.g. `backend`, added later) is left out, so
# committed results stay checkable until they are regenerated; a committed
# column the produced file lacks is a difference.
#
# Usage: scripts/compare_metrics.sh COMMITTED.csv PRODUCED.csv
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 COMMITTED.csv PRODUCED.csv" >&2; exit 2; }
# The committed file's column names, time columns aside.
cols=$(head -n 1 "$1" | tr ',' '\n' | grep -vx -e fit_s -e predict_s | paste -sd, -)
select_cols() {
  awk -F, -v OFS=, -v want="$cols" 'NR == 1 {
      n = split(want, w, ",")
      for (i = 1; i <= NF; i++) at[$i] = i
      for (j = 1; j <= n; j++) { if (!(w[j] in at)) { print "missing column " w[j]; exit } keep[j] = at[w[j]] }
    }
    { line = ""; for (j = 1; j <= n; j++) line = line (j > 1 ? OFS : "") $keep[j]; print line }' "$1"
}
if ! diff <(select_cols "$1") <(select_cols "$2"); then
  echo "$1 differs from $2 (time columns aside): rerun the experiment and 'vfmbench report', and commit"
  exit 1
fi
echo "$1: identical to $2 apart from the time columns"
