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
# Both modes then run two sweeps on `--backend gpu` and `--backend cpu` and compare every row of
# runs.csv (keys exactly, every point and feature within 1e-3 relative) and of covariance.csv
# (within 2e-3 of sqrt(C_ii C_jj)): shared systems (full 2 km 20-DOF runs, failed
# dampers included) and a fleet (every vehicle its own system, cross-level input, so the fleet
# kernel with m = 6 runs); then `railfault bench --backend gpu --gpu-only` with
# $RAILFAULT_BENCH_RUNS (default 65,536 runs in flight) for the GPU kernel rows (dense, modal,
# fleet layout; system-steps/s and the fraction of the measured FMA peak).
# $RAILFAULT_CHECK_REALIZATIONS (default 64) sets the sweeps' realizations (and the fleet's
# vehicles). Writes OUT_DIR/gpu_check.md: one table of the sweep checks and the kernel table
# (the log next to it). Exits non-zero on any failure.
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

# compare_sweep NAME DESCRIPTION SETS...: the same sweep on both engines, every row compared
# (keys exactly; every point and feature within 1e-3 relative, a feature also within 1e-6 of the
# row's largest point, the floor of a zero left-minus-right feature; every covariance.csv entry
# within 2e-3 of sqrt(C_ii C_jj)); one line of the summary table.
compare_sweep() {
  local name="$1" what="$2"; shift 2
  echo "== $name, GPU vs CPU" | tee -a "$LOG"
  local dir; dir="$(mktemp -d)"
  local t0 t1 t2 line cov
  t0=$(date +%s.%N)
  "$BIN" sweep --backend gpu --out "$dir/gpu" "$@" >>"$LOG" 2>&1 || status=1
  t1=$(date +%s.%N)
  "$BIN" sweep --backend cpu --out "$dir/cpu" "$@" >>"$LOG" 2>&1 || status=1
  t2=$(date +%s.%N)
  if [ -f "$dir/gpu/runs.csv" ] && [ -f "$dir/cpu/runs.csv" ]; then
    line=$(paste -d '|' "$dir/gpu/runs.csv" "$dir/cpu/runs.csv" | awk -F'|' '
      NR == 1 { n = split($1, h, ",");
        for (i = 1; i <= n; i++) { if (h[i] ~ /^B/ && !first) first = i; point[i] = (h[i] ~ /^[BC][0-9w]/) }
        if ($1 != $2) hdr++; next }
      { n = split($1, g, ","); m = split($2, c, ",");
        if (n != m) { bad++; next }
        for (i = 1; i < first; i++) if (g[i] != c[i]) keys++;
        top = 0; for (i = first; i <= n; i++) if (point[i] && c[i] > top) top = c[i];
        for (i = first; i <= n; i++) { d = g[i] - c[i]; if (d < 0) d = -d;
          if (!point[i]) { d -= 1e-6 * top; if (d < 0) d = 0 }
          a = (c[i] < 0 ? -c[i] : c[i]); r = (a > 0 ? d / a : (d > 0 ? 1 : 0));
          if (r > worst) worst = r; if (r > 1e-3) over++ } rows++ }
      END { printf "%d rows | %.2e | %d | %d", rows, worst, over, keys + bad + hdr
            exit (over > 0 || keys > 0 || bad > 0 || hdr > 0 || rows == 0) }') || status=1
    if [ -f "$dir/gpu/covariance.csv" ] && [ -f "$dir/cpu/covariance.csv" ]; then
      cov=$(paste -d '|' "$dir/gpu/covariance.csv" "$dir/cpu/covariance.csv" | awk -F'|' '
        NR == 1 { n = split($2, h, ","); if ($1 != $2) bad++;
          for (i = 5; i <= n; i++) { split(h[i], q, "_"); a[i] = q[2]; b[i] = q[3]; if (q[2] == q[3]) diag[q[2]] = i }
          next }
        { n = split($1, g, ","); m = split($2, c, ","); if (n != m) { bad++; next }
          for (i = 1; i <= 4; i++) if (g[i] != c[i]) bad++;
          for (i = 5; i <= n; i++) { s = sqrt(c[diag[a[i]]] * c[diag[b[i]]]); d = g[i] - c[i]; if (d < 0) d = -d;
            r = (s > 0 ? d / s : d); if (r > worst) worst = r; if (r > 2e-3) over++ } }
        END { printf "%.2e | %d", worst, over + bad; exit (over > 0 || bad > 0) }') || status=1
    else
      cov="no covariance.csv | 1"; status=1
    fi
    line="$line | $cov | $(awk -v a="$t0" -v b="$t1" -v c="$t2" 'BEGIN { printf "%.1f s / %.1f s", b - a, c - b }')"
  else
    line="failed (see gpu_check.log) | — | — | — | — | — | —"; status=1
  fi
  echo "| $name: $what | $line |" >> "$TABLE"
  rm -rf "$dir"
}

REALS="${RAILFAULT_CHECK_REALIZATIONS:-64}"
TABLE="$(mktemp)"
{
  echo "| check | rows | worst rel. RMS diff GPU vs CPU (points, features) | values over 1e-3 | key or header mismatches | worst covariance diff (of √(C_ii C_jj)) | covariance entries over 2e-3, mismatches | wall GPU / CPU |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|"
} > "$TABLE"
COMMON=(--set "sweep.realizations=$REALS" --set 'sweep.reductions=[0.5,1.0]' --set sweep.window_s=20
        --set track.jitter=true --set 'sweep.speed_kmh={dist="uniform", min=120, max=150}'
        --set 'sweep.sigma_mm={dist="lognormal", median=1.55, cv=0.12}')
compare_sweep "shared systems" "9 configurations × $REALS realizations, 2 km, 20 s windows, centreline input" \
  "${COMMON[@]}" --set 'sweep.dampers=["c11","c12","c21","c22"]'
# A fleet: every vehicle its own system (primary dampers, secondary stiffness, payload), cross-level.
compare_sweep "fleet" "$REALS vehicles (own primary dampers, secondary stiffness, payload), cross-level ratio 0.35, c11/c22 faults" \
  "${COMMON[@]}" --set 'sweep.dampers=["c11","c22"]' --set "fleet.vehicles=$REALS" \
  --set 'fleet.primary_damping={dist="lognormal", median=1.0, cv=0.1}' \
  --set 'fleet.secondary_stiffness={dist="uniform", min=0.95, max=1.05}' \
  --set 'fleet.payload_kg={dist="uniform", min=0, max=6400}' --set track.cross_level_ratio=0.35
{
  echo "## GPU vs CPU sweeps"
  echo
  cat "$TABLE"
  echo
} >> "$REPORT"
rm -f "$TABLE"

echo "== GPU kernel bench ($RUNS runs)" | tee -a "$LOG"
if "$BIN" bench --backend gpu --gpu-only --runs "$RUNS" --out "$OUT_DIR/bench_gpu.md" >>"$LOG" 2>&1; then
  cat "$OUT_DIR/bench_gpu.md" >> "$REPORT"
else
  status=1
  { echo "bench failed:"; echo '```'; tail -20 "$LOG"; echo '```'; } >> "$REPORT"
fi
cat "$REPORT"
exit $status
