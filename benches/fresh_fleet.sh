#!/usr/bin/env bash
# The committed detector on vehicles it never saw: results/study/detector.json applied with
# `railfault detect` to fresh healthy fleets of the default scenario (new seeds, 64 vehicles × 8
# sections), in both modes; the monitor's achieved false-alarm rate per fleet against the target.
#
#   benches/fresh_fleet.sh [OUT_DIR] [SEED ...]     (default: results/bench, seeds 424242 737373)
#
# A bench, not a test (a few minutes on two cores). Writes OUT_DIR/fresh_fleet.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-results/bench}"
shift || true
SEEDS=("$@")
[ ${#SEEDS[@]} -gt 0 ] || SEEDS=(424242 737373)
BIN="${RAILFAULT_BIN:-target/release/railfault}"
DETECTOR="${DETECTOR:-results/study/detector.json}"
[ -x "$BIN" ] || cargo build --release
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$OUT_DIR"
t0=$(date +%s)
rows=""
for seed in "${SEEDS[@]}"; do
  "$BIN" sweep --quiet --backend cpu --scenario src/scenario/study.toml --out "$WORK/f$seed" \
    --set sweep.seed="$seed" --set fleet.vehicles=64 --set sweep.realizations=512 \
    --set 'sweep.dampers=[]'
  for mode in fleet baseline; do
    "$BIN" detect --detector "$DETECTOR" --runs "$WORK/f$seed/runs.csv" \
      --out "$WORK/d$seed-$mode" --mode "$mode" 2> "$WORK/d$seed-$mode.log"
    rate=$(awk -F, '$1 == "healthy" { print $3 }' "$WORK/d$seed-$mode/achieved.csv")
    pi=$(awk -F, 'NR == 2 { printf "%.1f–%.1f %%", 100 * $4, 100 * $5 }' "$WORK/d$seed-$mode/transfer.csv")
    top=$(grep -o "most false alarms: .*" "$WORK/d$seed-$mode.log" | cut -c20- || true)
    rows+="| $seed | $mode | $(awk -v r="$rate" 'BEGIN { printf "%.2f %%", 100 * r }') | $pi | ${top:-–} |"$'\n'
  done
done
t1=$(date +%s)
target=$(python3 -c "import json; print(100 * json.load(open('$DETECTOR'))['pfa_target'])")
{
  echo "# The committed detector on fresh vehicles"
  echo
  echo "\`$DETECTOR\` applied with \`railfault detect\` to fresh healthy fleets of the default scenario"
  echo "(new seeds; 64 vehicles × 8 track sections, 1,024 windows per fleet), target ${target} %."
  echo "Produced by \`benches/fresh_fleet.sh\` in $((t1 - t0)) s on this machine (2 cores)."
  echo
  echo "| seed | mode | monitor false-alarm rate | 95 % prediction interval for a fleet of this size | vehicles with most alarms |"
  echo "|---|---|---:|---|---|"
  printf "%s" "$rows"
} > "$OUT_DIR/fresh_fleet.md"
cat "$OUT_DIR/fresh_fleet.md"
