//! Calibration of the track against the measurement: the cross-level ratio and the mean track
//! σ that bring the healthy vehicle's RMS at B11, B21, Bw11, Bw21 to the measured means of the
//! paper's Table 2 (17 sequences of one coach: they calibrate track and speed, not fleet spread).
//!
//! For a fixed ratio every RMS is proportional to σ, so the best σ for a ratio follows in closed
//! form (the geometric mean of measured / predicted-per-mm) and only the ratio is searched.
//! Exact stationary spectral RMS of the scenario's vehicle at the measurement's speed (137 km/h,
//! whatever the sweep's duty cycle) and mean payload. Must not: write files or print (the study
//! report renders the [`Calibration`] it returns).

use crate::findings::{Calibration, CalibrationRow};
use crate::jobs;
use crate::model::{DampingFactors, ModelKind};
use crate::paper::MEASURED_MEAN;
use crate::scenario::Scenario;

/// The fit of each ratio in `ratios` for the vehicle of `sc`.
pub fn calibrate(sc: &Scenario, ratios: &[f64]) -> anyhow::Result<Vec<CalibrationRow>> {
    let mut base = sc.clone();
    base.run.model = ModelKind::Dof20;
    base.run.speed_kmh = crate::paper::MEASURED_SPEED_KMH;
    base.damping = DampingFactors::HEALTHY;
    base.track.sigma_mm = Some(1.0);
    base.vehicle = jobs::fleet::with_payload(sc.vehicle.clone(), sc.fleet.payload_kg.mean());
    ratios
        .iter()
        .map(|&ratio| {
            let mut s = base.clone();
            s.track.cross_level_ratio = ratio;
            let ss = jobs::run_state_space(&s)?;
            let per_mm = jobs::spectral_rms(&s, &ss);
            let log_gap: Vec<f64> = (0..4)
                .map(|p| (MEASURED_MEAN[p] / per_mm[p]).ln())
                .collect();
            let ln_sigma = log_gap.iter().sum::<f64>() / 4.0;
            let misfit = (log_gap.iter().map(|g| (g - ln_sigma).powi(2)).sum::<f64>() / 4.0).sqrt();
            let sigma_mm = ln_sigma.exp();
            Ok(CalibrationRow {
                ratio,
                sigma_mm,
                rms: std::array::from_fn(|p| per_mm[p] * sigma_mm),
                misfit,
            })
        })
        .collect()
}

/// The ratio (to 0.0025, in 0 ..= 0.7) whose best σ fits the measured means best.
pub fn best_fit(sc: &Scenario) -> anyhow::Result<CalibrationRow> {
    // Both grids hold at least one ratio (the coarse one 0 ..= 0.7, the fine one its centre).
    let best_of = |rows: Vec<CalibrationRow>| {
        rows.into_iter()
            .min_by(|a, b| a.misfit.total_cmp(&b.misfit))
            .ok_or_else(|| anyhow::anyhow!("no cross-level ratio to calibrate"))
    };
    let coarse: Vec<f64> = (0..=28).map(|i| i as f64 * 0.025).collect();
    let c = best_of(calibrate(sc, &coarse)?)?.ratio;
    let fine: Vec<f64> = (-10..=10)
        .map(|i| c + i as f64 * 0.0025)
        .filter(|r| (0.0..=0.7).contains(r))
        .collect();
    best_of(calibrate(sc, &fine)?)
}

/// The ratios the report shows: 0 (the paper) to the literature's amplitude.
pub const RATIOS: [f64; 10] = [0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.69];

/// The calibration of a study's scenario; none where it does not apply (an idealized scenario,
/// whose rails are identical, or a sweep on another model than the 20-DOF one the measurement
/// calibrates).
pub fn study_calibration(sc: &Scenario) -> anyhow::Result<Option<Calibration>> {
    if sc.is_idealized() || sc.sweep.model != ModelKind::Dof20 {
        return Ok(None);
    }
    let mut ratios = RATIOS.to_vec();
    let best = best_fit(sc)?;
    for r in [best.ratio, sc.track.cross_level_ratio] {
        if !ratios.iter().any(|x| (x - r).abs() < 1e-9) {
            ratios.push(r);
        }
    }
    ratios.sort_by(f64::total_cmp);
    Ok(Some(Calibration {
        rows: calibrate(sc, &ratios)?,
        best,
        scenario_ratio: sc.track.cross_level_ratio,
    }))
}
