//! Calibration of the track against the measurement: the cross-level ratio and the mean track
//! σ that bring the healthy vehicle's RMS at B11, B21, Bw11, Bw21 to the measured means of the
//! paper's Table 2 (17 sequences of one coach: they calibrate track and speed, not fleet spread).
//!
//! For a fixed ratio every RMS is proportional to σ, so the best σ for a ratio follows in closed
//! form (the geometric mean of measured / predicted-per-mm) and only the ratio is searched.
//! Exact stationary spectral RMS of the scenario's vehicle at the measurement's speed (137 km/h,
//! whatever the sweep's duty cycle) and mean payload. Must not: write files or print (the report does).

use crate::jobs;
use crate::model::{DampingFactors, ModelKind};
use crate::paper::MEASURED_MEAN;
use crate::scenario::Scenario;

/// One candidate cross-level ratio.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationRow {
    pub ratio: f64,
    /// The σ per rail (mm, mean over the fleet's track sections) that fits best at this ratio.
    pub sigma_mm: f64,
    /// Predicted healthy RMS at B11, B21, Bw11, Bw21 at that σ (m/s²).
    pub rms: [f64; 4],
    /// RMS of the relative (log) misfit over the four points.
    pub misfit: f64,
}

/// The fit of each ratio in `ratios` for the vehicle of `sc`.
pub fn calibrate(sc: &Scenario, ratios: &[f64]) -> Vec<CalibrationRow> {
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
            let ss = jobs::run_state_space(&s).expect("the calibration vehicle is valid");
            let per_mm = jobs::spectral_rms(&s, &ss);
            let log_gap: Vec<f64> = (0..4)
                .map(|p| (MEASURED_MEAN[p] / per_mm[p]).ln())
                .collect();
            let ln_sigma = log_gap.iter().sum::<f64>() / 4.0;
            let misfit = (log_gap.iter().map(|g| (g - ln_sigma).powi(2)).sum::<f64>() / 4.0).sqrt();
            let sigma_mm = ln_sigma.exp();
            CalibrationRow {
                ratio,
                sigma_mm,
                rms: std::array::from_fn(|p| per_mm[p] * sigma_mm),
                misfit,
            }
        })
        .collect()
}

/// The ratio (to 0.0025, in 0 ..= 0.7) whose best σ fits the measured means best.
pub fn best_fit(sc: &Scenario) -> CalibrationRow {
    let best_of = |rows: Vec<CalibrationRow>| {
        rows.into_iter()
            .min_by(|a, b| a.misfit.total_cmp(&b.misfit))
            .expect("ratios given")
    };
    let coarse: Vec<f64> = (0..=28).map(|i| i as f64 * 0.025).collect();
    let c = best_of(calibrate(sc, &coarse)).ratio;
    let fine: Vec<f64> = (-10..=10)
        .map(|i| c + i as f64 * 0.0025)
        .filter(|r| (0.0..=0.7).contains(r))
        .collect();
    best_of(calibrate(sc, &fine))
}

/// The ratios the report shows: 0 (the paper) to the literature's amplitude.
pub const RATIOS: [f64; 10] = [0.0, 0.1, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.69];
