//! The explorer's outputs: `sensor_sets.csv`, the Pareto figure (sensors against detectable
//! loss) and the report section that names the best set of each size beside the paper's four
//! sensors.
//!
//! Must not: compute statistics (they come from [`crate::detect::explore::Exploration`]).

use std::fmt::Write as _;

use super::chart::{LegendPosition, LineChart, Series, SeriesStyle};
use super::heldout::{loss, rate};
use crate::detect::explore::{Exploration, SetMode, SetResult, RANKING};
use crate::detect::{Interval, Mode};

/// The name of the table.
pub const SENSOR_SETS_CSV: &str = "sensor_sets.csv";
/// The name of the figure.
pub const PARETO_SVG: &str = "sensor_sets.svg";

/// Writes the explorer's table ([`SENSOR_SETS_CSV`]) and figure ([`PARETO_SVG`]) into `dir`:
/// the one writer of both, for `explore` and the study alike.
pub fn write_files(e: &Exploration, dir: &std::path::Path) -> anyhow::Result<()> {
    crate::files::write_atomic(&dir.join(SENSOR_SETS_CSV), sensor_sets_csv(e).as_bytes())?;
    crate::files::write_atomic(&dir.join(PARETO_SVG), pareto_svg(e).as_bytes())?;
    Ok(())
}

/// Writes the broadband-only exploration's table ([`SENSOR_SETS_BROADBAND_CSV`]) into `dir`.
pub fn write_broadband_files(b: &Exploration, dir: &std::path::Path) -> anyhow::Result<()> {
    crate::files::write_atomic(
        &dir.join(SENSOR_SETS_BROADBAND_CSV),
        sensor_sets_csv(b).as_bytes(),
    )?;
    Ok(())
}

fn num(x: f64) -> String {
    format!("{x}")
}

fn iv(x: &Interval) -> [String; 3] {
    [num(x.value), num(x.lo), num(x.hi)]
}

/// The dampers of the tables: the front bogie's four, then any rear-bogie damper (25-DOF) that
/// some set has a detector for.
fn dampers(e: &Exploration) -> Vec<crate::model::Damper> {
    let rear = crate::model::Damper::EVERY[4..]
        .iter()
        .copied()
        .filter(|d| {
            e.sets
                .iter()
                .flat_map(|s| &s.modes)
                .any(|m| m.min_loss.iter().any(|x| x.0 == *d))
        });
    crate::model::Damper::ALL.into_iter().chain(rear).collect()
}

fn names(e: &Exploration, s: &SetResult) -> String {
    let v: Vec<&str> = s.sensors.iter().map(|&i| e.sensors[i].as_str()).collect();
    v.join(" ")
}

/// One row per set and mode: the set, whether it was chosen for its size (on training units)
/// or is the reference, each damper's detector and smallest detectable loss, their mean, and
/// the conditional isolation accuracy, each with its interval.
fn sensor_sets_csv(e: &Exploration) -> String {
    let mut head = vec![
        "sensors".to_string(),
        "size".into(),
        "columns".into(),
        "selection_reached".into(),
        "selection_score".into(),
        "selection_auc".into(),
        "chosen".into(),
        "reference".into(),
        "mode".into(),
    ];
    let dampers = dampers(e);
    for &d in &dampers {
        head.push(format!("{d}_feature"));
        for s in ["", "_lo", "_hi"] {
            head.push(format!("{d}_min_loss{s}"));
        }
    }
    for n in ["reached", "mean_reached_loss", "monitor_pfa", "isolation"] {
        for s in ["", "_lo", "_hi"] {
            head.push(format!("{n}{s}"));
        }
    }
    head.push("isolation_lowest_loss".into());
    for s in ["", "_lo", "_hi"] {
        head.push(format!("isolation_at_lowest{s}"));
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record(&head);
    for (i, s) in e.sets.iter().enumerate() {
        for m in &s.modes {
            let mut row = vec![
                names(e, s),
                s.sensors.len().to_string(),
                s.columns.join(" "),
                num(s.selection_reached),
                num(s.selection_score),
                num(s.selection_auc),
                e.best.contains(&Some(i)).to_string(),
                (e.reference == Some(i)).to_string(),
                m.mode.key().to_string(),
            ];
            for &d in &dampers {
                match m.min_loss.iter().find(|x| x.0 == d) {
                    Some((_, f, l)) => {
                        row.push(f.clone());
                        row.extend(iv(l));
                    }
                    None => row.extend(std::iter::repeat_n(String::new(), 4)),
                }
            }
            row.extend(iv(&m.reached));
            row.extend(iv(&m.mean_reached_loss));
            row.extend(iv(&m.monitor_pfa));
            row.extend(iv(&m.isolation));
            match &m.isolation_lowest {
                Some((r, x)) => {
                    row.push(num(*r));
                    row.extend(iv(x));
                }
                None => row.extend(std::iter::repeat_n(String::new(), 4)),
            }
            let _ = w.write_record(&row);
        }
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

fn mode_of(s: &SetResult, mode: Mode) -> Option<&SetMode> {
    s.modes.iter().find(|m| m.mode == mode)
}

/// Sets per size as points: every set's mean smallest detectable loss over the dampers it
/// reaches, and the chosen set of each size and the reference with their 95 % intervals as
/// vertical bars (sets that reach no damper have no mean and are not drawn).
fn pareto_svg(e: &Exploration) -> String {
    let mode = e.selection_mode;
    let y = |s: &SetResult, f: fn(&Interval) -> f64| {
        mode_of(s, mode).map_or(f64::NAN, |m| f(&m.mean_reached_loss) * 100.0)
    };
    // Every set, spread a little within its size so that equal values stay visible.
    let mut seen = std::collections::BTreeMap::<usize, usize>::new();
    let all: Vec<(f64, f64)> = e
        .sets
        .iter()
        .map(|s| {
            let k = seen.entry(s.sensors.len()).or_default();
            *k += 1;
            let jitter = ((*k % 9) as f64 - 4.0) * 0.03;
            (s.sensors.len() as f64 + jitter, y(s, |i| i.value))
        })
        .filter(|p| p.1.is_finite())
        .collect();
    type Points = Vec<(f64, f64)>;
    let bars = |idx: &[usize], dx: f64| -> (Points, Points) {
        let mut points = Vec::new();
        let mut segments = Vec::new();
        for &i in idx {
            let s = &e.sets[i];
            let x = s.sensors.len() as f64 + dx;
            points.push((x, y(s, |i| i.value)));
            let (lo, hi) = (y(s, |i| i.lo), y(s, |i| i.hi.min(1.0)));
            segments.extend([(x, lo), (x, hi), (f64::NAN, f64::NAN)]);
        }
        (points, segments)
    };
    let chosen: Vec<usize> = e.best.iter().flatten().copied().collect();
    let (cp, cs) = bars(&chosen, 0.15);
    let kmax = e.sets.iter().map(|s| s.sensors.len()).max().unwrap_or(1) as f64;
    let mut chart = LineChart::new(format!("Sensor sets ({}, held out)", mode.label()))
        .x_label("sensors in the set")
        .y_label("mean smallest loss, dampers reached [%]")
        .x_range(0.0, kmax + 1.0)
        .y_range(0.0, 100.0)
        .legend(LegendPosition::Right)
        .series(Series::new("every set", all).style(SeriesStyle::Markers))
        .series(
            Series::new("chosen on training units", cp)
                .style(SeriesStyle::Markers)
                .colour(Some(super::chart::palette(1))),
        )
        .series(Series::new("", cs).colour(Some(super::chart::palette(1))));
    if let Some(r) = e.reference {
        let (rp, rs) = bars(&[r], -0.15);
        chart = chart
            .series(
                Series::new(format!("the paper's: {}", names(e, &e.sets[r])), rp)
                    .style(SeriesStyle::Markers)
                    .colour(Some(super::chart::palette(2))),
            )
            .series(Series::new("", rs).colour(Some(super::chart::palette(2))));
    }
    chart.to_svg()
}

/// The report section.
pub fn section(md: &mut String, e: &Exploration) {
    let _ = writeln!(md, "## Which sensors to buy\n");
    let _ = writeln!(
        md,
        "Every set of up to {} of the {} instrumentable points ({}), each with the detectors it \
         alone allows: its best single point, named combination (roll, pitch, twist, \
         differences) or ratio, a two-point and a whole-set discriminant, chosen and thresholded \
         on training units at Pfa {:.0} %, scored on the held-out ones ({}). The best set of each \
         size is chosen on the training units alone (an inner split of them), ranked by {}, so its \
         held-out numbers are not the best of many draws. Mode: {}. Smallest detectable loss with \
         Pd ≥ {:.0} % at the calibrated thresholds; isolation is the accuracy of naming the damper \
         given that the monitor detected the fault.\n",
        e.options.max_sensors,
        e.sensors.len(),
        e.sensors.join(", "),
        100.0 * e.options.pfa,
        e.method,
        RANKING,
        e.selection_mode.label(),
        100.0 * e.options.pd_target
    );
    let dampers = dampers(e);
    let cols: String = dampers.iter().map(|d| format!(" {d} |")).collect();
    let seps = "---|".repeat(dampers.len());
    let _ = writeln!(
        md,
        "| set | sensors |{cols} dampers reached | mean over those | monitor Pfa | isolation |\n|---|---|{seps}---|---|---|---|"
    );
    for (label, i) in chosen(e) {
        let s = &e.sets[i];
        let Some(m) = mode_of(s, e.selection_mode) else {
            continue;
        };
        let mut line = format!("| {label} | {} |", names(e, s));
        for &d in &dampers {
            match m.min_loss.iter().find(|x| x.0 == d) {
                Some((_, f, l)) => {
                    let _ = write!(line, " {} ({f}) |", loss(l));
                }
                None => line += " – |",
            }
        }
        let _ = writeln!(
            line,
            " {:.0} | {} | {} | {} |",
            m.reached.value,
            loss(&m.mean_reached_loss),
            rate(&m.monitor_pfa),
            rate(&m.isolation)
        );
        md.push_str(&line);
    }
    let _ = writeln!(
        md,
        "\nA loss never reached is not averaged: sets are compared first by the dampers they \
         reach. Where two sets' intervals overlap, the data do not say which is better. All {} \
         sets, both modes: [{SENSOR_SETS_CSV}]({SENSOR_SETS_CSV}); figure: \
         [{PARETO_SVG}]({PARETO_SVG}). Larger sets: `railfault explore --max-sensors K`.\n",
        e.sets.len()
    );
}

/// The name of the broadband-only explorer's table.
pub const SENSOR_SETS_BROADBAND_CSV: &str = "sensor_sets_broadband.csv";

/// The best set of each size and the paper's, as (label, set index).
fn chosen(e: &Exploration) -> Vec<(String, usize)> {
    let mut rows: Vec<(String, usize)> = e
        .best
        .iter()
        .enumerate()
        .filter_map(|(k, b)| b.map(|i| (format!("best of {}", k + 1), i)))
        .collect();
    if let Some(r) = e.reference {
        rows.push(("the paper's".to_string(), r));
    }
    rows
}

/// The report's comparison of the explorer with every feature (`all`) against the same
/// explorer with broadband features only (`broadband`), on the same runs and units: per size,
/// each one's chosen set and its held-out dampers reached and mean loss over those, both modes.
pub fn broadband_section(md: &mut String, all: &Exploration, broadband: &Exploration) {
    let _ = writeln!(
        md,
        "### What the band-limited, correlation and transmissibility features buy\n\n\
         The same explorer on the same runs and units, once with every feature and once with \
         broadband RMS features only (the points, their named sums and differences, and the \
         explorer's own ratios and discriminants of them): each set chosen on the training units \
         as above, then scored on the held-out ones. Dampers reached (of {}) and the mean \
         smallest detectable loss over those, with 95 % intervals:\n",
        all.sets
            .first()
            .and_then(|s| s.modes.first())
            .map_or(0, |m| m.min_loss.len())
    );
    let modes = [Mode::Baseline, Mode::Fleet];
    let mut head = String::from("| set | features | sensors |");
    let mut seps = String::from("|---|---|---|");
    for m in modes {
        let _ = write!(
            head,
            " {}: reached | {}: mean over those |",
            m.label(),
            m.label()
        );
        seps += "---|---|";
    }
    let _ = writeln!(md, "{head}\n{seps}");
    let (a, b) = (chosen(all), chosen(broadband));
    for (label, i) in &a {
        for (e, i, family) in [
            (all, Some(*i), all.options.family),
            (
                broadband,
                b.iter().find(|x| x.0 == *label).map(|x| x.1),
                broadband.options.family,
            ),
        ] {
            let Some(i) = i else { continue };
            let s = &e.sets[i];
            let mut line = format!("| {label} | {} | {} |", family.label(), names(e, s));
            for m in modes {
                match mode_of(s, m) {
                    Some(sm) => {
                        let _ = write!(
                            line,
                            " {} | {} |",
                            count_ci(&sm.reached),
                            loss(&sm.mean_reached_loss)
                        );
                    }
                    None => line += " – | – |",
                }
            }
            let _ = writeln!(md, "{line}");
        }
    }
    let _ = writeln!(
        md,
        "\nWhere the two rows of a size have overlapping intervals, these runs do not show that \
         the new features help at that size. Broadband-only sets, both modes: \
         [{SENSOR_SETS_BROADBAND_CSV}]({SENSOR_SETS_BROADBAND_CSV}).\n"
    );
}

/// A count with its interval: whole numbers as such, others to one decimal ("4 [3, 4]").
fn count_ci(x: &Interval) -> String {
    let one = |v: f64| {
        if (v - v.round()).abs() < 1e-9 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        }
    };
    if x.lo.is_nan() {
        one(x.value)
    } else {
        format!("{} [{}, {}]", one(x.value), one(x.lo), one(x.hi))
    }
}

/// One sentence on what the non-broadband features buy for the largest set size, in the mode
/// the sets are chosen in; `None` where either explorer chose no set of that size.
pub(super) fn buy_sentence(all: &Exploration, broadband: &Exploration) -> Option<String> {
    let mode = all.selection_mode;
    let k = all.best.len().min(broadband.best.len());
    let of = |e: &Exploration| -> Option<String> {
        let s = &e.sets[(*e.best.get(k.checked_sub(1)?)?)?];
        let m = mode_of(s, mode)?;
        Some(format!(
            "{} ({} dampers reached, mean smallest loss over those {})",
            names(e, s).replace(' ', " + "),
            count_ci(&m.reached),
            loss(&m.mean_reached_loss)
        ))
    };
    Some(format!(
        "the best {k} sensors with every feature: {}; with broadband features only: {} ({}, held \
         out)",
        of(all)?,
        of(broadband)?,
        mode.label()
    ))
}
