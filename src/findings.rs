//! Typed findings: what the physics services compute (`jobs::calibration`, `reproduce`) and
//! the reports render. Every number and every data-dependent sentence
//! of the paper reproduction and of the study's calibration table is a field here.
//!
//! Must not: compute anything (the services fill these), print or touch files.

use crate::scenario::Scenario;

/// One candidate cross-level ratio of the track calibration.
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

/// The calibration table of a study: the shown ratios, the best fit and the scenario's own
/// ratio, each with its fitted σ, predicted RMS and misfit.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// One row per ratio, ascending.
    pub rows: Vec<CalibrationRow>,
    /// The ratio whose σ fits the measured means best.
    pub best: CalibrationRow,
    /// The scenario's cross-level ratio (one of `rows`).
    pub scenario_ratio: f64,
}

impl Calibration {
    /// Whether `row` is the best fit, and whether it is the scenario's ratio.
    pub fn marks(&self, row: &CalibrationRow) -> (bool, bool) {
        (
            (row.ratio - self.best.ratio).abs() < 1e-9,
            (row.ratio - self.scenario_ratio).abs() < 1e-9,
        )
    }
}

/// The frame point (0: B11, 1: B21) each front damper c11, c12, c21, c22 acts on most: the
/// pairs the signature tables show.
pub const SIGNATURE_POINTS: [usize; 4] = [0, 1, 1, 0];

/// Our Table 2 for one track quality: per point B11, B21, Bw11, Bw21 (m/s²).
#[derive(Debug, Clone, PartialEq)]
pub struct Table2Ours {
    /// Exact stationary RMS (the mean over random-phase realizations).
    pub spectral: [f64; 4],
    /// One time-domain realization, as the paper used.
    pub one_realization: [f64; 4],
}

/// Figs 16–20: the 20-DOF spectral RMS as one front damper loses its damping.
#[derive(Debug, Clone, PartialEq)]
pub struct FailureCurve {
    /// The failed damper (0..4: c11, c12, c21, c22).
    pub damper: usize,
    /// Per loss of [`PaperReproduction::losses`], the RMS at all eight points (B11, B21, Bw11,
    /// Bw21, B12, B22, Bw12, Bw22; m/s²).
    pub rms: Vec<[f64; 8]>,
    /// The smallest loss at which B11 or B21 leaves its normal operating area from above, with
    /// the point (0: B11, 1: B21); none up to the largest loss.
    pub first_above: Option<(f64, usize)>,
}

/// The failure signature at 100 % loss at one bogie roll inertia.
#[derive(Debug, Clone, PartialEq)]
pub struct RollInertiaRow {
    /// J_bφ (kg m²).
    pub inertia: f64,
    /// Per damper c11..c22, the RMS increase (%) at its [`SIGNATURE_POINTS`] point over the
    /// healthy vehicle of the same inertia.
    pub increase_pct: [f64; 4],
}

/// The failure signatures on one variant of the paper's bogie and track.
#[derive(Debug, Clone, PartialEq)]
pub struct RealismVariant {
    pub name: &'static str,
    pub secondary_lateral_base_m: f64,
    pub cross_level_ratio: f64,
    /// Per damper c11..c22, the RMS increase (%) at its [`SIGNATURE_POINTS`] point at 50 % and
    /// at 100 % loss.
    pub increase_pct: [(f64, f64); 4],
    /// Per damper, the increase at 100 % loss minus the paper model's (the first variant's),
    /// in percentage points.
    pub shift_pp: [f64; 4],
    /// Whether at 100 % loss every damper raises its signature point more than the other front
    /// frame point (the paper's pattern: dampers 11/22 act on B11, 12/21 on B21).
    pub pattern_holds: bool,
}

/// `railfault reproduce`: the paper's Table 2, Figs 13 and 16–20, the roll-inertia
/// sensitivity and the realism variants, computed on `scenario`.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperReproduction {
    /// The scenario every number was computed on (at the measurement's speed).
    pub scenario: Scenario,
    /// Table 2 for QN1 and QN2.
    pub table2: [Table2Ours; 2],
    /// The largest difference between |ours (spectral)| − measured mean and the printed Table 2
    /// value (percentage points).
    pub table2_worst_gap_pp: f64,
    /// The largest |one realization − spectral| over the points and qualities, in % of the
    /// spectral RMS.
    pub one_realization_max_dev_pct: f64,
    /// The (quality, point) pairs whose spectral RMS lies outside the measured dispersion
    /// interval of Fig. 13 (0: QN1, 1: QN2; points as in Table 2).
    pub outside_measured_range: Vec<(usize, usize)>,
    /// Whether both frame points' spectral RMS exceed both axle boxes', for both qualities.
    pub frame_above_axle_box: bool,
    /// The damping losses of Figs 16–20 (0 = healthy, ascending).
    pub losses: Vec<f64>,
    /// One curve per front damper.
    pub failure: Vec<FailureCurve>,
    /// Whether at the largest loss every damper raises its signature point
    /// ([`SIGNATURE_POINTS`]) more than the other front frame point.
    pub failure_pattern_holds: bool,
    /// Whether the B11 increase at the largest loss of c11 and of c22 is below the paper's
    /// (41 % and 30 %).
    pub b11_rise_below_paper: bool,
    /// The largest |change| (%) of Bw11 or Bw21 from healthy to the largest loss, any damper.
    pub axle_box_max_change_pct: f64,
    /// Whether every axle-box RMS of Fig. 20 lies inside its normal operating area.
    pub axle_boxes_inside: bool,
    /// The roll-inertia sensitivity, ascending in inertia.
    pub roll_inertia: Vec<RollInertiaRow>,
    /// The mean over the four dampers of the signature at the largest inertia over that at the
    /// smallest.
    pub roll_inertia_signature_ratio: f64,
    /// The realism variants: the paper's model, the secondary at ±b_s, independent rails, both.
    pub realism: Vec<RealismVariant>,
    /// The largest |shift| of a signature at 100 % loss from the paper's model, over the
    /// variants (percentage points).
    pub realism_max_shift_pp: f64,
    /// Whether [`RealismVariant::pattern_holds`] on every variant.
    pub realism_pattern_holds: bool,
}
