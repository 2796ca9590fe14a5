#!/bin/sh
# Peak RSS of `railfault roc` against table rows (results/bench/roc_memory.md).
# Synthetic 14-point 20-DOF tables (healthy + 20 single-damper configurations, 8 windows per
# run, ~144 bytes a row); the reader's own share is measured on healthy-only tables, which roc
# reads whole and then refuses (no faulty rows) before any analysis.
# Usage: results/bench/roc_memory.sh [path/to/railfault]
set -e
BIN=${1:-target/release/railfault}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
gen() { # configs realizations windows > table
python3 - "$@" <<'PY'
import sys, random
configs, reals, windows = map(int, sys.argv[1:4])
pts = ["B11","B21","Bw11","Bw21","B12","B22","Bw12","Bw22","B3","B4","Bw3","Bw4","C1","C2"]
random.seed(1)
w = sys.stdout.write
w("config,realization,vehicle,window,c11,c12,c21,c22,sigma_mm,speed_kmh,payload_kg," + ",".join(pts) + "\n")
damp = [[1, 1, 1, 1]]
for d in range(4):
    for r in (0.25, 0.5, 0.75, 1.0, 0.1):
        a = [1, 1, 1, 1]; a[d] = round(1 - r, 2); damp.append(a)
for c, a in enumerate(damp[:configs]):
    for r in range(reals):
        sig = 1.5 + 0.1 * ((r * 7919) % 13) / 13
        for win in range(windows):
            vals = []
            for i in range(len(pts)):
                base = sig * (1 + 0.05 * i)
                if i < 4 and a[i] < 1: base *= 1 + 0.3 * (1 - a[i])
                vals.append("%.6g" % (base * (1 + 0.05 * random.gauss(0, 1))))
            w("%d,%d,%d,%d,%g,%g,%g,%g,%.4f,137,0,%s\n" % (c, r, r % 32, win, *a, sig, ",".join(vals)))
PY
}
measure() { # configs realizations
  gen "$1" "$2" 8 > "$W/t.csv"
  rows=$(($(wc -l < "$W/t.csv") - 1))
  rm -rf "$W/out"
  /usr/bin/time -f "%M %e" -o "$W/m" "$BIN" roc --runs "$W/t.csv" --out "$W/out" >/dev/null 2>&1 || true
  echo "$rows $(stat -c %s "$W/t.csv") $(cat "$W/m" | tail -1)"
}
echo "# roc: rows bytes peak_rss_kib seconds"
for r in 64 128 256 512; do measure 21 $r; done
echo "# reader only (healthy-only table): rows bytes peak_rss_kib seconds"
for r in 8192 32768 131072; do measure 1 $r; done
