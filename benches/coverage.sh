#!/usr/bin/env bash
# Coverage of the held-out intervals: do they contain the true value as often as they claim?
#
#   benches/coverage.sh [OUT_DIR]          (default: results/bench)
#
# Runs N_STUDIES (default 50) independent studies of the default (realistic) scenario at the
# committed study's size in vehicles — other seeds, SMALL_VEHICLES vehicles (default 32: 16
# training, 16 held out) × SMALL_SECTIONS sections (default 4) — and one large "truth" sweep of
# new vehicles (TRUTH_VEHICLES, default 64, × 8 sections). Each study fits its detectors (roc →
# detector.json, both monitoring modes) and states, with 95 % intervals, the monitor's held-out
# false-alarm rate, each detector's and the monitor's Pd per damper and loss, and each detector's
# smallest detectable loss. The truth is that same detector applied to the large sweep (`railfault
# detect`): its rates on vehicles no choice was made on, and its smallest loss from the same probit
# fit of Pd against loss on every row of the truth sweep. The table counts how often the truth fell
# inside the interval, with a one-sided 95 % Clopper–Pearson lower bound on each coverage, the mean
# interval width, and the calibrated thresholds' achieved false-alarm rates on the truth sweep
# against the target. The intervals are for the procedure (fit, calibrate, evaluate at this
# size), so the truth is the fitted detector's value on new vehicles. A bench, not a test (tens of
# minutes on two cores). Needs python3 with numpy and scipy. Writes OUT_DIR/coverage.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-results/bench}"
N_STUDIES="${N_STUDIES:-50}"
SMALL_VEHICLES="${SMALL_VEHICLES:-32}"
SMALL_SECTIONS="${SMALL_SECTIONS:-4}"
TRUTH_VEHICLES="${TRUTH_VEHICLES:-64}"
BIN="${RAILFAULT_BIN:-target/release/railfault}"
[ -x "$BIN" ] || cargo build --release
WORK="${COVERAGE_WORK:-$(mktemp -d)}"
mkdir -p "$WORK" "$OUT_DIR"
[ -n "${COVERAGE_WORK:-}" ] || trap 'rm -rf "$WORK"' EXIT
SC=src/scenario/study.toml
t0=$(date +%s)
grep -q '"complete": true' "$WORK/truth/manifest.json" 2>/dev/null || "$BIN" sweep --quiet --backend cpu --scenario "$SC" \
  --out "$WORK/truth" --resume --set sweep.seed=900001 --set fleet.vehicles="$TRUTH_VEHICLES" \
  --set sweep.realizations=$((TRUTH_VEHICLES * 8))
for i in $(seq 1 "$N_STUDIES"); do
  [ -f "$WORK/d$i-baseline/transfer.csv" ] && continue
  rm -rf "$WORK/s$i" "$WORK/a$i"
  "$BIN" sweep --quiet --backend cpu --scenario "$SC" --out "$WORK/s$i" \
    --set sweep.seed=$((1000 + i)) --set fleet.vehicles="$SMALL_VEHICLES" \
    --set sweep.realizations=$((SMALL_VEHICLES * SMALL_SECTIONS))
  "$BIN" roc --runs "$WORK/s$i/runs.csv" --out "$WORK/a$i" > /dev/null 2>&1
  rm -rf "$WORK/s$i"
  for mode in fleet baseline; do
    rm -rf "$WORK/d$i-$mode"
    "$BIN" detect --detector "$WORK/a$i/detector.json" --runs "$WORK/truth/runs.csv" \
      --out "$WORK/d$i-$mode" --mode "$mode" > /dev/null 2>&1
  done
done
t1=$(date +%s)
python3 - "$WORK" "$N_STUDIES" "$OUT_DIR/coverage.md" "$SMALL_VEHICLES" "$SMALL_SECTIONS" \
  "$TRUTH_VEHICLES" "$((t1 - t0))" <<'EOF'
import csv, sys, math
import numpy as np
from scipy import stats, optimize
work, n, out, sv, ss, tv, secs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6], sys.argv[7]
def rows(p):
    with open(p) as f:
        return list(csv.DictReader(f))
stats_ = {}
def count(key, lo, hi, truth):
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(truth) or math.isinf(truth)):
        return
    inside = lo <= truth <= hi if math.isfinite(truth) else math.isinf(hi)
    c = stats_.setdefault(key, [0, 0, 0.0, 0])
    c[0] += inside; c[1] += 1
    if math.isfinite(hi - lo):
        c[2] += hi - lo; c[3] += 1
def probit_crossing(x, y, w, target=0.9):
    """The 0.9 crossing of the binomial ML probit Pd = Φ(a + b r), b ≥ 0 (the study's curve)."""
    x, y, w = map(np.asarray, (x, y, w))
    def nll(p):
        a, b = p[0], math.exp(p[1])
        q = np.clip(stats.norm.cdf(a + b * x), 1e-12, 1 - 1e-12)
        return -np.sum(w * (y * np.log(q) + (1 - y) * np.log(1 - q)))
    best = min((optimize.minimize(nll, [a0, b0], method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-10, "maxiter": 4000})
                for a0 in (-2.0, 0.0) for b0 in (-3.0, 1.0)), key=lambda r: r.fun)
    a, b = best.x[0], math.exp(best.x[1])
    z = stats.norm.ppf(target)
    if a >= z:
        return 0.0
    r = (z - a) / b
    return r if r <= x.max() + 1e-12 else math.inf
truth_rows = {}
for r in rows(f"{work}/truth/runs.csv"):
    truth_rows[(r["config"], r["realization"], r["window"])] = [float(r[c]) for c in ("c11", "c12", "c21", "c22")]
names = ("c11", "c12", "c21", "c22")
achieved = {"fleet": [], "baseline": []}
for i in range(1, n + 1):
    mon = {r["mode"]: r for r in rows(f"{work}/a{i}/heldout_monitor.csv")}
    held = rows(f"{work}/a{i}/heldout.csv")
    for mode in ("fleet", "baseline"):
        ach = {r["label"]: r for r in rows(f"{work}/d{i}-{mode}/achieved.csv")}
        m = mon[mode]
        truth_pfa = float(ach["healthy"]["monitor_alarm_rate"])
        achieved[mode].append(truth_pfa)
        count((mode, "monitor false-alarm rate"), m["monitor_pfa_lo"], m["monitor_pfa_hi"], truth_pfa)
        alarms = rows(f"{work}/d{i}-{mode}/alarms.csv")
        seen = set()
        for r in held:
            if r["mode"] != mode:
                continue
            label = f'{r["damper"]}={1 - float(r["reduction"]):.2f}'
            if label in ach:
                count((mode, "monitor Pd per damper and loss"), r["monitor_pd_lo"],
                      r["monitor_pd_hi"], float(ach[label]["monitor_alarm_rate"]))
            if r["damper"] in seen:
                continue
            seen.add(r["damper"])
            d = names.index(r["damper"])
            # The detector alone on every truth row of healthy or this damper's faults.
            xs, ys, pfa_n, pfa_a = [], [], 0, 0
            lvl = {}
            for a in alarms:
                v = a.get(f"alarm_{r['damper']}", "")
                if v == "":
                    continue
                f = truth_rows[(a["config"], a["realization"], a["window"])]
                reduced = [k for k in range(4) if f[k] < 1.0]
                if reduced == []:
                    pfa_n += 1; pfa_a += int(v)
                elif reduced == [d]:
                    xs.append(1.0 - f[d]); ys.append(float(v))
            xs = [0.0] + xs; ys = [pfa_a / max(pfa_n, 1)] + ys
            ws = [float(pfa_n)] + [1.0] * (len(xs) - 1)
            count((mode, "detector false-alarm rate per damper"), r["pfa_lo"], r["pfa_hi"], pfa_a / max(pfa_n, 1))
            count((mode, "detector smallest detectable loss per damper"), r["min_loss_lo"],
                  r["min_loss_hi"], probit_crossing(xs, ys, ws))
        for r in held:
            if r["mode"] != mode:
                continue
            label = f'{r["damper"]}={1 - float(r["reduction"]):.2f}'
            d = names.index(r["damper"])
            hits = [float(a[f"alarm_{r['damper']}"]) for a in alarms
                    if a.get(f"alarm_{r['damper']}", "") != ""
                    and truth_rows[(a["config"], a["realization"], a["window"])][d] == 1 - float(r["reduction"])
                    and sum(1 for k in range(4) if truth_rows[(a["config"], a["realization"], a["window"])][k] < 1) == 1]
            if hits:
                count((mode, "detector Pd per damper and loss"), r["pd_lo"], r["pd_hi"], sum(hits) / len(hits))
def cp_lower(k, m, conf=0.95):
    return 0.0 if k == 0 else stats.beta.ppf(1 - conf, k, m - k + 1)
with open(out, "w") as f:
    f.write("# Coverage of the held-out 95 % intervals, and the calibrated false-alarm rates on new vehicles\n\n")
    f.write(f"{n} independent studies of the default scenario at the committed study's size in vehicles "
            f"(seeds 1001–{1000 + n}; {sv} vehicles — {int(sv) // 2} training, {int(sv) // 2} held out — × {ss} track "
            f"sections each, the study's configurations with its drawn losses), each interval checked against the "
            f"same detector applied to a large independent sweep ({tv} new vehicles × 8 sections). The intervals "
            f"are for the procedure (fit, calibrate, evaluate at this size): the truth is the fitted detector's "
            f"value on vehicles no choice was made on. Produced by `benches/coverage.sh` in {secs} s on this "
            f"machine (2 cores).\n\n")
    f.write("| mode | statistic | checks | truth inside | coverage | 95 % Clopper–Pearson lower bound | mean interval width |\n|---|---|---:|---:|---:|---:|---:|\n")
    for (mode, stat), (inside, total, width, finite) in sorted(stats_.items()):
        w = f"{width / finite:.3f}" if finite else "–"
        if finite < total:
            w += f" ({total - finite} open-ended: not reached)"
        f.write(f"| {mode} | {stat} | {total} | {inside} | {100 * inside / total:.0f} % | "
                f"{100 * cp_lower(inside, total):.0f} % | {w} |\n")
    f.write("\nThe checks of one study are correlated (they share its vehicles), so the per-damper and "
            "per-loss rows' counts overstate their precision; the monitor's false-alarm row is one check per study.\n\n")
    f.write("## The calibrated monitor on new vehicles\n\n")
    f.write("Each study's detector.json applied to the truth sweep's healthy rows (64 new vehicles × 8 sections), target 5 %:\n\n")
    f.write("| mode | studies | mean achieved false-alarm rate | largest | share of studies at or below 5 % |\n|---|---:|---:|---:|---:|\n")
    for mode, v in achieved.items():
        v = np.array(v)
        f.write(f"| {mode} | {len(v)} | {100 * v.mean():.1f} % | {100 * v.max():.1f} % | {100 * np.mean(v <= 0.05):.0f} % |\n")
print(open(out).read())
EOF
