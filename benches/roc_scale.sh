#!/usr/bin/env bash
# Times `railfault roc` (held-out analysis with its 200 bootstrap replicates and the descriptive
# intervals) on a GPU-scale table: the committed study's runs, each realization copied under new
# ids until there are about 10,000 realizations per configuration (17 configurations × 2 windows,
# ~350k rows; the copies only make the table as large as a GPU sweep's, their values repeat).
#
#   bash benches/roc_scale.sh [COPIES]     (default 40: 256 × 40 = 10,240 realizations)
set -euo pipefail
cd "$(dirname "$0")/.."
COPIES=${1:-40}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
cargo build --release --quiet
SRC=results/study/sweep/runs.csv
# Keep the 17 fixed configurations (a drawn loss has ids above them; leave them out so the table
# is the issue's shape).
awk -F, -v copies="$COPIES" 'NR == 1 { print; next }
  $1 <= 16 { for (k = 0; k < copies; k++) { $2 = $2 + k * 256; print; $2 = $2 - k * 256 } }' OFS=, \
  "$SRC" > "$WORK/runs.csv"
ROWS=$(($(wc -l < "$WORK/runs.csv") - 1))
START=$(date +%s.%N)
./target/release/railfault roc --runs "$WORK/runs.csv" --out "$WORK/analysis" > /dev/null
END=$(date +%s.%N)
printf '| rows | cores | roc wall time (s) |\n|---|---|---|\n| %d | %s | %.1f |\n' \
  "$ROWS" "$(nproc)" "$(echo "$END - $START" | bc)"
