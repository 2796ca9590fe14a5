#!/usr/bin/env bash
# One-shot check on a machine with a real GPU: build, GPU-vs-CPU tests, the bench; one table.
#
#   benches/gpu_check.sh [OUT_DIR]        (default: $OUT, else results/bench)
#
# Writes OUT_DIR/gpu_check.md: the adapter, the GPU test results (the GPU f32 engine against the
# CPU f64 engine on full 2 km runs, tolerance 1e-3), and `railfault bench` with 4096 runs on the
# GPU. Needs a Vulkan driver for the GPU (nvidia-vulkan / mesa); Python peers are run only where
# numpy/scipy are installed. Exits non-zero if the build or a GPU test fails.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-${OUT:-results/bench}}"
mkdir -p "$OUT_DIR"
REPORT="$OUT_DIR/gpu_check.md"
LOG="$OUT_DIR/gpu_check.log"
: > "$LOG"
RUNS="${RAILFAULT_BENCH_RUNS:-4096}"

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

echo "== build" | tee -a "$LOG"
if ! cargo build --release --all-targets >>"$LOG" 2>&1; then
  echo "build failed: see $LOG" | tee -a "$REPORT"; exit 1
fi

echo "== GPU tests" | tee -a "$LOG"
status=0
RAILFAULT_REQUIRE_GPU=1 cargo test --release --test it gpu -- --nocapture >>"$LOG" 2>&1 || status=$?
{
  echo "## GPU vs CPU tests (RAILFAULT_REQUIRE_GPU=1 cargo test --release --test it gpu)"
  echo
  echo '```'
  grep -E "^GPU adapter|worst relative|^test |test result" "$LOG" | grep -v "^test result: ok. 0 passed"
  echo '```'
  echo
} >> "$REPORT"

echo "== bench ($RUNS runs)" | tee -a "$LOG"
if ./target/release/railfault bench --backend gpu --runs "$RUNS" --out "$OUT_DIR/bench_gpu.md" >>"$LOG" 2>&1; then
  cat "$OUT_DIR/bench_gpu.md" >> "$REPORT"
else
  status=1
  { echo "bench failed:"; echo '```'; tail -20 "$LOG"; echo '```'; } >> "$REPORT"
fi
cat "$REPORT"
exit $status
