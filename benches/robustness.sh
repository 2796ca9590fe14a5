#!/usr/bin/env bash
# The headline under the uncertain model choices: the default study's sweep, held-out analysis
# and sensor explorer (`sweep` + `roc` + `explore`, sets of up to two at 50 replicates as `study`
# runs it) recomputed with one choice changed at a time —
# the cross-level ratio fixed at 0.15 / 0.275 / 0.45 / 0.69 (the measured means identify
# 0.20–0.35; the literature's ORE B176 amplitude is 0.69), J_bφ fixed low (1,200 kg m²) or high
# (2,600 kg m²), the secondary dampers' roll damping halved (2b_d = 2/√2 m), fixed line
# amplitudes instead of a Gaussian track, no drift between sections, round wheels (no
# eccentricity), and the paper's speed band (130–144 km/h) instead of the duty cycle — each at
# the committed size: the smallest detectable loss per damper in both modes with its interval,
# and the explorer's best sets of one and two sensors (chosen on training vehicles) with the
# dampers they reach.
#
#   benches/robustness.sh [OUT_DIR]        (default: results/bench; about 5 min per variant
#                                           on an idle 2-core machine)
#   RENDER_ONLY=1 benches/robustness.sh    (rewrites robustness.md from robustness.csv)
#   ROBUSTNESS_WORK=DIR                    (keeps each variant's outputs there and resumes)
#   ROBUSTNESS_VARIANTS="0 3 6"            (runs only these variants, by index; the others keep
#                                           their rows of the tables already in OUT_DIR)
#
# A bench, not a test. Writes OUT_DIR/robustness.md, OUT_DIR/robustness.csv (detectors) and
# OUT_DIR/robustness_sets.csv (the explorer's best sets).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-results/bench}"
BIN="${RAILFAULT_BIN:-target/release/railfault}"
[ -x "$BIN" ] || cargo build --release
WORK="${ROBUSTNESS_WORK:-$(mktemp -d)}"
mkdir -p "$WORK"
[ -n "${ROBUSTNESS_WORK:-}" ] || trap 'rm -rf "$WORK"' EXIT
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
  "round wheels (no eccentricity)|--set fleet.wheel_eccentricity_mm=0"
  "paper's speed band 130–144 km/h|--set 'sweep.speed_kmh={dist=\"uniform\",min=130.0,max=144.0}'"
)
if [ -z "${RENDER_ONLY:-}" ]; then
commit="$(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
# Each variant's sweep is deleted once analysed; its roc and explore outputs and its time stay in
# WORK, so a run with ROBUSTNESS_WORK set resumes where it stopped.
for i in ${ROBUSTNESS_VARIANTS:-${!variants[@]}}; do
  [ -f "$WORK/e$i/sensor_sets.csv" ] && [ -f "$WORK/t$i" ] && continue
  args="${variants[$i]#*|}"
  s0=$(date +%s)
  rm -rf "$WORK/s$i" "$WORK/r$i" "$WORK/e$i"
  # shellcheck disable=SC2086
  eval "\"$BIN\" sweep --quiet --backend cpu --scenario src/scenario/study.toml --out \"$WORK/s$i\" $args"
  "$BIN" roc --runs "$WORK/s$i/runs.csv" --out "$WORK/r$i" 2> "$WORK/r$i.log"
  "$BIN" explore --runs "$WORK/s$i/runs.csv" --out "$WORK/e$i" --max-sensors 2 --replicates 50 \
    2> "$WORK/e$i.log"
  rm -rf "$WORK/s$i"
  echo "$(( $(date +%s) - s0 )) $commit" > "$WORK/t$i"
done
python3 - "$WORK" "$OUT_DIR" "${variants[@]}" <<'PY'
import csv, os, sys
work, out_dir, variants = sys.argv[1], sys.argv[2], sys.argv[3:]
det_path = os.path.join(out_dir, "robustness.csv")
sets_path = os.path.join(out_dir, "robustness_sets.csv")
# A variant this pass did not run keeps its rows (and its commit) from the tables already there.
ran = {v.split("|", 1)[0] for i, v in enumerate(variants) if os.path.exists(os.path.join(work, f"t{i}"))}
def kept(path):
    if not os.path.exists(path):
        return {}
    out = {}
    for r in csv.reader(open(path)):
        if r and r[0] != "variant" and r[0] not in ran:
            out.setdefault(r[0], []).append(r)
    return out
old_det, old_sets = kept(det_path), kept(sets_path)
det = csv.writer(open(det_path, "w"), lineterminator="\n")
det.writerow(["variant", "mode", "damper", "feature", "pfa", "pfa_lo", "pfa_hi", "min_loss",
              "min_loss_lo", "min_loss_hi", "seconds", "commit"])
best = csv.writer(open(sets_path, "w"), lineterminator="\n")
best.writerow(["variant", "mode", "size", "sensors", "reached", "reached_lo", "reached_hi",
               "mean_reached_loss", "mean_reached_loss_lo", "mean_reached_loss_hi"])
for i, v in enumerate(variants):
    name = v.split("|", 1)[0]
    t = os.path.join(work, f"t{i}")
    if not os.path.exists(t):
        det.writerows(old_det.get(name, []))
        best.writerows(old_sets.get(name, []))
        continue
    secs, commit = open(t).read().split()
    seen = set()
    for r in csv.DictReader(open(os.path.join(work, f"r{i}", "heldout.csv"))):
        key = (r["mode"], r["damper"])
        if key in seen:
            continue
        seen.add(key)
        det.writerow([name, r["mode"], r["damper"], r["feature"], r["pfa"], r["pfa_lo"],
                      r["pfa_hi"], r["min_loss"], r["min_loss_lo"], r["min_loss_hi"], secs, commit])
    for r in csv.DictReader(open(os.path.join(work, f"e{i}", "sensor_sets.csv"))):
        if r["chosen"] == "true":
            best.writerow([name, r["mode"], r["size"], r["sensors"], r["reached"],
                           r["reached_lo"], r["reached_hi"], r["mean_reached_loss"],
                           r["mean_reached_loss_lo"], r["mean_reached_loss_hi"]])
PY
fi
python3 - "$OUT_DIR/robustness.csv" "$OUT_DIR/robustness_sets.csv" "${variants[@]}" \
  > "$OUT_DIR/robustness.md" <<'PY'
import csv, math, os, sys
rows = list(csv.DictReader(open(sys.argv[1])))
planned = [v.split("|", 1)[0] for v in sys.argv[3:]]
sets = list(csv.DictReader(open(sys.argv[2]))) if os.path.exists(sys.argv[2]) else []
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
print("`benches/robustness.sh` (sweep + roc + explore of the default study with one choice")
print("changed). Smallest detectable loss at Pd 90 % and the stated 5 % false-alarm")
print("rate, held out, with its 95 % cluster-bootstrap interval; the held-out false-alarm rate of")
print("the four detectors (mean) beside. Each row is one sweep + roc + explore at the committed")
commits = sorted({r.get("commit", "unknown") for r in rows})
print(f"size (5,376 runs); two cores, {sum(seconds.values())} s in all; railfault at commit")
print(f"{', '.join(commits)}.\n")
missing = [v for v in planned if v not in {r["variant"] for r in rows}]
if missing:
    print("Not run in this pass (`ROBUSTNESS_VARIANTS` chose the others; the earlier model's")
    print("figures for them are in git history): " + "; ".join(missing) + ".\n")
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
def mean_loss(r):
    f = lambda k: float(r[k])
    if f("reached") == 0:
        return "–"
    return f"{pct(f('mean_reached_loss'))} [{pct(f('mean_reached_loss_lo'))}, {pct(f('mean_reached_loss_hi'))}]"
if sets:
    print("## Which sensors to buy\n")
    print("The explorer's best set of each size (chosen on the training vehicles, scored held out),")
    print("the dampers it reaches (of 4, with the 95 % interval) and its mean smallest loss over")
    print("those. A recommendation survives a model choice where its set stays the same.\n")
    for mode in ("baseline", "fleet"):
        print(f"### {mode} mode\n")
        print("| variant | best single sensor | reached | mean loss | best pair | reached | mean loss |")
        print("|---|---|---|---|---|---|---|")
        for v in variants:
            by = {r["size"]: r for r in sets if r["variant"] == v and r["mode"] == mode}
            cells = []
            for size in ("1", "2"):
                r = by.get(size)
                if r is None:
                    cells += ["–", "–", "–"]
                    continue
                reach = f"{float(r['reached']):.0f} [{float(r['reached_lo']):.0f}, {float(r['reached_hi']):.0f}]"
                cells += [r["sensors"], reach, mean_loss(r)]
            print(f"| {v} | " + " | ".join(cells) + " |")
        print()
    for mode in ("baseline", "fleet"):
        pairs = [r["sensors"] for r in sets if r["mode"] == mode and r["size"] == "2"]
        common = max(set(pairs), key=pairs.count) if pairs else None
        if common:
            moved = [r["variant"] for r in sets if r["mode"] == mode and r["size"] == "2" and r["sensors"] != common]
            tail = "; under " + ", ".join(moved) + " another pair wins" if moved else " under every variant"
            print(f"- {mode}: the best pair is {common} in {pairs.count(common)} of {len(pairs)} variants{tail}.")
    print()
PY
echo "wrote $OUT_DIR/robustness.md"
