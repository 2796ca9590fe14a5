//! Figures shared by several commands.

use super::chart::{LineChart, Series};
use crate::scenario::Scenario;

/// Accelerations of one run against time: `y[k][p]` is point `p` at time `t_s[k]`, one series
/// per point of `names`.
pub fn time_history(sc: &Scenario, t_s: &[f64], y: &[Vec<f64>], names: &[&str]) -> String {
    let mut chart = LineChart::new(format!(
        "Accelerations, {}-DOF, σ = {} mm, {} km/h",
        sc.run.model.label(),
        sc.sigma_mm(),
        sc.run.speed_kmh
    ))
    .x_label("time [s]")
    .y_label("acceleration [m/s²]");
    for (p, n) in names.iter().enumerate() {
        let pts = t_s.iter().zip(y).map(|(t, y)| (*t, y[p])).collect();
        chart = chart.series(Series::new(*n, pts));
    }
    chart.to_svg()
}
