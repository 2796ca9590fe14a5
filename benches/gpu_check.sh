#!/usr/bin/env bash
# One-shot check on a machine with a real GPU: GPU-vs-CPU agreement and the bench; one table.
#
#   benches/gpu_check.sh [OUT_DIR]        (default: $OUT, else results/bench)
#
# Two modes:
# - with a Rust toolchain and the crates (online, or a warm ~/.cargo): builds, runs the GPU
#   tests (RAILFAULT_REQUIRE_GPU=1 cargo test --release --test it gpu);
# - with a prebuilt binary (a machine that cannot fetch crates): RAILFAULT_BIN=path/to/railfault.
#   Build it elsewhere and carry it over, e.g.
#     cargo build --release && mkdir -p target/gpu-check && strip -o target/gpu-check/railfault target/release/railfault
#     RAILFAULT_BIN=target/gpu-check/railfault benches/gpu_check.sh
# Both modes then run the same sweep on `--backend gpu` and `--backend cpu` (full 2 km 20-DOF
# runs, failed dampers included) and compare every row (tolerance 1e-3 relative), and
# `railfault bench --backend gpu` with $RAILFAULT_BENCH_RUNS (default 65,536 runs: ~1,000
# workgroups of 64, enough to fill a large GPU; the CPU rows take at most 4,096 of them);
# $RAILFAULT_CHECK_REALIZATIONS (default 64) sets the sweep's realizations per configuration.
# Writes OUT_DIR/gpu_check.md (and the log next to it). Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-${OUT:-results/bench}}"
mkdir -p "$OUT_DIR"
REPORT="$OUT_DIR/gpu_check.md"
LOG="$OUT_DIR/gpu_check.log"
: > "$LOG"
RUNS="${RAILFAULT_BENCH_RUNS:-65536}"
status=0

{
  echo "# railfault GPU check"
  echo
  echo "Date: $(date -u +%Y-%m-%dT%H:%MZ). Commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)."
  if command -v nvidia-smi >/dev/null; then
    echo "Card: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | head -1)."
  fi
  echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs) ($(nproc) threads)."
  echo
} > "$REPORT"

if [ -n "${RAILFAULT_BIN:-}" ]; then
  BIN="$RAILFAULT_BIN"
  echo "Prebuilt binary $BIN (no cargo test run)." >> "$REPORT"
else
  BIN=target/release/railfault
  echo "== build" | tee -a "$LOG"
  if ! cargo build --release --all-targets >>"$LOG" 2>&1; then
    echo "build failed: see $LOG" | tee -a "$REPORT"; exit 1
  fi
  echo "== GPU tests" | tee -a "$LOG"
  RAILFAULT_REQUIRE_GPU=1 cargo test --release --test it gpu -- --nocapture >>"$LOG" 2>&1 || status=1
  {
    echo "## GPU vs CPU tests (RAILFAULT_REQUIRE_GPU=1 cargo test --release --test it gpu)"
    echo
    echo '```'
    grep -E "^GPU adapter|worst relative|^test |test result" "$LOG"
    echo '```'
    echo
  } >> "$REPORT"
fi

echo "== sweep, GPU vs CPU" | tee -a "$LOG"
SWEEP_DIR="$(mktemp -d)"
REALS="${RAILFAULT_CHECK_REALIZATIONS:-64}"
SETS=(--set "sweep.realizations=$REALS" --set 'sweep.dampers=["c11","c12","c21","c22"]'
      --set 'sweep.reductions=[0.5,1.0]' --set sweep.window_s=20 --set track.jitter=true
      --set 'sweep.speed_kmh={dist="uniform", min=120, max=150}'
      --set 'sweep.sigma_mm={dist="lognormal", median=1.55, cv=0.12}')
t0=$(date +%s.%N)
"$BIN" sweep --backend gpu --out "$SWEEP_DIR/gpu" "${SETS[@]}" >>"$LOG" 2>&1 || status=1
t1=$(date +%s.%N)
"$BIN" sweep --backend cpu --out "$SWEEP_DIR/cpu" "${SETS[@]}" >>"$LOG" 2>&1 || status=1
t2=$(date +%s.%N)
if [ -f "$SWEEP_DIR/gpu/runs.csv" ] && [ -f "$SWEEP_DIR/cpu/runs.csv" ]; then
  cmp_line=$(paste -d '|' "$SWEEP_DIR/gpu/runs.csv" "$SWEEP_DIR/cpu/runs.csv" | awk -F'|' '
    NR == 1 { next }
    { n = split($1, g, ","); m = split($2, c, ",");
      if (n != m) { bad++; next }
      for (i = 1; i <= 9; i++) if (g[i] != c[i]) keys++;
      for (i = 10; i <= n; i++) { d = g[i] - c[i]; if (d < 0) d = -d; r = d / (c[i] < 0 ? -c[i] : c[i]);
        if (r > worst) worst = r; if (r > 1e-3) over++ } rows++ }
    END { printf "%d rows, worst relative RMS difference %.2e, %d values over 1e-3, %d key mismatches, %d bad rows\n", rows, worst, over, keys, bad
          exit (over > 0 || keys > 0 || bad > 0) }') || status=1
  {
    echo "## sweep --backend gpu vs --backend cpu (9 configurations × $REALS realizations, 2 km, 20 s windows)"
    echo
    echo "$cmp_line"
    echo
    awk -v a="$t0" -v b="$t1" -v c="$t2" \
      'BEGIN { printf "GPU sweep %.1f s, CPU sweep %.1f s (wall, including start-up).\n\n", b - a, c - b }'
  } >> "$REPORT"
else
  echo "sweep failed: see $LOG" >> "$REPORT"; status=1
fi
rm -rf "$SWEEP_DIR"

echo "== bench ($RUNS runs)" | tee -a "$LOG"
if "$BIN" bench --backend gpu --runs "$RUNS" --out "$OUT_DIR/bench_gpu.md" >>"$LOG" 2>&1; then
  cat "$OUT_DIR/bench_gpu.md" >> "$REPORT"
else
  status=1
  { echo "bench failed:"; echo '```'; tail -20 "$LOG"; echo '```'; } >> "$REPORT"
fi
cat "$REPORT"
exit $status
