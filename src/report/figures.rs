//! Figures shared by several commands.

use super::chart::{LineChart, Series};
use crate::engine::reference::History;
use crate::scenario::Scenario;

/// Accelerations of one run against time, one series per point.
pub fn time_history(sc: &Scenario, hist: &History, names: &[&str]) -> String {
    let mut chart = LineChart::new(format!(
        "Accelerations, {}-DOF, σ = {} mm, {} km/h",
        sc.run.model.label(),
        sc.sigma_mm(),
        sc.run.speed_kmh
    ))
    .x_label("time [s]")
    .y_label("acceleration [m/s²]");
    for (p, n) in names.iter().enumerate() {
        let pts = hist
            .t_s
            .iter()
            .zip(&hist.y)
            .map(|(t, y)| (*t, y[p]))
            .collect();
        chart = chart.series(Series::new(*n, pts));
    }
    chart.to_svg()
}
