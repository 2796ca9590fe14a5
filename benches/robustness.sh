#!/usr/bin/env bash
# The headline under the uncertain model choices: the default study's sweep and held-out
# analysis (`sweep` + `roc`, the explorer left out) recomputed with one choice changed at a time —
# the cross-level ratio fixed at 0.15 / 0.275 / 0.45 / 0.69 (the measured means identify
# 0.20–0.35; the literature's ORE B176 amplitude is 0.69), J_bφ fixed low (1,200 kg m²) or high
# (2,600 kg m²), the secondary dampers' roll damping halved (2b_d = 2/√2 m), fixed line
# amplitudes instead of a Gaussian track, and no drift between sections — each at the
# committed size, the smallest detectable loss per damper in both modes with its interval.
#
#   benches/robustness.sh [OUT_DIR]        (default: results/bench; about 1–2 min per variant
#                                           on an idle 2-core machine)
#   RENDER_ONLY=1 benches/robustness.sh    (rewrites robustness.md from robustness.csv)
#
# A bench, not a test. Writes OUT_DIR/robustness.md and OUT_DIR/robustness.csv.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-results/bench}"
BIN="${RAILFAULT_BIN:-target/release/railfault}"
[ -x "$BIN" ] || cargo build --release
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$OUT_DIR"
variants=(
  "as committed|"
  "cross-level 0.15|--set sweep.cross_level_ratio=0.15 --set track.cross_level_ratio=0.15"
  "cross-level 0.275|--set sweep.cross_level_ratio=0.275"
  "cross-level 0.45|--set sweep.cross_level_ratio=0.45 --set track.cross_level_ratio=0.45"
  "cross-level 0.69|--set sweep.cross_level_ratio=0.69 --set track.cross_level_ratio=0.69"
  "J_bφ 1200 kg m²|--set fleet.bogie_roll_inertia=0.706"
  "J_bφ 2600 kg m²|--set fleet.bogie_roll_inertia=1.53"
  "secondary roll damping halved|--set vehicle.secondary_damper_lateral_base=1.4142"
  "fixed amplitudes|--set track.amplitudes=\"fixed\""
  "no drift|--set sensors.gain_drift=0 --set sweep.common_damping=1"
)
if [ -z "${RENDER_ONLY:-}" ]; then
csv="variant,mode,damper,feature,pfa,pfa_lo,pfa_hi,min_loss,min_loss_lo,min_loss_hi,seconds"$'\n'
t0=$(date +%s)
for i in "${!variants[@]}"; do
  name="${variants[$i]%%|*}"
  sets="${variants[$i]#*|}"
  s0=$(date +%s)
  # shellcheck disable=SC2086
  eval "\"$BIN\" sweep --quiet --backend cpu --scenario src/scenario/study.toml --out \"$WORK/s$i\" $sets"
  "$BIN" roc --runs "$WORK/s$i/runs.csv" --out "$WORK/r$i" 2> "$WORK/r$i.log"
  s1=$(date +%s)
  csv+=$(python3 - "$WORK/r$i/heldout.csv" "$name" $((s1 - s0)) <<'PY'
import csv, sys
path, name, secs = sys.argv[1], sys.argv[2], sys.argv[3]
seen = set()
out = csv.writer(sys.stdout, lineterminator="\n")
for r in csv.DictReader(open(path)):
    key = (r["mode"], r["damper"])
    if key in seen:
        continue
    seen.add(key)
    out.writerow([name, r["mode"], r["damper"], r["feature"], r["pfa"], r["pfa_lo"], r["pfa_hi"],
                  r["min_loss"], r["min_loss_lo"], r["min_loss_hi"], secs])
PY
)$'\n'
done
t1=$(date +%s)
printf "%s" "$csv" > "$OUT_DIR/robustness.csv"
fi
python3 - "$OUT_DIR/robustness.csv" > "$OUT_DIR/robustness.md" <<'PY'
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
seconds = {}
for r in rows:
    seconds[r["variant"]] = int(r["seconds"])
def pct(x):
    return "not reached" if not math.isfinite(x) or x > 1 else f"{100 * x:.0f} %"
def loss(r):
    f = lambda k: float(r[k])
    return f"{pct(f('min_loss'))} [{pct(f('min_loss_lo'))}, {pct(f('min_loss_hi'))}]"
variants = list(dict.fromkeys(r["variant"] for r in rows))
dampers = list(dict.fromkeys(r["damper"] for r in rows))
print("# The headline under the uncertain model choices\n")
print("`benches/robustness.sh` (sweep + roc of the default study with one choice changed; the")
print("explorer left out). Smallest detectable loss at Pd 90 % and the stated 5 % false-alarm")
print("rate, held out, with its 95 % cluster-bootstrap interval; the held-out false-alarm rate of")
print("the four detectors (mean) beside. Each row is one sweep + roc at the committed size (5,376")
print(f"runs); two cores, {sum(seconds.values())} s in all (under load from other builds).\n")
for mode in ("baseline", "fleet"):
    print(f"## {mode} mode\n")
    print("| variant | " + " | ".join(dampers) + " | Pfa (mean of dampers) |")
    print("|---|" + "---|" * (len(dampers) + 1))
    for v in variants:
        sel = {r["damper"]: r for r in rows if r["variant"] == v and r["mode"] == mode}
        pfa = [float(sel[d]["pfa"]) for d in dampers if d in sel]
        cells = [loss(sel[d]) if d in sel else "–" for d in dampers]
        print(f"| {v} | " + " | ".join(cells) + f" | {100 * sum(pfa) / max(len(pfa), 1):.1f} % |")
    print()
PY
echo "wrote $OUT_DIR/robustness.md"
