//! What the study hands its report beyond the analysis: the scenario, the sweep's runs and
//! time, the idealized population, the explorer's results and the calibration.

use crate::detect::findings::StudyFindings;
use crate::detect::DetectResults;
use crate::scenario::Scenario;

/// What the study adds to a plain `roc` run.
pub struct StudyContext {
    pub scenario: Scenario,
    pub sweep_seconds: f64,
    pub runs: u64,
    /// Of `runs`, those already in the sweep the study resumed (`sweep_seconds` did not run
    /// them).
    pub resumed_runs: u64,
    /// The engine that ran the sweep.
    pub backend: String,
    /// The idealized population of the same scenario, analysed alike (none when the scenario
    /// is the idealized one).
    pub ideal: Option<IdealRun>,
    /// Which sensors to buy: the explorer on this population's every sensor.
    pub exploration: Option<crate::detect::explore::Exploration>,
    /// The same with broadband features only (none where the sweep has no other features).
    pub broadband: Option<crate::detect::explore::Exploration>,
    /// Seconds the explorer took, both explorations together.
    pub explore_seconds: f64,
    /// The track calibration against the paper's measurements (none for the idealized
    /// scenario or a 15-DOF sweep).
    pub calibration: Option<crate::findings::Calibration>,
}

/// The study's idealized population: its results, runs and time.
pub struct IdealRun {
    pub results: DetectResults,
    /// What the report states about `results`.
    pub findings: StudyFindings,
    pub runs: u64,
    /// Of `runs`, those already in the resumed sweep.
    pub resumed_runs: u64,
    pub seconds: f64,
}
