//! Exact discretisation of ẋ = A x + B u with a cubic-Hermite input hold.
//!
//! Over a step the input is the cubic through (u_n, u̇_n) and (u_{n+1}, u̇_{n+1}); since η and η̇
//! are known analytically this is O(h⁴) accurate, where a first-order hold is visibly off at the
//! axle boxes (docs/design.md §5; the figures in docs/engines.md). The state is shifted, x̃ = x − G₁u − H₁u̇, so each step needs
//! only the input at its own start:
//!   x̃_{n+1} = Φ x̃_n + Γ w_n,   y_n = C̃ x̃_n + D̃ w_n,   w_n = [u_n; u̇_n].
//! Derivation in docs/model.md §4.

use nalgebra::DMatrix;

use crate::model::StateSpace;

/// The discrete system one time step advances; shared by every run with the same damping.
#[derive(Debug, Clone)]
pub struct DiscreteSystem {
    /// Step (s).
    pub dt_s: f64,
    /// Φ = e^{Ah} (n × n).
    pub phi: DMatrix<f64>,
    /// Γ (n × 2m): columns act on [u; u̇].
    pub gamma: DMatrix<f64>,
    /// C̃ (p × n).
    pub c: DMatrix<f64>,
    /// D̃ (p × 2m).
    pub d: DMatrix<f64>,
    /// G₁ (n × m) and H₁ (n × m): x = x̃ + G₁u + H₁u̇ recovers the physical state.
    pub g1: DMatrix<f64>,
    pub h1: DMatrix<f64>,
    /// Output pairs (left, right) that mirror each other in the vehicle's plane of symmetry
    /// (`model::ModelKind::mirror_pairs`); the GPU engine accumulates the covariance of their
    /// half-sums and half-differences. Empty: none.
    pub mirror: Vec<(usize, usize)>,
}

impl DiscreteSystem {
    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.phi.nrows()
    }
    /// Number of inputs m (w has 2m entries).
    pub fn n_inputs(&self) -> usize {
        self.gamma.ncols() / 2
    }
    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
}

/// Discretises `ss` at step `dt_s`.
pub fn discretize(ss: &StateSpace, dt_s: f64) -> DiscreteSystem {
    let n = ss.n_states();
    let m = ss.b.ncols();
    let h = dt_s;
    // Augmented generator in scaled time s = τ/h: blocks [hA, hB, 0, 0, 0; 0, 0, I, 0, 0; ...].
    // Block (0, 1+j) of its exponential is ∫₀¹ e^{hA(1−s)} hB s^j/j! ds.
    let size = n + 4 * m;
    let mut z = DMatrix::zeros(size, size);
    z.view_mut((0, 0), (n, n)).copy_from(&(&ss.a * h));
    z.view_mut((0, n), (n, m)).copy_from(&(&ss.b * h));
    for j in 0..3 {
        z.view_mut((n + j * m, n + (j + 1) * m), (m, m))
            .fill_with_identity();
    }
    let e = z.exp();
    let phi = e.view((0, 0), (n, n)).into_owned();
    let fact = [1.0, 1.0, 2.0, 6.0];
    // P_j = ∫₀¹ e^{hA(1−s)} hB s^j ds.
    let p: Vec<DMatrix<f64>> = (0..4)
        .map(|j| e.view((0, n + j * m), (n, m)).into_owned() * fact[j])
        .collect();
    // Hermite basis: h00 = 1 − 3s² + 2s³, h10 = s − 2s² + s³, h01 = 3s² − 2s³, h11 = −s² + s³.
    let g0 = &p[0] - &p[2] * 3.0 + &p[3] * 2.0;
    let h0 = (&p[1] - &p[2] * 2.0 + &p[3]) * h;
    let g1 = &p[2] * 3.0 - &p[3] * 2.0;
    let h1 = (&p[3] - &p[2]) * h;
    let mut gamma = DMatrix::zeros(n, 2 * m);
    gamma
        .view_mut((0, 0), (n, m))
        .copy_from(&(&phi * &g1 + &g0));
    gamma
        .view_mut((0, m), (n, m))
        .copy_from(&(&phi * &h1 + &h0));
    let mut d = DMatrix::zeros(ss.n_outputs(), 2 * m);
    d.view_mut((0, 0), (ss.n_outputs(), m))
        .copy_from(&(&ss.c * &g1 + &ss.d));
    d.view_mut((0, m), (ss.n_outputs(), m))
        .copy_from(&(&ss.c * &h1));
    DiscreteSystem {
        dt_s,
        phi,
        gamma,
        c: ss.c.clone(),
        d,
        g1,
        h1,
        mirror: ss.mirror.clone(),
    }
}
