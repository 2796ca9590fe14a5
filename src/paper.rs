//! The numbers Dumitriu (Sensors 2022, 22, 3290) prints, in one place: the measured means and
//! normal operating areas of Fig. 13 and the simulated-vs-measured differences of Table 2.
//! Table 1's parameters are the scenario defaults ([`crate::model::VehicleParams`]).
//!
//! Must not: compute anything from the model.

/// The constant speed of the 17 measured sequences (§3: "at the constant velocity of 137 km/h").
pub const MEASURED_SPEED_KMH: f64 = 137.0;
/// Measured means of §4, band-passed as in Fig. 13 (m/s²): B1, B2, Bw1, Bw2.
pub const MEASURED_MEAN: [f64; 4] = [1.56, 1.69, 1.44, 1.48];
/// Measured dispersion intervals (normal operating area) of Fig. 13 (m/s²).
pub const MEASURED_RANGE: [(f64, f64); 4] =
    [(1.38, 1.83), (1.38, 2.19), (1.09, 1.90), (1.13, 1.94)];
/// Table 2 as printed (%, unsigned): QN1, QN2 per point.
pub const TABLE2_QN1: [f64; 4] = [11.54, 10.65, 18.75, 20.27];
pub const TABLE2_QN2: [f64; 4] = [7.69, 8.87, 1.39, 3.38];
/// Signs implied by the printed values: the QN1/QN2 ratio of every simulated RMS must be
/// σ_QN2/σ_QN1 = 1.214 (a linear model), which fixes QN1 below the mean everywhere and QN2
/// above it on the frame and below it at the axle boxes (docs/model.md §6).
pub const TABLE2_SIGN_QN1: [f64; 4] = [-1.0, -1.0, -1.0, -1.0];
pub const TABLE2_SIGN_QN2: [f64; 4] = [1.0, 1.0, -1.0, -1.0];

/// The paper's simulated RMS implied by Table 2 (m/s²).
pub fn paper_simulated(qn2: bool) -> [f64; 4] {
    let (pct, sign) = if qn2 {
        (TABLE2_QN2, TABLE2_SIGN_QN2)
    } else {
        (TABLE2_QN1, TABLE2_SIGN_QN1)
    };
    let mut out = [0.0; 4];
    for i in 0..4 {
        out[i] = MEASURED_MEAN[i] * (1.0 + sign[i] * pct[i] / 100.0);
    }
    out
}

/// Largest rise of the B11 RMS the paper reports (§4, Figs 16 and 19) when the damper of
/// wheel 11 fails (%).
pub const B11_RISE_C11_FAILED_PCT: f64 = 41.0;
/// The same when the damper of wheel 22 fails (%).
pub const B11_RISE_C22_FAILED_PCT: f64 = 30.0;

/// The paper's measurement points (one side of the front bogie) under the 20-DOF and 15-DOF
/// names, in the order of [`MEASURED_MEAN`].
pub const POINTS: [(&str, &str); 4] = [
    ("B11", "B1"),
    ("B21", "B2"),
    ("Bw11", "Bw1"),
    ("Bw21", "Bw2"),
];

/// The normal operating area (min, max) of Fig. 13 (m/s²) of a point under either name.
pub fn normal_area(point: &str) -> Option<(f64, f64)> {
    POINTS
        .iter()
        .position(|p| p.0 == point || p.1 == point)
        .map(|i| MEASURED_RANGE[i])
}
