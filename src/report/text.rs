//! The report's small formatting helpers shared by its sections: percentages, AUCs with their
//! intervals, a sweep's runs and time, the pairs a `best2` feature used.

use crate::detect::{Damper, DetectResults};

/// "1088 runs, 16.0 s" of a sweep, saying which of its runs a resume found already there.
pub(super) fn runs_and_time(runs: u64, resumed: u64, seconds: f64) -> String {
    match resumed {
        0 => format!("{runs} runs, {seconds:.1} s"),
        r if r >= runs => format!("{runs} runs, all from the resumed sweep"),
        r => format!("{runs} runs, {r} of them from the resumed sweep, {seconds:.1} s"),
    }
}

/// `x` (a fraction) as a whole percentage: "25 %".
pub(super) fn pct(x: f64) -> String {
    format!("{:.0} %", 100.0 * x)
}

/// What `feature` is for damper `d`'s faults: for `best2`, the pairs it used at this damper's
/// levels (" (B21+Bw21 at 25 %, B21+Bw11 at 50–100 %)"), else nothing.
pub(super) fn pairs_of(res: &DetectResults, d: Damper, feature: &str) -> String {
    let mut runs: Vec<(String, Vec<f64>)> = Vec::new();
    for (r, c) in res.levels(d) {
        let Some(x) = res.feature(feature, c) else {
            continue;
        };
        let p = x.kind.pair();
        if p.is_empty() {
            continue;
        }
        match runs.last_mut() {
            Some((q, rs)) if *q == p => rs.push(r),
            _ => runs.push((p, vec![r])),
        }
    }
    if runs.is_empty() {
        return String::new();
    }
    if runs.len() == 1 {
        return format!(" ({})", runs[0].0);
    }
    let parts: Vec<String> = runs
        .iter()
        .map(|(p, rs)| {
            let (a, b) = (rs[0], rs[rs.len() - 1]);
            if rs.len() == 1 {
                format!("{p} at {}", pct(a))
            } else {
                format!("{p} at {}–{}", pct(a), pct(b))
            }
        })
        .collect();
    format!(" ({})", parts.join(", "))
}

/// AUC with its interval at 3 decimals.
pub(super) fn auc_ci(f: &crate::detect::FeatureResult) -> String {
    super::heldout::value(&f.auc_ci)
}
