#!/usr/bin/env bash
# Fails if any tracked file names an absolute path of a development machine
# (home folders, the workplace root, scratch folders). Paths in the repository
# are repository-relative; scripts take theirs as arguments.
#
# Usage: scripts/check_portable_paths.sh [REPO_DIR]   (default: the current folder)
set -euo pipefail
cd "${1:-.}"
pattern='(^|[^A-Za-z0-9_.~-])(/work/|/home/|/root/|/Users/|/tmp/|/var/folders/|[A-Za-z]:\\\\Users\\\\)'
# This script names the patterns it looks for; nothing else may.
if hits=$(git ls-files -z | grep -zv '^scripts/check_portable_paths.sh$' | xargs -0 grep -nIE "$pattern" -- 2>/dev/null); then
  echo "absolute machine paths in tracked files (make them repository-relative or arguments):"
  echo "$hits"
  exit 1
fi
echo "no absolute machine paths in $(git ls-files | wc -l) tracked files"
