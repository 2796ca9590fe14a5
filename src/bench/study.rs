//! The default study's wall time by stage, against its budget (`railfault bench --study`).

use super::render::cpu_model;

/// The time the default study may take on the 2-core CI machine (s): both sweeps, the held-out
/// analysis and the explorer.
pub const STUDY_BUDGET_S: f64 = 120.0;

/// Where a study's wall time went (s).
#[derive(Debug, Clone, PartialEq)]
pub struct StudyTimes {
    /// Runs of the realistic sweep.
    pub runs: u64,
    /// The engine that ran the sweeps (its one-line description).
    pub backend: String,
    /// The realistic sweep.
    pub sweep_s: f64,
    /// The idealized population: its sweep and its held-out analysis (`None` where the
    /// scenario is idealized already).
    pub ideal_s: Option<f64>,
    /// The sensor-set explorer, with every feature and with broadband features only.
    pub explore_s: f64,
    /// The whole study.
    pub total_s: f64,
}

impl StudyTimes {
    /// The rest: the track calibration, the ROC and held-out analysis, the figures and the
    /// report.
    pub fn rest_s(&self) -> f64 {
        (self.total_s - self.sweep_s - self.ideal_s.unwrap_or(0.0) - self.explore_s).max(0.0)
    }
}

/// The markdown table of `t`, measured with `threads` threads.
pub fn render_study_time(t: &StudyTimes, threads: usize) -> String {
    let mut s = String::from("# railfault bench --study\n\n");
    s.push_str(&format!(
        "Machine: {} ({threads} threads). The default study (`railfault study` on the embedded \
         scenario), run into a temporary folder and removed; engine: {}.\n\n",
        cpu_model(),
        t.backend
    ));
    s.push_str("| stage | s | share |\n|---|---:|---:|\n");
    let share = |x: f64| 100.0 * x / t.total_s.max(f64::MIN_POSITIVE);
    let mut row = |name: String, x: f64| {
        s.push_str(&format!("| {name} | {x:.1} | {:.0} % |\n", share(x)));
    };
    row(format!("realistic sweep ({} runs)", t.runs), t.sweep_s);
    if let Some(i) = t.ideal_s {
        row(
            "idealized population (its sweep and held-out analysis)".into(),
            i,
        );
    }
    row(
        "sensor-set explorer (every feature, then broadband only)".into(),
        t.explore_s,
    );
    row(
        "calibration, ROC and held-out analysis, figures, report".into(),
        t.rest_s(),
    );
    s.push_str(&format!("| **total** | **{:.1}** | 100 % |\n\n", t.total_s));
    let verdict = if t.total_s <= STUDY_BUDGET_S {
        format!("within the budget of {STUDY_BUDGET_S:.0} s")
    } else {
        format!(
            "{:.2}× the budget of {STUDY_BUDGET_S:.0} s",
            t.total_s / STUDY_BUDGET_S
        )
    };
    s.push_str(&format!(
        "- The study took {:.1} s: {verdict} (both sweeps, the analysis and the explorer, on the \
         2-core CI machine).\n",
        t.total_s
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Guards: the stages and the rest add up to the total, and the verdict compares the total
    /// with the budget.
    #[test]
    fn the_table_adds_up_and_judges_the_total() {
        let t = StudyTimes {
            runs: 5376,
            backend: "CPU".into(),
            sweep_s: 62.0,
            ideal_s: Some(46.3),
            explore_s: 100.5,
            total_s: 225.6,
        };
        assert!((t.rest_s() - (225.6 - 62.0 - 46.3 - 100.5)).abs() < 1e-9);
        let md = render_study_time(&t, 2);
        assert!(
            md.contains("| calibration, ROC and held-out analysis, figures, report | 16.8 | 7 % |"),
            "{md}"
        );
        assert!(md.contains("1.88× the budget of 120 s"), "{md}");
        let fast = StudyTimes {
            total_s: 119.0,
            sweep_s: 50.0,
            ideal_s: None,
            explore_s: 60.0,
            ..t
        };
        let md = render_study_time(&fast, 2);
        assert!(
            md.contains("within the budget of 120 s") && !md.contains("idealized"),
            "{md}"
        );
    }
}
