//! The held-out section of the study report: detectors chosen and thresholds set on training
//! units, every number measured on held-out units, with its 95 % interval; and the wording of
//! the conclusions so that they hold across the intervals.
//!
//! Must not: compute statistics (they come from [`crate::detect::HeldOut`]).

use std::fmt::Write as _;

use crate::detect::{DetectorResult, HeldOut, Interval, Mode, ModeResult};

/// "38 % [10, 68]" for a rate with its interval.
pub fn rate(x: &Interval) -> String {
    let p = |v: f64| format!("{:.0}", 100.0 * v);
    if x.value.is_nan() {
        // A rate of nothing (isolation given a detection, where none was detected).
        if x.lo.is_nan() {
            "n/a".into()
        } else {
            format!("n/a [{}, {}]", p(x.lo), p(x.hi))
        }
    } else if x.lo.is_nan() {
        format!("{} %", p(x.value))
    } else {
        format!("{} % [{}, {}]", p(x.value), p(x.lo), p(x.hi))
    }
}

/// "0.704 [0.662, 0.778]".
pub fn value(x: &Interval) -> String {
    if x.lo.is_nan() {
        format!("{:.3}", x.value)
    } else {
        format!("{:.3} [{:.3}, {:.3}]", x.value, x.lo, x.hi)
    }
}

/// A smallest detectable loss with its interval; +∞ reads "not reached".
pub fn loss(x: &Interval) -> String {
    let one = |v: f64| {
        if v.is_finite() {
            format!("{:.0} %", 100.0 * v)
        } else {
            "not reached".to_string()
        }
    };
    with_interval(x, one)
}

/// "v [lo, hi]" with each number written by `one` (the value alone without an interval).
fn with_interval(x: &Interval, one: impl Fn(f64) -> String) -> String {
    if x.lo.is_nan() {
        one(x.value)
    } else {
        format!("{} [{}, {}]", one(x.value), one(x.lo), one(x.hi))
    }
}

/// The detector's result at loss `r`, if tested.
fn at(d: &DetectorResult, r: f64) -> Option<&crate::detect::LevelResult> {
    d.levels.iter().find(|l| (l.reduction - r).abs() < 1e-9)
}

/// The smallest tested loss of any detector of a mode.
fn lowest(m: &ModeResult) -> Option<f64> {
    m.detectors
        .iter()
        .filter_map(|d| d.levels.first().map(|l| l.reduction))
        .min_by(f64::total_cmp)
}

/// Whether a held-out rate is consistent with the target: the target lies in its interval or
/// above its estimate.
fn holds(x: &Interval, target: f64) -> bool {
    x.value <= target || (x.lo.is_finite() && x.lo <= target)
}

/// One mode's headline table: per damper its detector, the held-out false-alarm rate it achieved
/// beside the target, AUC and Pd at the lowest tested loss and at 50 %, and the smallest
/// detectable loss (probit fit, its isotonic check, and the monitor's).
fn mode_table(md: &mut String, m: &ModeResult, pfa: f64, pd_target: f64) {
    let low = lowest(m).unwrap_or(0.25);
    let (l, t) = (100.0 * low, 100.0 * pd_target);
    let _ = writeln!(
        md,
        "| damper | detector (chosen on training units) | held-out Pfa (target {:.0} %) | AUC at {l:.0} % | Pd at {l:.0} % | Pd at 50 % | smallest loss with Pd ≥ {t:.0} % | isotonic check | in the monitor |\n|---|---|---|---|---|---|---|---|---|",
        100.0 * pfa
    );
    for d in &m.detectors {
        let cell = |r: f64, f: &dyn Fn(&crate::detect::LevelResult) -> String| {
            at(d, r).map(f).unwrap_or_else(|| "–".into())
        };
        let _ = writeln!(
            md,
            "| {} | {}{} | {} | {} | {} | {} | {} | {} | {} |",
            d.damper,
            d.feature,
            if d.direction < 0.0 {
                " (lower = fault)"
            } else {
                ""
            },
            rate(&d.pfa),
            cell(low, &|l| value(&l.auc)),
            cell(low, &|l| rate(&l.pd)),
            cell(0.5, &|l| rate(&l.pd)),
            loss(&d.min_loss),
            loss(&d.min_loss_isotonic),
            loss(&d.monitor_min_loss)
        );
    }
}

/// What an engineer can conclude from one mode, worded to hold across the intervals.
fn conclusions(m: &ModeResult, pfa: f64, pd_target: f64) -> Vec<String> {
    let mut out = Vec::new();
    for d in &m.detectors {
        let ml = &d.min_loss;
        let s = if ml.hi.is_finite() {
            format!(
                "{}: a loss of {} is detected with Pd ≥ {:.0} % even at the pessimistic end of its \
                 interval, at a held-out false-alarm rate of {}",
                d.damper,
                loss(&Interval { value: ml.hi, lo: f64::NAN, hi: f64::NAN }),
                100.0 * pd_target,
                rate(&d.pfa)
            )
        } else if ml.value.is_finite() {
            format!(
                "{}: Pd ≥ {:.0} % is estimated from {} loss, but the interval includes \"not reached\" within the tested range",
                d.damper,
                100.0 * pd_target,
                loss(&Interval { value: ml.value, lo: f64::NAN, hi: f64::NAN })
            )
        } else {
            format!(
                "{}: Pd {:.0} % is not reached within the tested losses",
                d.damper,
                100.0 * pd_target
            )
        };
        out.push(s);
        let (p, i) = (d.min_loss.value, d.min_loss_isotonic.value);
        if p.is_finite() != i.is_finite() || (p.is_finite() && (p - i).abs() > 0.1) {
            out.push(format!(
                "{}: the probit and isotonic fits of Pd against loss cross the target at {} and \
                 {} — the curve's shape is uncertain there",
                d.damper,
                loss(&Interval {
                    value: p,
                    lo: f64::NAN,
                    hi: f64::NAN
                }),
                loss(&Interval {
                    value: i,
                    lo: f64::NAN,
                    hi: f64::NAN
                })
            ));
        }
        if !holds(&d.pfa, pfa) {
            out.push(format!(
                "{}: its held-out false-alarm rate {} exceeds the target {:.0} %",
                d.damper,
                rate(&d.pfa),
                100.0 * pfa
            ));
        }
    }
    out
}

/// A table header: the leading columns, then a smallest-loss column per damper.
fn loss_header(md: &mut String, lead: &[&str], dampers: &[String]) {
    let cols: Vec<String> = lead
        .iter()
        .map(|c| c.to_string())
        .chain(dampers.iter().map(|n| format!("smallest loss {n}")))
        .collect();
    let _ = writeln!(
        md,
        "| {} |\n|{}",
        cols.join(" | "),
        "---|".repeat(cols.len())
    );
}

/// The aggregation table of a mode: per N, the monitor's held-out false-alarm rate and each
/// damper's smallest detectable loss.
fn aggregation_table(md: &mut String, m: &ModeResult) {
    let Some(first) = m.aggregation.first() else {
        return;
    };
    let names: Vec<String> = first.dampers.iter().map(|d| d.damper.to_string()).collect();
    loss_header(
        md,
        &[
            "windows per decision",
            "held-out healthy decisions",
            "monitor Pfa",
        ],
        &names,
    );
    for a in &m.aggregation {
        let cells: Vec<String> = a.dampers.iter().map(|d| loss(&d.min_loss)).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            a.windows,
            a.decisions,
            rate(&a.monitor_pfa),
            cells.join(" | ")
        );
    }
}

/// The history table of the baseline mode.
fn history_table(md: &mut String, m: &ModeResult) {
    let Some(first) = m.history.first() else {
        return;
    };
    let names: Vec<String> = first.dampers.iter().map(|d| d.0.to_string()).collect();
    loss_header(md, &["baseline sections", "monitor Pfa"], &names);
    for h in &m.history {
        let cells: Vec<String> = h.dampers.iter().map(|d| loss(&d.2)).collect();
        let n = if h.sections == 0 {
            "all others".to_string()
        } else {
            h.sections.to_string()
        };
        let _ = writeln!(
            md,
            "| {n} | {} | {} |",
            rate(&h.monitor_pfa),
            cells.join(" | ")
        );
    }
}

/// The duty table: false alarms per vehicle per year and the delay to the first alarm.
fn duty_table(md: &mut String, m: &ModeResult, windows_per_day: f64, reduction: f64) {
    let rows = crate::detect::duty::duty(m, windows_per_day, reduction);
    let Some(first) = rows.first() else { return };
    let names: Vec<String> = first.delay_days.iter().map(|d| d.0.to_string()).collect();
    let _ = writeln!(
        md,
        "| windows per decision | decisions per day | monitor false alarms per vehicle per year | {} |\n|---|---|---|{}",
        names
            .iter()
            .map(|n| format!("days to alarm, {n} at {:.0} %", 100.0 * reduction))
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(names.len())
    );
    let num = |x: &Interval| {
        with_interval(x, |v: f64| {
            if v.is_finite() {
                format!("{v:.1}")
            } else {
                "never".into()
            }
        })
    };
    for r in &rows {
        let cells: Vec<String> = r.delay_days.iter().map(|d| num(&d.1)).collect();
        let _ = writeln!(
            md,
            "| {} | {:.1} | {} | {} |",
            r.windows,
            r.decisions_per_day,
            num(&r.false_alarms_per_year),
            cells.join(" | ")
        );
    }
}

/// What the speed conditioning did.
fn speed_paragraph(md: &mut String, h: &HeldOut) {
    let s = &h.speed_slope;
    if h.options.speed == crate::detect::SpeedConditioning::None {
        let _ = writeln!(
            md,
            "Features are scored as measured (no speed conditioning).\n"
        );
        return;
    }
    if s.is_zero() {
        let _ = writeln!(
            md,
            "Speed conditioning: the speeds do not vary within {}s, so no slope was fitted.\n",
            h.unit
        );
        return;
    }
    let (lo, hi) = s
        .per_kmh
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let _ = writeln!(
        md,
        "Speed conditioning: every ln RMS is referred to {:.0} km/h by one slope per column, the \
         pooled within-{unit} least-squares slope on the training {unit}s' healthy rows (refitted \
         in every replicate); a row's baseline is then the within-{unit} regression on speed. The \
         slopes are {:+.4} to {:+.4} per km/h ({:+.1} % to {:+.1} % RMS per 10 km/h; \
         detector.json stores them).\n",
        s.reference_kmh,
        lo,
        hi,
        100.0 * ((10.0 * lo).exp() - 1.0),
        100.0 * ((10.0 * hi).exp() - 1.0),
        unit = h.unit,
    );
}

/// Writes the held-out section; `windows_per_day` is the duty the yearly rates assume.
pub fn section(md: &mut String, h: &HeldOut, windows_per_day: f64) {
    let pfa = h.options.pfa;
    let _ = writeln!(md, "## Held-out detection with 95 % intervals\n");
    let _ = writeln!(
        md,
        "Every choice — the score of each damper's detector (each point, each ratio, each pair's \
         Fisher discriminant, in ln RMS), its direction, its threshold, the joint calibration of \
         the monitor and the isolation classifier — is made on the training units; every number \
         below is measured on the held-out units. Units: {unit}s, ranked by id, even ranks train \
         ({tr}), odd ranks held out ({te}); every configuration of a track section (all windows) \
         stays on one side ({htr} training and {hte} held-out healthy samples). The score is \
         cross-fitted ({folds} folds by {unit}): each training {unit}'s healthy scores come from \
         a score fitted without it, and the thresholds are calibrated on those out-of-fold \
         scores for {unit}s the fit never saw, at a target false-alarm rate of {p} (docs/design.md \
         §8). Intervals: {method}, redoing every choice in each replicate; they are for the \
         procedure at this study's size (a new study of the same size would land inside them 95 % \
         of the time), not for this one fitted detector.\n",
        p = format_args!("{:.0} %", 100.0 * pfa),
        unit = h.unit,
        tr = h.units_train,
        te = h.units_test,
        htr = h.healthy_train,
        hte = h.healthy_test,
        folds = h.folds,
        method = h.method
    );
    speed_paragraph(md, h);
    for m in &h.modes {
        let _ = writeln!(md, "### {}\n", capitalise(m.mode.label()));
        let _ = writeln!(
            md,
            "{} Thresholds: {}{}.\n",
            match m.mode {
                Mode::Fleet => "One threshold per detector for every vehicle.",
                Mode::Baseline =>
                    "Each row's ln RMS minus the mean ln RMS of the same vehicle's healthy runs on \
                     other track sections (its tolerances and sensor gains cancel; the track does \
                     not), then one threshold per detector for the number of sections in the \
                     baseline.",
            },
            m.mode.rule(),
            match m.mode {
                Mode::Fleet => format!(
                    ", bounding P(false-alarm rate on a new {} ≤ target) ≥ {:.0} %",
                    h.unit,
                    100.0 * h.confidence
                ),
                Mode::Baseline => String::new(),
            }
        );
        mode_table(md, m, pfa, h.options.pd_target);
        let differs = if holds(&m.monitor_pfa, pfa) {
            "consistent with the target"
        } else {
            "above the target"
        };
        let _ = writeln!(
            md,
            "\nThe monitor (the detectors together, alarm when any alarms), each detector set at \
             content {:.2} % so that under their out-of-fold correlation the OR of them stays \
             within {:.0} %: held-out false-alarm rate **{}** ({differs}); left at their own \
             thresholds, together they would alarm on {} of held-out healthy samples.\n",
            100.0 * m.monitor_content,
            100.0 * pfa,
            rate(&m.monitor_pfa),
            rate(&m.uncalibrated_pfa)
        );
        let nd = m.detectors.len().max(1);
        let iso: Vec<String> = m
            .isolation
            .iter()
            .map(|l| {
                format!(
                    "{:.0} %: {} of the detected (monitor detects {})",
                    100.0 * l.reduction,
                    rate(&l.conditional_accuracy),
                    rate(&l.detected)
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "Which damper failed, given that the monitor detected a fault (a pooled-covariance \
             Gaussian classifier trained on the training units; chance {:.0} %): {}; over every \
             detected fault {}. The classifier's healthy class, apart: recall {}.\n",
            100.0 / nd as f64,
            iso.join(", "),
            rate(&m.isolation_conditional),
            rate(&m.healthy_recall)
        );
        for c in conclusions(m, pfa, h.options.pd_target) {
            let _ = writeln!(md, "- {c}.");
        }
        let _ = writeln!(
            md,
            "\n**Decisions from N windows** (the mean score of a vehicle's N consecutive windows \
             under one configuration, each threshold calibrated for N; smallest loss on the tested \
             levels, read off the isotonic fit, linear between them). Averaging removes window \
             noise, so with larger N the slow nuisances — the vehicle's own tolerances, the track \
             section, and what changes between sections (sensor-gain drift, the dampers' common \
             temperature factor, where the scenario draws them) — set the limit, not the window \
             noise.\n"
        );
        aggregation_table(md, m);
        if !m.history.is_empty() {
            let _ = writeln!(
                md,
                "\n**How much healthy history a new vehicle needs**: the baseline from the 1, 2, 4 \
                 or all other sections before each row's own (thresholds calibrated for that \
                 history).\n"
            );
            history_table(md, m);
        }
        let _ = writeln!(
            md,
            "\n**Per vehicle and year**, for a duty of {windows_per_day:.0} usable 20 s windows a \
             day every day (an assumption: set `--windows-per-day`), decisions on consecutive \
             groups of N windows, treated as independent — optimistic for the delay, since a \
             vehicle's decisions share its slow nuisances:\n"
        );
        duty_table(md, m, windows_per_day, 0.5);
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "Data: [heldout.csv](heldout.csv), [heldout_monitor.csv](heldout_monitor.csv), \
         [heldout_isolation.csv](heldout_isolation.csv), [heldout_curve.csv](heldout_curve.csv), \
         [heldout_aggregation.csv](heldout_aggregation.csv), \
         [heldout_history.csv](heldout_history.csv) (each value with `_lo`, `_hi`). The fitted \
         detectors of both modes, with the variance components their thresholds are computed \
         from: [detector.json](detector.json); `railfault detect --detector detector.json --runs \
         FILE --out DIR` applies them to another sweep or to measured rows.\n"
    );
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}
