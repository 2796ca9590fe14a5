//! `railfault roc` and the study report: detection statistics from a runs.csv, their figures,
//! and a report.md that answers the monitoring engineer's questions with numbers.

use std::fmt::Write as _;
use std::path::Path;

use super::chart::{
    Band, BoxChart, Heatmap, LegendPosition, LineChart, RefLine, Series, SeriesStyle,
};
pub use super::context::{IdealRun, StudyContext};
use super::text::{auc_ci, pairs_of, pct};
use crate::detect::bogies::BogieSight;
use crate::detect::findings::StudyFindings;
use crate::detect::{DetectResults, RunTable};
use crate::files::write_atomic;
use crate::paper::normal_area;

/// `n` in words up to twelve, else in digits.
fn count(n: usize) -> String {
    const WORDS: [&str; 13] = [
        "no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
        "eleven", "twelve",
    ];
    WORDS
        .get(n)
        .map_or_else(|| n.to_string(), |w| w.to_string())
}

/// Writes the figures and report.md of an analysis (`table` as analysed, `res` its results,
/// `bogies` what the sensors see of each bogie's faults where a rear damper fails) into `out`;
/// returns a headline summary.
pub fn write_report(
    table: &RunTable,
    res: &DetectResults,
    found: &StudyFindings,
    bogies: Option<&BogieSight>,
    out: &Path,
    ctx: Option<&StudyContext>,
) -> anyhow::Result<String> {
    let mut figs = figures(table, res, found, out)?;
    if let Some(b) = ctx.and_then(|c| c.broadband.as_ref()) {
        super::explore::write_broadband_files(b, out)?;
    }
    if let Some(e) = ctx.and_then(|c| c.exploration.as_ref()) {
        use super::explore::PARETO_SVG;
        super::explore::write_files(e, out)?;
        figs.files.push((
            PARETO_SVG.to_string(),
            "Sensors against the mean smallest detectable loss".to_string(),
        ));
    }
    let md = report(table, res, found, bogies, &figs, ctx);
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    Ok(headline(res, found, ctx))
}

struct Figures {
    files: Vec<(String, String)>,
}

fn figures(
    table: &RunTable,
    res: &DetectResults,
    found: &StudyFindings,
    out: &Path,
) -> anyhow::Result<Figures> {
    let mut files = Vec::new();
    let mut save = |name: &str, caption: String, svg: String| -> anyhow::Result<()> {
        write_atomic(&out.join(name), svg.as_bytes())?;
        files.push((name.to_string(), caption));
        Ok(())
    };
    for d in res.dampers() {
        let lv = res.levels(d);
        // ROC of the best single point and of best2, per reduction level.
        let best_point = found
            .roc_points
            .iter()
            .find(|(x, _)| *x == d)
            .and_then(|(_, p)| p.clone());
        for feature in best_point
            .into_iter()
            .chain(std::iter::once("best2".to_string()))
        {
            let mut chart = LineChart::new(format!("ROC: damper {d} failing, feature {feature}"))
                .x_label("false-alarm rate")
                .y_label("detection probability")
                .x_range(0.0, 1.0)
                .y_range(0.0, 1.0)
                .legend(LegendPosition::BottomRight)
                .series(
                    Series::new("chance", vec![(0.0, 0.0), (1.0, 1.0)])
                        .dashed(true)
                        .colour(super::chart::Rgb::GREY),
                );
            for (r, c) in &lv {
                if let Some(f) = res.feature(&feature, *c) {
                    if let Some(roc) = &f.roc {
                        let pts = roc
                            .fpr
                            .iter()
                            .zip(&roc.tpr)
                            .map(|(a, b)| (*a, *b))
                            .collect();
                        let pair = if f.kind.pair().is_empty() {
                            String::new()
                        } else {
                            format!(" [{}]", f.kind.pair())
                        };
                        chart = chart.series(
                            Series::new(format!("−{} (AUC {:.3}){pair}", pct(*r), f.auc), pts)
                                .style(SeriesStyle::StepPost),
                        );
                    }
                }
            }
            let fname = format!("roc_{}_{}.svg", d.name(), feature.replace('/', "_over_"));
            save(
                &fname,
                format!("ROC curves, damper {d}, feature {feature}"),
                chart.to_svg(),
            )?;
        }
        // The held-out Pd curve of each mode's detector, with its 95 % band.
        if let Some(h) = &res.heldout {
            let mut chart = LineChart::new(format!(
                "Held-out detection probability at Pfa {} — damper {d}",
                pct(h.options.pfa)
            ))
            .x_label("reduction of the damping constant [%]")
            .y_label("detection probability (isotonic fit)")
            .y_range(0.0, 1.0)
            .x_range(0.0, 100.0)
            .legend(LegendPosition::BottomRight)
            .hline(
                RefLine::new(
                    h.options.pd_target,
                    format!("Pd {}", pct(h.options.pd_target)),
                )
                .dashed(true),
            );
            for m in &h.modes {
                let Some(det) = m.detectors.iter().find(|x| x.damper == d) else {
                    continue;
                };
                let line = |f: &dyn Fn(&crate::detect::Interval) -> f64| -> Vec<(f64, f64)> {
                    det.curve
                        .iter()
                        .filter(|(_, v)| f(v).is_finite())
                        .map(|(x, v)| (100.0 * x, f(v)))
                        .collect()
                };
                let name = format!("{} ({})", m.mode.label(), det.feature);
                chart = chart
                    .series(Series::new(name, line(&|v| v.value)).style(SeriesStyle::LineMarkers));
                for (edge, f) in [
                    ("lo", (|v: &crate::detect::Interval| v.lo) as fn(&_) -> f64),
                    ("hi", |v| v.hi),
                ] {
                    chart = chart.series(
                        Series::new(format!("{} 95 % {edge}", m.mode.key()), line(&f)).dashed(true),
                    );
                }
            }
            save(
                &format!("pd_{}.svg", d.name()),
                format!(
                    "Held-out Pd at Pfa {} against damping loss, damper {d}, with 95 % bands",
                    pct(h.options.pfa)
                ),
                chart.to_svg(),
            )?;
        }
    }
    // RMS distributions per configuration with the normal operating area.
    for (pi, point) in table.points.iter().enumerate() {
        let mut chart = BoxChart::new(format!("RMS at {point} per configuration"))
            .x_label("configuration")
            .y_label("RMS acceleration [m/s²]")
            .points(true);
        if let Some((lo, hi)) = normal_area(point) {
            chart = chart.band(Band::new(lo, hi, "normal operating area (paper, Fig. 13)"));
        }
        for c in &res.configs {
            let v: Vec<f64> = table
                .rows
                .iter()
                .filter(|r| r.config == c.config)
                .map(|r| r.rms[pi])
                .collect();
            chart = chart.category(c.label.clone(), v);
        }
        save(
            &format!("rms_{point}.svg"),
            format!("RMS distribution at {point}"),
            chart.to_svg(),
        )?;
    }
    if let Some(iso) = &res.isolation {
        let labels: Vec<String> = iso.classes.iter().map(|c| c.to_string()).collect();
        let frac = |m: &Vec<Vec<usize>>| -> Vec<Vec<f64>> {
            m.iter()
                .map(|row| {
                    let n: usize = row.iter().sum();
                    row.iter()
                        .map(|&v| {
                            if n == 0 {
                                f64::NAN
                            } else {
                                v as f64 / n as f64
                            }
                        })
                        .collect()
                })
                .collect()
        };
        let chart = Heatmap::new(format!(
            "Isolation: which damper failed (test half, accuracy {})",
            pct(iso.accuracy)
        ))
        .rows(labels.clone())
        .columns(labels.clone())
        .row_label("true")
        .column_label("predicted")
        .values(frac(&iso.confusion))
        .decimals(2);
        save(
            "confusion.svg",
            "Confusion matrix, all reductions (row fractions)".into(),
            chart.to_svg(),
        )?;
        if let Some(level) = iso
            .by_reduction
            .iter()
            .find(|l| (l.reduction - 0.5).abs() < 1e-9)
        {
            let chart = Heatmap::new(format!(
                "Isolation at 50 % loss (accuracy {})",
                pct(level.accuracy)
            ))
            .rows(labels.clone())
            .columns(labels)
            .row_label("true")
            .column_label("predicted")
            .values(frac(&level.confusion))
            .decimals(2);
            save(
                "confusion_50.svg",
                "Confusion matrix at 50 % loss".into(),
                chart.to_svg(),
            )?;
        }
    }
    Ok(Figures { files })
}

fn headline(res: &DetectResults, found: &StudyFindings, ctx: Option<&StudyContext>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "detection (Pfa {}, Pd target {}):",
        pct(res.options.sensitivity_pfa),
        pct(res.options.pd_target)
    );
    match &res.heldout {
        Some(h) => {
            for m in &h.modes {
                for det in &m.detectors {
                    let pd25 = det
                        .levels
                        .iter()
                        .find(|l| (l.reduction - 0.25).abs() < 1e-9)
                        .map(|l| super::heldout::rate(&l.pd))
                        .unwrap_or_else(|| "–".into());
                    let _ = writeln!(
                        s,
                        "  {} {}: {} (held out), Pfa {} (target {}), Pd at 25 % {pd25}, smallest \
                         detectable loss {}",
                        m.mode.label(),
                        det.damper,
                        det.feature,
                        super::heldout::rate(&det.pfa),
                        pct(h.options.pfa),
                        super::heldout::loss(&det.min_loss)
                    );
                }
                let _ = writeln!(
                    s,
                    "  {} monitor: Pfa {} (target {})",
                    m.mode.label(),
                    super::heldout::rate(&m.monitor_pfa),
                    pct(h.options.pfa)
                );
            }
        }
        None => {
            for (d, f, auc) in &found.descriptive_best {
                let _ = writeln!(
                    s,
                    "  {d}: best feature {f} (mean AUC {auc:.3} on all rows, no held-out analysis)"
                );
            }
        }
    }
    if let Some(iso) = &res.isolation {
        let by: Vec<String> = iso
            .by_reduction
            .iter()
            .map(|l| {
                format!(
                    "{}: {}",
                    pct(l.reduction),
                    super::heldout::rate(&l.accuracy_ci)
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "  isolation accuracy {} ({})",
            super::heldout::rate(&iso.accuracy_ci),
            by.join(", ")
        );
    }
    for r in &res.paper_rule {
        if r.rule == "any" {
            let _ = writeln!(
                s,
                "  paper rule (any point above its normal-area limit): false-alarm rate {}",
                super::heldout::rate(&r.false_alarm_ci)
            );
        }
    }
    if let Some(b) = ctx.and_then(|c| Some((c.exploration.as_ref()?, c.broadband.as_ref()?))) {
        if let Some(t) = super::explore::buy_sentence(b.0, b.1) {
            let _ = writeln!(s, "  sensors: {t}");
        }
    }
    if let Some(c) = ctx {
        let _ = write!(s, "  sweep: {} runs in {:.1} s", c.runs, c.sweep_seconds);
    }
    s
}

fn report(
    table: &RunTable,
    res: &DetectResults,
    found: &StudyFindings,
    bogies: Option<&BogieSight>,
    figs: &Figures,
    ctx: Option<&StudyContext>,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Damper-fault detectability study\n");
    if let Some(c) = ctx {
        let s = &c.scenario;
        let _ = writeln!(
            md,
            "Generated by `railfault study` (railfault {}). {}-DOF model; {} realizations per \
             configuration (common random tracks), each {} km of ORE B176 track with σ drawn as \
             {} mm and the speed as {} km/h; RMS over {} s windows after the ramp (as the \
             measurement's 20 s sequences). {} on the {}.{}\n",
            env!("CARGO_PKG_VERSION"),
            s.sweep.model.label(),
            s.sweep.realizations,
            s.track.length_m / 1000.0,
            s.sweep.sigma_mm.describe(),
            s.sweep.speed_kmh.describe(),
            s.sweep.window_s,
            match (c.resumed_runs, c.runs) {
                (0, n) => format!("{n} runs took {:.1} s", c.sweep_seconds),
                (r, n) if r >= n => {
                    format!("{n} runs, all from the resumed sweep (none run by this study),")
                }
                (r, n) => format!(
                    "{n} runs ({r} of them from the resumed sweep) took {:.1} s",
                    c.sweep_seconds
                ),
            },
            c.backend,
            match (&c.exploration, &c.broadband) {
                (Some(e), b) => format!(
                    " The sensor-set explorer ({} sets{}) took {:.1} s.",
                    e.sets.len(),
                    if b.is_some() {
                        ", once with every feature and once with broadband features only"
                    } else {
                        ""
                    },
                    c.explore_seconds
                ),
                (None, _) => String::new(),
            }
        );
    } else {
        let _ = writeln!(
            md,
            "Generated by `railfault roc` (railfault {}).\n",
            env!("CARGO_PKG_VERSION")
        );
    }
    let _ = writeln!(
        md,
        "Sensors: the paper's four accelerometers on one side of the front bogie ({}). {} healthy \
         samples; each fault configuration has as many. A sample is one window of one run; the \
         healthy population spans the spread of track quality, speed and (in a fleet) vehicles \
         and sensors, so false-alarm rates are honest for that spread. Alarm rule: score > \
         threshold; the held-out section sets each threshold on training units and measures it \
         on others.\n",
        table.points.join(", "),
        res.n_healthy
    );
    if let Some(c) = ctx {
        super::realism::population(&mut md, res, found, c);
    }
    if let Some(h) = &res.heldout {
        super::heldout::section(&mut md, h, res.options.windows_per_day);
    }
    if let Some(e) = ctx.and_then(|c| c.exploration.as_ref()) {
        super::explore::section(&mut md, e);
        if let Some(b) = ctx.and_then(|c| c.broadband.as_ref()) {
            super::explore::broadband_section(&mut md, e, b);
        }
    }
    if let (Some(b), Some(c)) = (bogies, ctx) {
        super::bogies::section(&mut md, b, c.scenario.sweep.direction);
    }
    let _ = writeln!(
        md,
        "## Every feature (descriptive AUC, held-out smallest loss)\n"
    );
    let _ = writeln!(
        md,
        "The AUC of a feature on all rows chooses nothing (no threshold, no direction: higher = \
         fault), so it describes each feature with its 95 % interval ({}). The smallest \
         detectable loss beside it is that feature as a held-out detector (direction and \
         threshold set on the training units, fleet threshold). Each damper's feature is the one \
         with the best AUC on the training units in the direction chosen there (a ratio shown \
         the way up that rises with the fault); the ranking is exploratory, the held-out \
         section above is what to act on.\n",
        res.interval_method
    );
    let _ = writeln!(
        md,
        "| failed damper | best feature on the training units | AUC at each tested loss | held-out smallest loss with Pd ≥ {} at Pfa {} |\n|---|---|---|---|",
        pct(res.options.pd_target),
        pct(res.options.sensitivity_pfa)
    );
    for best in &found.best {
        let (d, f) = (best.damper, &best.feature);
        let lv = res.levels(d);
        let aucs: Vec<String> = lv
            .iter()
            .map(|(r, c)| {
                res.feature(f, *c)
                    .map(|x| format!("{}: {}", pct(*r), auc_ci(x)))
                    .unwrap_or("–".into())
            })
            .collect();
        let ml = best
            .min_loss
            .map(|x| super::heldout::loss(&x))
            .unwrap_or_else(|| {
                "– (a discriminant, fitted per level: see the held-out section)".into()
            });
        let pair = pairs_of(res, d, f);
        let falls = if best.falls_with_fault {
            " (falls with the fault: AUC below ½)"
        } else {
            ""
        };
        let _ = writeln!(
            md,
            "| {d} | {f}{pair}{falls} | {} | {ml} |",
            aucs.join("; ")
        );
    }
    let _ = writeln!(
        md,
        "\nAUC by single feature and damper at 50 % loss (1 = perfect, 0.5 = chance):\n"
    );
    let mut header = String::from("| feature |");
    let mut sep = String::from("|---|");
    let ds = res.dampers();
    for d in &ds {
        let _ = write!(header, " {d} |");
        sep += "---|";
    }
    let _ = writeln!(md, "{header}\n{sep}");
    for (n, _) in found.ranked.iter().take(12) {
        let mut line = format!("| {n} |");
        for d in &ds {
            let v = res
                .levels(*d)
                .iter()
                .find(|(r, _)| (*r - 0.5).abs() < 1e-9)
                .and_then(|(_, c)| res.feature(n, *c))
                .map(auc_ci)
                .unwrap_or("–".into());
            let _ = write!(line, " {v} |");
        }
        let _ = writeln!(md, "{line}");
    }
    let _ = writeln!(md, "\nAll features and levels: [auc.csv](auc.csv) (AUC with intervals), ROC points with a 95 % band in [roc.csv](roc.csv); every plain feature as a held-out detector per damper, level and mode in [sensitivity.csv](sensitivity.csv) and its smallest detectable loss in [min_detectable.csv](min_detectable.csv); the chosen detectors' Pd curves in [heldout_curve.csv](heldout_curve.csv).\n");
    let _ = writeln!(
        md,
        "## The paper's rule: RMS above the upper limit of the normal operating area\n"
    );
    let names: Vec<&str> = ds.iter().map(|d| d.name()).collect();
    let _ = writeln!(
        md,
        "| rule | false-alarm rate on healthy samples | Pd at 50 % loss ({}) | Pd at 100 % loss |\n|---|---|---|---|",
        names.join(" / ")
    );
    for r in &res.paper_rule {
        let at = |level: f64| -> String {
            ds.iter()
                .map(|d| {
                    res.levels(*d)
                        .iter()
                        .find(|(x, _)| (*x - level).abs() < 1e-9)
                        .and_then(|(_, c)| r.per_config.iter().find(|p| p.config == *c))
                        .map(|p| super::heldout::rate(&p.rate_ci))
                        .unwrap_or("–".into())
                })
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            r.rule,
            super::heldout::rate(&r.false_alarm_ci),
            at(0.5),
            at(1.0)
        );
    }
    let verdict = match (found.paper_rule_above_target, &res.heldout) {
        (Some(true), Some(h)) => format!(
            " On this population they alarm on more healthy samples than the {} the held-out \
             thresholds are set for (whole interval above it), and they ignore that the same \
             spread moves every point together.",
            pct(h.options.pfa)
        ),
        (Some(false), Some(h)) => format!(
            " On this population their false-alarm interval is not wholly above the {} the \
             held-out thresholds are set for; how much they detect is in the table.",
            pct(h.options.pfa)
        ),
        _ => String::new(),
    };
    let _ = writeln!(
        md,
        "\nThe fixed limits come from 17 measured sequences; the table gives their false-alarm \
         rate on a healthy population with this track-quality and speed spread.{verdict} Data: \
         [paper_rule.csv](paper_rule.csv).\n"
    );
    if let Some(iso) = &res.isolation {
        let _ = writeln!(md, "## Which damper failed?\n");
        let _ = writeln!(
            md,
            "A Gaussian classifier with pooled covariance (LDA) on ln RMS of the four points, \
             trained on {} ({} samples) and tested on {} ({}). \
             Overall accuracy **{}** (size-weighted, the classifier fixed, test realizations \
             resampled; the held-out section's balanced accuracy with equal priors is the one to \
             act on).\n\n| loss | test samples | accuracy |\n|---|---|---|",
            crate::detect::ISOLATION_SPLIT.0,
            iso.n_train,
            crate::detect::ISOLATION_SPLIT.1,
            iso.n_test,
            super::heldout::rate(&iso.accuracy_ci)
        );
        for l in &iso.by_reduction {
            let _ = writeln!(
                md,
                "| {} | {} | {} |",
                if l.reduction == 0.0 {
                    "healthy".to_string()
                } else {
                    pct(l.reduction)
                },
                l.n_test,
                super::heldout::rate(&l.accuracy_ci)
            );
        }
        let _ = writeln!(
            md,
            "\nData: [confusion.csv](confusion.csv), [isolation.csv](isolation.csv).\n"
        );
    }
    let _ = writeln!(md, "## What a monitoring engineer should conclude\n");
    let concl: Vec<String> = found
        .descriptive_best
        .iter()
        .map(|(d, f, auc)| format!("damper {d} is best seen by {f} (mean AUC {auc:.3})"))
        .collect();
    match &res.heldout {
        Some(h) => {
            for m in &h.modes {
                let parts: Vec<String> = m
                    .detectors
                    .iter()
                    .map(|d| {
                        let hi = d.min_loss.hi;
                        if hi.is_finite() {
                            format!("{} by {} loss", d.damper, pct(hi))
                        } else {
                            format!("{} not reliably within the tested losses", d.damper)
                        }
                    })
                    .collect();
                let _ = writeln!(
                    md,
                    "- With the paper's {} sensors and a {} (held out, at the pessimistic end \
                     of each interval): Pd ≥ {} for {}; the {} detectors together alarm on {} \
                     of healthy samples.",
                    count(table.points.len()),
                    m.mode.label(),
                    pct(h.options.pd_target),
                    parts.join(", "),
                    count(m.detectors.len()),
                    super::heldout::rate(&m.monitor_pfa)
                );
            }
        }
        None => {
            let _ = writeln!(
                md,
                "- With the paper's four sensors and this spread (too few units for a held-out \
                 analysis: a ranking by AUC, not a measured detector), {}.",
                concl.join("; ")
            );
        }
    }
    if let Some(e) = ctx.and_then(|c| c.exploration.as_ref()) {
        let mode = e.selection_mode;
        let mode_of = |i: usize| e.sets[i].modes.iter().find(|m| m.mode == mode);
        let names = |i: usize| -> String {
            let v: Vec<&str> = e.sets[i]
                .sensors
                .iter()
                .map(|&k| e.sensors[k].as_str())
                .collect();
            v.join(" + ")
        };
        let summary = |m: &crate::detect::explore::SetMode| {
            format!(
                "{:.0} of {} dampers reached, mean smallest loss over those {}",
                m.reached.value,
                m.min_loss.len(),
                super::heldout::loss(&m.mean_reached_loss)
            )
        };
        let best: Vec<String> = e
            .best
            .iter()
            .enumerate()
            .filter_map(|(k, b)| {
                let i = (*b)?;
                let m = mode_of(i)?;
                Some(format!(
                    "{} sensor{}: {} ({})",
                    k + 1,
                    if k == 0 { "" } else { "s" },
                    names(i),
                    summary(m)
                ))
            })
            .collect();
        if let (false, Some(r)) = (best.is_empty(), e.reference) {
            if let Some(m) = mode_of(r) {
                let _ = writeln!(
                    md,
                    "- Where to mount the sensors ({}, held out, chosen on training units by {}): \
                     {}; the paper's four: {}. Where the intervals do not overlap, the choice \
                     matters.",
                    mode.label(),
                    crate::detect::explore::RANKING,
                    best.join("; "),
                    summary(m)
                );
            }
        }
    }
    if let Some(b) = ctx.and_then(|c| Some((c.exploration.as_ref()?, c.broadband.as_ref()?))) {
        if let Some(t) = super::explore::buy_sentence(b.0, b.1) {
            let _ = writeln!(
                md,
                "- What the band-limited, correlation and transmissibility features buy: {t}."
            );
        }
    }
    if let (Some((top, auc)), Some(frame)) = (found.ranked_points.first(), found.top_point_is_frame)
    {
        let why = match (frame, &found.best_axle_box) {
            (true, Some((b, b_auc))) => format!(
                "As the paper argues, the frame points carry the signature; the best axle box, \
                 {b}, reaches a mean AUC of {b_auc:.3}."
            ),
            (true, None) => "As the paper argues, the frame points carry the signature.".into(),
            (false, _) => "Unlike the paper's argument, an axle-box point ranks first here.".into(),
        };
        let _ = writeln!(
            md,
            "- Best single point over all faults: {top} (mean AUC {auc:.3}). {why}"
        );
    }
    if !found.ratio_beats_points.is_empty() {
        let names: Vec<String> = found
            .ratio_beats_points
            .iter()
            .map(|d| d.to_string())
            .collect();
        let _ = writeln!(
            md,
            "- Held out with a fleet threshold, a score comparing points detects a smaller loss \
             than the best single point for {} (the track-quality spread moves every point \
             together).",
            names.join(", ")
        );
    }
    let _ = writeln!(
        md,
        "- The results depend on the bogie roll inertia, which the paper does not give (see \
         results/paper/report.md); use the real bogie's value before relying on the numbers.\n"
    );
    let _ = writeln!(md, "## Figures\n");
    for (f, cap) in &figs.files {
        let _ = writeln!(md, "### {cap}\n\n![{cap}]({f})\n");
    }
    if !res.warnings.is_empty() {
        let _ = writeln!(md, "## Notes\n");
        for w in &res.warnings {
            let _ = writeln!(md, "- {w}");
        }
    }
    md
}
