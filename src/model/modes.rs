//! Modal analysis of the damped model: natural frequencies, damping ratios, dominant DOFs.

use nalgebra::{Complex, DMatrix, DVector};

use super::{Model, StateSpace};

/// One complex mode pair of the damped system.
#[derive(Debug, Clone)]
pub struct Mode {
    /// Undamped natural frequency |λ|/2π (Hz).
    pub frequency_hz: f64,
    /// Damped frequency Im λ / 2π (Hz; 0 for an overdamped real pole).
    pub damped_frequency_hz: f64,
    /// Damping ratio −Re λ / |λ|.
    pub damping_ratio: f64,
    /// DOFs sorted by their share of the mode's kinetic energy (name, share 0..1), largest first.
    pub participation: Vec<(&'static str, f64)>,
}

/// The modes of `model`, sorted by natural frequency. Complex pairs are reported once (Im λ > 0);
/// real poles are reported individually.
pub fn modes(model: &Model) -> Vec<Mode> {
    let ss: StateSpace = model.state_space();
    let n = model.n_dofs();
    let names = model.kind.dof_names();
    let eig = ss.a.clone().complex_eigenvalues();
    let ac: DMatrix<Complex<f64>> = ss.a.map(|v| Complex::new(v, 0.0));
    let mut out = Vec::new();
    for lam in eig.iter() {
        if lam.im < -1e-9 * lam.norm() {
            continue;
        }
        let v = eigenvector(&ac, *lam);
        // Kinetic-energy share of each DOF: m_i |λ v_i|² (velocities = λ × displacements).
        let energy: Vec<f64> = (0..n)
            .map(|i| model.m[(i, i)] * (v[i] * lam).norm_sqr())
            .collect();
        let total: f64 = energy.iter().sum::<f64>().max(f64::MIN_POSITIVE);
        let mut participation: Vec<(&'static str, f64)> = energy
            .iter()
            .enumerate()
            .map(|(i, e)| (names[i], e / total))
            .collect();
        participation.sort_by(|a, b| b.1.total_cmp(&a.1));
        let w = lam.norm();
        out.push(Mode {
            frequency_hz: w / (2.0 * std::f64::consts::PI),
            damped_frequency_hz: lam.im.max(0.0) / (2.0 * std::f64::consts::PI),
            damping_ratio: if w > 0.0 { -lam.re / w } else { 1.0 },
            participation,
        });
    }
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    out
}

/// Eigenvector of `a` for eigenvalue `lam` by two steps of inverse iteration with a shift just
/// off the eigenvalue (so the LU factor is not exactly singular).
fn eigenvector(a: &DMatrix<Complex<f64>>, lam: Complex<f64>) -> DVector<Complex<f64>> {
    let n = a.nrows();
    let shift = lam + Complex::new(1e-9, 1e-9) * lam.norm().max(1.0);
    let m = a - DMatrix::identity(n, n) * shift;
    let lu = m.lu();
    let mut v = DVector::from_fn(n, |i, _| Complex::new(1.0 + 0.1 * i as f64, 0.3));
    for _ in 0..3 {
        match lu.solve(&v) {
            Some(x) => {
                let norm = x.norm();
                if norm == 0.0 || !norm.is_finite() {
                    break;
                }
                v = x / Complex::new(norm, 0.0);
            }
            None => break,
        }
    }
    v
}

/// Largest eigenvalue modulus of A (rad/s): sets the explicit-integrator stability limit.
pub fn spectral_radius(ss: &StateSpace) -> f64 {
    ss.a.clone()
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}
