#!/usr/bin/env bash
# Coverage of the held-out intervals: do they contain the true value as often as they claim?
#
#   benches/coverage.sh [OUT_DIR]          (default: results/bench)
#
# Runs N_STUDIES (default 20) independent small studies of the default (realistic) scenario —
# other seeds, SMALL_VEHICLES vehicles (default 16) × SMALL_SECTIONS sections (default 4) — and
# one large "truth" sweep of new vehicles (TRUTH_VEHICLES, default 64, × 8 sections). Each small
# study fits its detectors (roc → detector.json, both monitoring modes) and states the monitor's
# held-out false-alarm rate and Pd per damper and loss with 95 % intervals (heldout_monitor.csv,
# heldout.csv). The truth is that same detector applied to the large sweep (`railfault detect`):
# its false-alarm rate and Pd on a population of vehicles no choice was made on. The table counts
# how often the truth fell inside the small study's interval. A bench, not a test (it takes
# several minutes on two cores). Needs python3. Writes OUT_DIR/coverage.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-results/bench}"
N_STUDIES="${N_STUDIES:-20}"
SMALL_VEHICLES="${SMALL_VEHICLES:-16}"
SMALL_SECTIONS="${SMALL_SECTIONS:-4}"
TRUTH_VEHICLES="${TRUTH_VEHICLES:-64}"
BIN="${RAILFAULT_BIN:-target/release/railfault}"
[ -x "$BIN" ] || cargo build --release
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$OUT_DIR"
SC=src/scenario/study.toml
t0=$(date +%s)
"$BIN" sweep --quiet --backend cpu --scenario "$SC" --out "$WORK/truth" \
  --set sweep.seed=900001 --set fleet.vehicles="$TRUTH_VEHICLES" \
  --set sweep.realizations=$((TRUTH_VEHICLES * 8))
for i in $(seq 1 "$N_STUDIES"); do
  "$BIN" sweep --quiet --backend cpu --scenario "$SC" --out "$WORK/s$i" \
    --set sweep.seed=$((1000 + i)) --set fleet.vehicles="$SMALL_VEHICLES" \
    --set sweep.realizations=$((SMALL_VEHICLES * SMALL_SECTIONS))
  "$BIN" roc --runs "$WORK/s$i/runs.csv" --out "$WORK/a$i" > /dev/null 2>&1
  for mode in fleet baseline; do
    "$BIN" detect --detector "$WORK/a$i/detector.json" --runs "$WORK/truth/runs.csv" \
      --out "$WORK/d$i-$mode" --mode "$mode" > /dev/null 2>&1
  done
done
t1=$(date +%s)
python3 - "$WORK" "$N_STUDIES" "$OUT_DIR/coverage.md" "$SMALL_VEHICLES" "$SMALL_SECTIONS" \
  "$TRUTH_VEHICLES" "$((t1 - t0))" <<'EOF'
import csv, sys
work, n, out, sv, ss, tv, secs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5], sys.argv[6], sys.argv[7]
def rows(p):
    with open(p) as f:
        return list(csv.DictReader(f))
stats = {}
def count(key, lo, hi, truth):
    inside = float(lo) <= truth <= float(hi)
    c = stats.setdefault(key, [0, 0, 0.0, 0])
    c[0] += inside; c[1] += 1
    if float(hi) - float(lo) < float("inf"):
        c[2] += float(hi) - float(lo); c[3] += 1
for i in range(1, n + 1):
    mon = {r["mode"]: r for r in rows(f"{work}/a{i}/heldout_monitor.csv")}
    held = rows(f"{work}/a{i}/heldout.csv")
    for mode in ("fleet", "baseline"):
        ach = {r["label"]: r for r in rows(f"{work}/d{i}-{mode}/achieved.csv")}
        m = mon[mode]
        count((mode, "monitor false-alarm rate"), m["monitor_pfa_lo"], m["monitor_pfa_hi"],
              float(ach["healthy"]["monitor_alarm_rate"]))
        for r in held:
            if r["mode"] != mode:
                continue
            label = f'{r["damper"]}={1 - float(r["reduction"]):.2f}'
            if label in ach:
                count((mode, "monitor Pd per damper and loss"), r["monitor_pd_lo"],
                      r["monitor_pd_hi"], float(ach[label]["monitor_alarm_rate"]))
# The truth of a detector's smallest detectable loss: the same weighted isotonic curve (blocks
# as knots at their mean loss, linear between them), fitted here independently to that
# detector's alarms on every row of the large sweep (healthy rows at loss 0).
truth_rows = {}
for r in rows(f"{work}/truth/runs.csv"):
    truth_rows[(r["config"], r["realization"], r["window"])] = [float(r[c]) for c in ("c11", "c12", "c21", "c22")]
def crossing(obs, target):
    obs.sort()
    blocks = []  # [sum w x, sum w y, sum w]
    for x, y in obs:
        if blocks and blocks[-1][3] == x:
            b = blocks[-1]; b[0] += x; b[1] += y; b[2] += 1
        else:
            blocks.append([x, y, 1.0, x])
        while len(blocks) > 1 and blocks[-2][1] / blocks[-2][2] > blocks[-1][1] / blocks[-1][2]:
            b = blocks.pop(); a = blocks[-1]
            a[0] += b[0]; a[1] += b[1]; a[2] += b[2]; a[3] = b[3]
    knots = [(b[0] / b[2], b[1] / b[2]) for b in blocks]
    for k, (x1, y1) in enumerate(knots):
        if y1 >= target:
            if k == 0:
                return x1
            x0, y0 = knots[k - 1]
            return x0 if y1 <= y0 else x0 + (target - y0) / (y1 - y0) * (x1 - x0)
    return float("inf")
names = ("c11", "c12", "c21", "c22")
for i in range(1, n + 1):
    held = rows(f"{work}/a{i}/heldout.csv")
    for mode in ("fleet", "baseline"):
        alarms = rows(f"{work}/d{i}-{mode}/alarms.csv")
        seen = set()
        for r in held:
            if r["mode"] != mode or r["damper"] in seen:
                continue
            seen.add(r["damper"])
            d = names.index(r["damper"])
            obs = []
            for a in alarms:
                if a.get(f"alarm_{r['damper']}", "") == "":
                    continue
                f = truth_rows[(a["config"], a["realization"], a["window"])]
                reduced = [k for k in range(4) if f[k] < 1.0]
                if reduced == [] or reduced == [d]:
                    obs.append((1.0 - f[d], float(a[f"alarm_{r['damper']}"])))
            target = 0.9  # the study's Pd target
            count((mode, "detector smallest detectable loss per damper"), r["min_loss_lo"],
                  r["min_loss_hi"], crossing(obs, target))
with open(out, "w") as f:
    f.write("# Coverage of the held-out 95 % intervals\n\n")
    f.write(f"{n} independent small studies of the default scenario (seeds 1001–{1000 + n}; "
            f"{sv} vehicles × {ss} track sections each, the study's configurations with its drawn losses), each interval checked "
            f"against the same detector applied to a large independent sweep ({tv} new vehicles × 8 "
            f"sections). Produced by `benches/coverage.sh` in {secs} s on this machine.\n\n")
    f.write("| mode | statistic | checks | truth inside | coverage | mean interval width |\n|---|---|---:|---:|---:|---:|\n")
    for (mode, stat), (inside, total, width, finite) in sorted(stats.items()):
        w = f"{width / finite:.3f}" if finite else "–"
        if finite < total:
            w += f" ({total - finite} open-ended: not reached)"
        f.write(f"| {mode} | {stat} | {total} | {inside} | {100 * inside / total:.0f} % | {w} |\n")
    f.write("\nThe checks of one study are correlated (they share its vehicles), so the Pd row's "
            "count overstates its precision; the false-alarm row is one check per study.\n")
print(open(out).read())
EOF
