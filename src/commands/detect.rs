//! `railfault detect`: applies a detector.json (from `roc` or `study`) to new rows — another
//! sweep, or measured RMS values in the runs.csv format — and writes the alarms.

use std::fmt::Write as _;
use std::path::Path;

use crate::detect::{self, Mode};
use crate::files::OutputSet;

/// The files `detect` writes.
pub const FILES: [&str; 4] = [
    "alarms.csv",
    "vehicles_alarms.csv",
    "achieved.csv",
    "transfer.csv",
];

/// Applies `detector` in `mode` to `runs`, writing [`FILES`] into `out` as one set.
/// Refuses an incomplete, locked or sharded sweep unless `allow_partial` (measured rows, with
/// no manifest beside them, are read as they are).
pub fn run(
    detector: &Path,
    runs: &Path,
    out: &Path,
    mode: Mode,
    allow_partial: bool,
) -> anyhow::Result<()> {
    if let Some(warning) = crate::sweep::analysable(runs, allow_partial)? {
        eprintln!("warning: {warning}");
    }
    let bytes = crate::files::read_capped(detector, 16 << 20, "--detector")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("--detector {}: not UTF-8 text", detector.display()))?;
    let file = detect::DetectorFile::parse(&text, &format!("--detector {}", detector.display()))?;
    let scored = detect::read_scored(runs, &file.points, &file.correlations)?;
    let table = &scored.table;
    let applied = detect::apply_scored(&file, mode, table, &scored.labelled)
        .map_err(|e| anyhow::anyhow!("--runs {}: {e}", runs.display()))?;
    let n_scored = applied.rows.iter().filter(|r| r.is_some()).count();
    if n_scored == 0 {
        anyhow::bail!(
            "--runs {}: none of its {} rows can be scored in the {} mode: a row is referred to \
             its vehicle's known-healthy baseline (config 0) rows on other track sections, and \
             no vehicle has them on two sections (add baseline rows, or use --mode fleet)",
            runs.display(),
            table.rows.len(),
            mode.label()
        );
    }
    let m = file
        .modes
        .iter()
        .find(|x| x.mode == mode)
        .expect("apply found it");
    let set = OutputSet::begin(out, "detect", &[runs, detector], &[])?;
    // alarms.csv: the row's keys, each detector's score and alarm, the monitor's alarm.
    let mut a = String::from("config,realization,vehicle,window");
    for d in &m.detectors {
        let _ = write!(a, ",score_{0},alarm_{0}", d.damper);
    }
    a.push_str(",alarm\n");
    // Per vehicle, per track section (realization), its rows' alarms.
    type Sections = std::collections::BTreeMap<u64, Vec<bool>>;
    let mut per_vehicle: std::collections::BTreeMap<u32, Sections> = Default::default();
    for (row, r) in table.rows.iter().zip(&applied.rows) {
        let _ = write!(
            a,
            "{},{},{},{}",
            row.config, row.realization, row.vehicle, row.window
        );
        match r {
            Some(r) => {
                for (s, al) in r.scores.iter().zip(&r.alarms) {
                    let _ = write!(a, ",{s},{}", u8::from(*al));
                }
                let _ = writeln!(a, ",{}", u8::from(r.alarm));
                per_vehicle
                    .entry(row.vehicle)
                    .or_default()
                    .entry(row.realization)
                    .or_default()
                    .push(r.alarm);
            }
            None => {
                // No other healthy section of this vehicle to reference: not scored.
                a.push_str(&",,".repeat(m.detectors.len()));
                a.push_str(",\n");
            }
        }
    }
    // Each vehicle's alarm rate with the interval of a bootstrap over its track sections.
    let mut v = String::from(
        "vehicle,sections,rows_scored,alarms,alarm_rate,alarm_rate_lo,alarm_rate_hi\n",
    );
    for (veh, sections) in &per_vehicle {
        let clusters: Vec<Vec<bool>> = sections.values().cloned().collect();
        let n: usize = clusters.iter().map(Vec::len).sum();
        let al = clusters.iter().flatten().filter(|&&a| a).count();
        let rate = crate::detect::bootstrap::clustered_rate(&clusters, 200, u64::from(*veh));
        let _ = writeln!(
            v,
            "{veh},{},{n},{al},{},{},{}",
            clusters.len(),
            rate.value,
            rate.lo,
            rate.hi
        );
    }
    let mut s =
        String::from("label,n,monitor_alarm_rate,monitor_alarm_rate_lo,monitor_alarm_rate_hi\n");
    for x in &applied.achieved {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            x.label, x.n, x.rate.value, x.rate.lo, x.rate.hi
        );
    }
    set.write("alarms.csv", a.as_bytes())?;
    set.write("vehicles_alarms.csv", v.as_bytes())?;
    set.write("achieved.csv", s.as_bytes())?;
    // The transfer check: the healthy rate against its prediction interval for data this size.
    let mut t = String::from(
        "mode,pfa_target,achieved,prediction_lo,prediction_hi,inside,vehicles,sections,windows\n",
    );
    if let (Some(tr), Some(h)) = (
        &applied.transfer,
        applied.achieved.iter().find(|x| x.label == "healthy"),
    ) {
        let _ = writeln!(
            t,
            "{},{},{},{},{},{},{},{},{}",
            mode.key(),
            file.pfa_target,
            h.rate.value,
            tr.lo,
            tr.hi,
            tr.inside,
            tr.vehicles,
            tr.sections,
            tr.windows
        );
    }
    set.write("transfer.csv", t.as_bytes())?;
    set.commit()?;
    let alarms = applied.rows.iter().flatten().filter(|r| r.alarm).count();
    let unlabelled = match applied.unlabelled {
        0 => String::new(),
        u => format!(" ({u} of them unlabelled, counted in no rate)"),
    };
    eprintln!(
        "detect ({}): {alarms} alarms on {n_scored} scored rows of {}{unlabelled} in {}",
        mode.label(),
        table.rows.len(),
        out.display()
    );
    let healthy = applied.achieved.iter().find(|x| x.label == "healthy");
    if healthy.is_none() {
        eprintln!(
            "  no scored row is labelled healthy (damping factors all 1): no false-alarm rate \
             to report"
        );
    }
    if let Some(h) = healthy {
        let fmt = |x: &detect::Interval| {
            format!(
                "{:.1} % [{:.1}, {:.1}]",
                100.0 * x.value,
                100.0 * x.lo,
                100.0 * x.hi
            )
        };
        eprintln!(
            "  false-alarm rate on the {} healthy rows: {} (the detector's held-out rate: {})",
            h.n,
            fmt(&h.rate),
            fmt(&m.monitor_pfa)
        );
        if let Some(t) = &applied.transfer {
            eprintln!(
                "  {} the 95 % prediction interval {:.1}–{:.1} % for {} vehicles × {:.1} \
                 sections × {:.1} windows (from the training study's held-out alarms)",
                if t.inside { "inside" } else { "OUTSIDE" },
                100.0 * t.lo,
                100.0 * t.hi,
                t.vehicles,
                t.sections,
                t.windows
            );
        }
        let top: Vec<String> = applied
            .vehicles
            .iter()
            .take(3)
            .filter(|v| v.alarms > 0)
            .map(|v| {
                format!(
                    "vehicle {} ({} of {} healthy rows, {:.0} % of the alarms)",
                    v.vehicle,
                    v.alarms,
                    v.rows,
                    100.0 * v.share
                )
            })
            .collect();
        if !top.is_empty() {
            eprintln!("  most false alarms: {}", top.join(", "));
        }
    }
    Ok(())
}
