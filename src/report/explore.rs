//! The explorer's outputs: `sensor_sets.csv`, the Pareto figure (sensors against detectable
//! loss) and the report section that names the best set of each size beside the paper's four
//! sensors.
//!
//! Must not: compute statistics (they come from [`crate::detect::explore::Exploration`]).

use std::fmt::Write as _;

use super::chart::{LegendPosition, LineChart, Series, SeriesStyle};
use super::heldout::{loss, rate};
use crate::detect::explore::{Exploration, SetMode, SetResult, UNREACHED};
use crate::detect::{Interval, Mode};

/// The name of the table.
pub const SENSOR_SETS_CSV: &str = "sensor_sets.csv";
/// The name of the figure.
pub const PARETO_SVG: &str = "sensor_sets.svg";

fn num(x: f64) -> String {
    format!("{x}")
}

fn iv(x: &Interval) -> [String; 3] {
    [num(x.value), num(x.lo), num(x.hi)]
}

fn names(e: &Exploration, s: &SetResult) -> String {
    let v: Vec<&str> = s.sensors.iter().map(|&i| e.sensors[i].as_str()).collect();
    v.join(" ")
}

/// One row per set and mode: the set, whether it was chosen for its size (on training units)
/// or is the reference, each damper's detector and smallest detectable loss, their mean, and
/// the balanced isolation accuracy, each with its interval.
pub fn sensor_sets_csv(e: &Exploration) -> String {
    let mut head = vec![
        "sensors".to_string(),
        "size".into(),
        "columns".into(),
        "selection_score".into(),
        "selection_auc".into(),
        "chosen".into(),
        "reference".into(),
        "mode".into(),
    ];
    for d in crate::model::Damper::ALL {
        head.push(format!("{d}_feature"));
        for s in ["", "_lo", "_hi"] {
            head.push(format!("{d}_min_loss{s}"));
        }
    }
    for n in ["mean_min_loss", "isolation"] {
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
                num(s.selection_score),
                num(s.selection_auc),
                e.best.contains(&Some(i)).to_string(),
                (e.reference == Some(i)).to_string(),
                m.mode.key().to_string(),
            ];
            for d in crate::model::Damper::ALL {
                match m.min_loss.iter().find(|x| x.0 == d) {
                    Some((_, f, l)) => {
                        row.push(f.clone());
                        row.extend(iv(l));
                    }
                    None => row.extend(std::iter::repeat_n(String::new(), 4)),
                }
            }
            row.extend(iv(&m.mean_min_loss));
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

/// Sensors against the mean smallest detectable loss: every set, the chosen set of each size
/// with its interval, and the reference set.
pub fn pareto_svg(e: &Exploration) -> String {
    let mode = e.selection_mode;
    let y = |s: &SetResult, f: fn(&Interval) -> f64| {
        mode_of(s, mode).map_or(f64::NAN, |m| f(&m.mean_min_loss).min(UNREACHED) * 100.0)
    };
    let all: Vec<(f64, f64)> = e
        .sets
        .iter()
        .map(|s| (s.sensors.len() as f64, y(s, |i| i.value)))
        .filter(|p| p.1.is_finite())
        .collect();
    let chosen: Vec<&SetResult> = e.best.iter().flatten().map(|&i| &e.sets[i]).collect();
    let line = |f: fn(&Interval) -> f64| -> Vec<(f64, f64)> {
        chosen
            .iter()
            .map(|s| (s.sensors.len() as f64, y(s, f)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let kmax = e.sets.iter().map(|s| s.sensors.len()).max().unwrap_or(1) as f64;
    let mut chart = LineChart::new(format!(
        "Sensors against the mean smallest detectable loss ({}, held out)",
        mode.label()
    ))
    .x_label("sensors in the set")
    .y_label(format!(
        "mean smallest detectable loss over dampers [%] (not reached = {:.0} %)",
        100.0 * UNREACHED
    ))
    .x_range(0.5, kmax + 0.5)
    .y_range(0.0, 100.0 * UNREACHED)
    .legend(LegendPosition::TopRight)
    .series(Series::new("every set", all).style(SeriesStyle::Markers))
    .series(
        Series::new("chosen on training units", line(|i| i.value)).style(SeriesStyle::LineMarkers),
    )
    .series(Series::new("chosen: 95 % lo", line(|i| i.lo)).dashed(true))
    .series(Series::new("chosen: 95 % hi", line(|i| i.hi)).dashed(true));
    if let Some(r) = e.reference {
        let s = &e.sets[r];
        chart = chart.series(
            Series::new(
                format!("reference: {}", names(e, s)),
                vec![(s.sensors.len() as f64, y(s, |i| i.value))],
            )
            .style(SeriesStyle::Markers),
        );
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
         size is chosen on the training units alone (an inner split of them), so its held-out \
         numbers are not the best of many draws. Mode: {}. Smallest detectable loss with Pd ≥ \
         {:.0} %; isolation is the balanced accuracy (equal priors) over healthy and each damper.\n",
        e.options.max_sensors,
        e.sensors.len(),
        e.sensors.join(", "),
        100.0 * e.options.pfa,
        e.method,
        e.selection_mode.label(),
        100.0 * e.options.pd_target
    );
    let _ = writeln!(
        md,
        "| set | sensors | c11 | c12 | c21 | c22 | mean | isolation |\n|---|---|---|---|---|---|---|---|"
    );
    let mut rows: Vec<(String, usize)> = e
        .best
        .iter()
        .enumerate()
        .filter_map(|(k, b)| b.map(|i| (format!("best of {}", k + 1), i)))
        .collect();
    if let Some(r) = e.reference {
        rows.push(("the paper's".to_string(), r));
    }
    for (label, i) in rows {
        let s = &e.sets[i];
        let Some(m) = mode_of(s, e.selection_mode) else {
            continue;
        };
        let mut line = format!("| {label} | {} |", names(e, s));
        for d in crate::model::Damper::ALL {
            match m.min_loss.iter().find(|x| x.0 == d) {
                Some((_, f, l)) => {
                    let _ = write!(line, " {} ({f}) |", loss(l));
                }
                None => line += " – |",
            }
        }
        let _ = writeln!(
            line,
            " {} | {} |",
            loss(&m.mean_min_loss),
            rate(&m.isolation)
        );
        md.push_str(&line);
    }
    let _ = writeln!(
        md,
        "\nA mean counts a loss never reached as {:.0} %. Where two sets' intervals overlap, the \
         data do not say which is better. All {} sets, both modes: [{SENSOR_SETS_CSV}]({SENSOR_SETS_CSV}); \
         figure: [{PARETO_SVG}]({PARETO_SVG}). Larger sets: `railfault explore --max-sensors K`.\n",
        100.0 * UNREACHED,
        e.sets.len()
    );
}
