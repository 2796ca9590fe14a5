//! Rates a fleet manager plans with: false alarms per vehicle per year and the delay to the
//! first alarm, derived from the held-out per-decision rates of the N-window aggregation for a
//! stated duty (windows recorded per vehicle per day).
//!
//! Assumptions (the report states them): a vehicle records `windows_per_day` usable windows a
//! day, every day of the year; decisions are made on consecutive non-overlapping groups of N
//! windows; decisions are independent, which the slow nuisances (a vehicle's own tolerances and
//! track) make optimistic for the delay and leave the yearly false-alarm count's mean unchanged.
//!
//! Must not: compute rates of its own beyond this arithmetic, or print.

use serde::Serialize;

use super::{Damper, Interval, ModeResult};

/// One decision length's rates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DutyRow {
    pub windows: usize,
    pub decisions_per_day: f64,
    /// Monitor false alarms per vehicle per year (the interval scaled from the rate's).
    pub false_alarms_per_year: Interval,
    /// Per damper at the given loss: expected days from the fault to the monitor's first alarm
    /// (1 / Pd decisions), with the interval from Pd's.
    pub delay_days: Vec<(Damper, Interval)>,
}

/// The duty table of `m` at loss `reduction` for `windows_per_day`.
pub fn duty(m: &ModeResult, windows_per_day: f64, reduction: f64) -> Vec<DutyRow> {
    m.aggregation
        .iter()
        .map(|a| {
            let per_day = windows_per_day / a.windows as f64;
            let scale = |x: f64| 365.0 * per_day * x;
            let delay = |pd: f64| {
                if pd > 0.0 {
                    1.0 / (pd * per_day)
                } else {
                    f64::INFINITY
                }
            };
            DutyRow {
                windows: a.windows,
                decisions_per_day: per_day,
                false_alarms_per_year: Interval {
                    value: scale(a.monitor_pfa.value),
                    lo: scale(a.monitor_pfa.lo),
                    hi: scale(a.monitor_pfa.hi),
                },
                delay_days: a
                    .dampers
                    .iter()
                    .filter_map(|d| {
                        let (_, _, pd) = d.pd.iter().find(|p| (p.0 - reduction).abs() < 1e-9)?;
                        Some((
                            d.damper,
                            Interval {
                                value: delay(pd.value),
                                lo: delay(pd.hi),
                                hi: delay(pd.lo),
                            },
                        ))
                    })
                    .collect(),
            }
        })
        .collect()
}
