#!/usr/bin/env bash
# The GPU check: on a machine with a hardware GPU and no network or cargo, from the bundle that
# benches/gpu_bundle.sh prepares (docs/engines.md, "Measuring"):
#
#   gpu_check.sh [BIN]          BIN: the prebuilt, stripped binary (default $RAILFAULT_BIN,
#                               else ./railfault beside this script); a libvulkan.so.1 beside it
#                               is used when the machine has no Vulkan loader.
#   OUT=dir                     the report folder (default ./gpu_check_out): gpu_check.md,
#                               written stage by stage, and gpu_check.log.
#
# Stages, each under its own `timeout`:
#   preflight  (seconds) the binary runs (glibc), nvidia-smi, the Vulkan ICD files, the loader,
#              the adapters the binary sees; stops (exit 3) saying "no hardware GPU" when none.
#   sweeps     the same sweeps on `--backend gpu` and `--backend cpu`, every row of runs.csv
#              (keys exactly, points and features within 1e-3) and of covariance.csv (within
#              2e-3 of √(C_ii C_jj)) compared: shared systems, and a fleet with cross-level input.
#   bench      `bench --backend gpu --gpu-only`: the kernel table, end to end and kernel only.
#   ab         the kernel table again under each toggle (trusted shaders, 16 lanes, fixed
#              2048-step chunks instead of paced ones) at fewer runs, against the same baseline.
# Knobs: RAILFAULT_CHECK_STAGES (default "sweeps bench ab"), RAILFAULT_CHECK_REALIZATIONS (64),
# RAILFAULT_BENCH_RUNS (32768), RAILFAULT_AB_RUNS (8192), RAILFAULT_CHECK_TIMEOUT_S (per stage
# step, 300); RAILFAULT_CHECK_SOFTWARE=1 rehearses the stages on a software adapter (whose loop
# budget the fixed 2048-step A/B row exceeds: that row fails there). Exit: 0 all passed, 1 a
# check failed or timed out, 3 no hardware GPU (or the binary cannot run here).
set -uo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
BIN="${1:-${RAILFAULT_BIN:-$HERE/railfault}}"
OUT="${OUT:-./gpu_check_out}"
STAGES="${RAILFAULT_CHECK_STAGES:-sweeps bench ab}"
REALS="${RAILFAULT_CHECK_REALIZATIONS:-64}"
RUNS="${RAILFAULT_BENCH_RUNS:-32768}"
AB_RUNS="${RAILFAULT_AB_RUNS:-8192}"
STEP_S="${RAILFAULT_CHECK_TIMEOUT_S:-300}"
mkdir -p "$OUT"
REPORT="$OUT/gpu_check.md"
LOG="$OUT/gpu_check.log"
: > "$LOG"
status=0
T0=$(date +%s.%N)
elapsed() { awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f s", b - a }'; }
say() { echo "$*" | tee -a "$REPORT"; }
log() { echo "== $* ($(elapsed))" | tee -a "$LOG"; }

{
  echo "# railfault GPU check"
  echo
  echo "Date: $(date -u +%Y-%m-%dT%H:%MZ). Host: $(hostname 2>/dev/null || echo unknown)."
  echo "CPU: $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2 | xargs) ($(nproc) threads)."
  [ -f "$(dirname "$BIN")/BUILD" ] && sed 's/^/Binary /; s/$/./' "$(dirname "$BIN")/BUILD"
  echo
  echo "## Preflight"
  echo
} > "$REPORT"

# ---- preflight: seconds, and a clear stop.
log preflight
stop() { say ""; say "STOP: $*"; say "(preflight took $(elapsed))"; exit 3; }
[ -x "$BIN" ] || stop "no executable binary at $BIN (pass it as the argument or RAILFAULT_BIN; benches/gpu_bundle.sh makes one)"
say "- binary: $BIN ($(du -h "$BIN" | cut -f1))"
have_glibc="$(getconf GNU_LIBC_VERSION 2>/dev/null | awk '{ print $2 }')"
need_glibc="$(cat "$(dirname "$BIN")/GLIBC_REQUIRED" 2>/dev/null || grep -ao 'GLIBC_2\.[0-9]*' "$BIN" | sort -uV | tail -1 | sed 's/GLIBC_//')"
say "- glibc: ${have_glibc:-unknown} here, the binary needs >= ${need_glibc:-unknown}"
if [ -n "$have_glibc" ] && [ -n "$need_glibc" ] && \
   [ "$(printf '%s\n%s\n' "$need_glibc" "$have_glibc" | sort -V | head -1)" != "$need_glibc" ]; then
  stop "glibc $have_glibc is older than the $need_glibc the binary was built against: build the bundle on an older distribution"
fi
if command -v nvidia-smi >/dev/null 2>&1; then
  smi="$(timeout 15 nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>&1 | head -4)"
  say "- nvidia-smi: ${smi:-no output}"
else
  say "- nvidia-smi: not found (no NVIDIA driver, or not on PATH)"
fi
icds=""
for d in /usr/share/vulkan/icd.d /etc/vulkan/icd.d /usr/local/share/vulkan/icd.d; do
  for f in "$d"/*.json; do [ -e "$f" ] && icds="$icds $f"; done
done
for f in ${VK_ICD_FILENAMES:-} ${VK_DRIVER_FILES:-}; do icds="$icds ${f//:/ }"; done
say "- Vulkan ICD files:${icds:- none}"
case "$icds" in
  *nvidia*) ;;
  *) say "  (no nvidia_icd.json: NVIDIA's Vulkan driver is not installed, e.g. a CUDA-only image; install the driver's Vulkan part, libnvidia-gl)" ;;
esac
if ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
  say "- Vulkan loader: $(ldconfig -p | awk '/libvulkan\.so\.1/ { print $NF; exit }')"
elif [ -f "$(dirname "$BIN")/libvulkan.so.1" ]; then
  export LD_LIBRARY_PATH="$(cd "$(dirname "$BIN")" && pwd)${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  say "- Vulkan loader: none installed; using the bundle's $(dirname "$BIN")/libvulkan.so.1"
else
  say "- Vulkan loader: libvulkan.so.1 not found (install libvulkan1, or carry one beside the binary)"
fi
adapters="$(timeout 30 "$BIN" bench --adapters 2>>"$LOG")"
rc=$?
[ $rc -eq 0 ] || stop "the binary could not list the Vulkan adapters (exit $rc; see $LOG)"
say "- adapters the binary sees:"
echo "$adapters" | sed 's/^/  - /' | tee -a "$REPORT"
if ! echo "$adapters" | grep -q '^hardware'; then
  if [ "${RAILFAULT_CHECK_SOFTWARE:-0}" = 1 ] && echo "$adapters" | grep -q '^software'; then
    # A rehearsal of the stages on llvmpipe (CPU speed; use small RAILFAULT_* sizes).
    export RAILFAULT_ALLOW_SOFTWARE_GPU=1
    say "- REHEARSAL on a software adapter (RAILFAULT_CHECK_SOFTWARE=1): CPU speed, not GPU speed"
  else
    stop "no hardware GPU: the binary sees no hardware Vulkan adapter (only a software one, or none)"
  fi
fi
say ""
say "Preflight passed in $(elapsed)."
say ""

# ---- sweeps: GPU vs CPU, row by row.
# compare_sweep NAME DESCRIPTION SETS...: the same sweep on both engines, every row compared
# (keys exactly; every point and feature within 1e-3 relative, a feature also within 1e-6 of the
# row's largest point, the floor of a zero left-minus-right feature; every covariance.csv entry
# within 2e-3 of sqrt(C_ii C_jj)); one line of the summary table.
compare_sweep() {
  local name="$1" what="$2"; shift 2
  log "$name, GPU vs CPU"
  local dir; dir="$(mktemp -d)"
  local t0 t1 t2 line cov
  t0=$(date +%s.%N)
  timeout "$STEP_S" "$BIN" sweep --backend gpu --out "$dir/gpu" "$@" >>"$LOG" 2>&1 || status=1
  t1=$(date +%s.%N)
  timeout "$STEP_S" "$BIN" sweep --backend cpu --out "$dir/cpu" "$@" >>"$LOG" 2>&1 || status=1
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
    line="failed or timed out (see gpu_check.log) | — | — | — | — | — | —"; status=1
  fi
  echo "| $name: $what | $line |" >> "$REPORT"
  rm -rf "$dir"
}

if [[ " $STAGES " == *" sweeps "* ]]; then
  {
    echo "## GPU vs CPU sweeps"
    echo
    echo "| check | rows | worst rel. RMS diff GPU vs CPU (points, features) | values over 1e-3 | key or header mismatches | worst covariance diff (of √(C_ii C_jj)) | covariance entries over 2e-3, mismatches | wall GPU / CPU |"
    echo "|---|---:|---:|---:|---:|---:|---:|---:|"
  } >> "$REPORT"
  COMMON=(--quiet --set "sweep.realizations=$REALS" --set 'sweep.reductions=[0.5,1.0]' --set sweep.window_s=20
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
  echo >> "$REPORT"
fi

# ---- the kernel table, and the toggles' A/B.
# bench_table TITLE RUNS [VAR=VALUE...]: the GPU kernel table under the given toggles.
bench_table() {
  local title="$1" runs="$2"; shift 2
  log "bench: $title ($runs runs)"
  local file="$OUT/bench_$(echo "$title" | tr -c 'a-zA-Z0-9\n' '_').md"
  if timeout "$STEP_S" env "$@" "$BIN" bench --backend gpu --gpu-only --runs "$runs" --out "$file" >>"$LOG" 2>&1; then
    { echo "### $title"; echo; sed '1,2d' "$file"; echo; } >> "$REPORT"
  else
    status=1
    { echo "### $title: failed or timed out"; echo; echo '```'; tail -20 "$LOG"; echo '```'; echo; } >> "$REPORT"
  fi
}
if [[ " $STAGES " == *" bench "* ]]; then
  echo "## GPU kernels ($RUNS runs)" >> "$REPORT"; echo >> "$REPORT"
  bench_table "kernels" "$RUNS"
fi
if [[ " $STAGES " == *" ab "* ]]; then
  echo "## Toggles A/B ($AB_RUNS runs each)" >> "$REPORT"; echo >> "$REPORT"
  bench_table "baseline" "$AB_RUNS"
  bench_table "trusted shaders (RAILFAULT_GPU_TRUSTED=1)" "$AB_RUNS" RAILFAULT_GPU_TRUSTED=1
  bench_table "16 lanes per run (RAILFAULT_GPU_LANES=16)" "$AB_RUNS" RAILFAULT_GPU_LANES=16
  bench_table "fixed 2048-step chunks, not paced (RAILFAULT_GPU_CHUNK_STEPS=2048)" "$AB_RUNS" RAILFAULT_GPU_CHUNK_STEPS=2048
fi
say "Done in $(elapsed), status $status."
exit $status
