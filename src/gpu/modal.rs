//! The real modal form of a discrete system for the GPU's modal kernel (shaders/fleet.wgsl), and
//! the conditioning gate suited to f32.
//!
//! Φ = W Λ W⁻¹ with Λ block diagonal (2×2 blocks: a scaled rotation per complex pair, a diagonal
//! pair of real eigenvalues); in z = W⁻¹ x̃ the recursion is z ← Λ z + Ĝ w, y = Ĉ z + D̃ w with
//! Ĝ = W⁻¹ Γ, Ĉ = C̃ W. The kernel stores Λ − I per block (for a complex pair μ = a + ib that is
//! (a − 1, b, −b, a − 1)), so that f32 rounds |μ − 1| ≪ 1 instead of |μ| ≈ 1: the eigenvalue moves
//! by ~ε₃₂|μ − 1| instead of ~ε₃₂, which the lightly damped modes amplify by 1/(1 − |μ|).
//!
//! The transform is computed in f64 (balancing by powers of two, the real Schur form for the
//! eigenvalues, inverse iteration for the vectors) and accepted when
//! * κ₁(W) ≤ [`KAPPA_MAX`] (1e3): Ĝ and Ĉ rounded to f32 then perturb the response by at most
//!   ~κ ε₃₂ ≈ 6e-5, well inside the engine's 1e-3;
//! * the residual ‖ΦW − WΛ‖ / (‖Φ‖‖W‖) ≤ 1e-10;
//! * the predicted f32 error max_k ε₃₂ |μ_k − 1| / (1 − |μ_k|) ≤ [`F32_SENSITIVITY_MAX`]: rounding
//!   a block's Λ − I moves μ_k by ~ε₃₂|μ_k − 1| (the block is already diagonal, so no eigenvector
//!   condition enters), and a mode's response changes by that over its distance from the unit
//!   circle, ≈ ε₃₂/ζ_k for a mode of damping ratio ζ_k; 1e-4 admits ζ ≳ 1e-3.
//!
//! Otherwise the dense kernel (shaders/step.wgsl) runs the system. This is independent of the
//! batched CPU engine's own transform (whose gate is set for f64), by design of the layering.

use nalgebra::DMatrix;

use crate::engine::DiscreteSystem;

/// Largest accepted 1-norm condition number of the balanced, unit-column modal matrix.
pub const KAPPA_MAX: f64 = 1e3;
/// Largest accepted relative residual of the transform.
pub const RESIDUAL_MAX: f64 = 1e-10;
/// Largest accepted predicted relative error of a mode from rounding Λ − I to f32.
pub const F32_SENSITIVITY_MAX: f64 = 1e-4;

/// The real modal form of a system, in f64.
#[derive(Debug, Clone)]
pub struct ModalForm {
    /// Physical states n; the modal states are 2·blocks ≥ n (an odd n pads one zero state).
    pub n: usize,
    /// Per 2×2 block: Λ_b − I as [b00, b01, b10, b11].
    pub blocks: Vec<[f64; 4]>,
    /// Ĝ = W⁻¹ Γ (2·blocks × m columns of w, in the system's column order).
    pub g: DMatrix<f64>,
    /// Ĉ = C̃ W (p × 2·blocks).
    pub c: DMatrix<f64>,
    pub kappa: f64,
    pub residual: f64,
    pub sensitivity: f64,
}

/// Why a system runs dense, with the figures.
#[derive(Debug, Clone)]
pub struct Refused {
    pub why: String,
}

fn refuse<T>(why: impl Into<String>) -> Result<T, Refused> {
    Err(Refused { why: why.into() })
}

/// The modal form of `sys`, or why the f32 modal kernel should not run it.
pub fn modal_form(sys: &DiscreteSystem) -> Result<ModalForm, Refused> {
    let n = sys.n_states();
    let dec =
        crate::engine::modal::decompose(&sys.phi).map_err(|e| Refused { why: e.to_string() })?;
    let (kappa, residual) = (dec.kappa, dec.residual);
    let mut lam = dec.blocks;
    if n % 2 == 1 {
        // The padding state of a lone real eigenvalue's block stays put (Λ − I = 0 there).
        lam.last_mut().expect("a block")[3] = 1.0;
    }
    let ns = n + n % 2;
    let eps32 = f32::EPSILON as f64;
    let mut sensitivity = 0.0f64;
    for s in 0..n {
        let (b, r) = (s / 2, s % 2);
        let m = lam[b];
        let (mag, dist) = if s < 2 * dec.n_pairs {
            let mag = (m[0] * m[0] + m[1] * m[1]).sqrt();
            (mag, ((m[0] - 1.0).powi(2) + m[1] * m[1]).sqrt())
        } else {
            let mu = if r == 0 { m[0] } else { m[3] };
            (mu.abs(), (mu - 1.0).abs())
        };
        let gap = (1.0 - mag).abs();
        sensitivity = sensitivity.max(eps32 * dist.max(f64::EPSILON) / gap);
    }
    if !(kappa <= KAPPA_MAX && residual <= RESIDUAL_MAX && sensitivity <= F32_SENSITIVITY_MAX) {
        return refuse(format!(
            "the modal transform is poorly conditioned for f32 (κ = {kappa:.2e}, at most \
             {KAPPA_MAX:.0e}; residual = {residual:.2e}, at most {RESIDUAL_MAX:.0e}; predicted \
             f32 error = {sensitivity:.2e}, at most {F32_SENSITIVITY_MAX:.0e})"
        ));
    }
    let (w, winv) = (dec.w, dec.winv);
    let m = sys.gamma.ncols();
    let mut g = DMatrix::<f64>::zeros(ns, m);
    g.rows_mut(0, n).copy_from(&(&winv * &sys.gamma));
    let p = sys.n_outputs();
    let mut c = DMatrix::<f64>::zeros(p, ns);
    c.columns_mut(0, n).copy_from(&(&sys.c * &w));
    let blocks = lam
        .iter()
        .map(|b| [b[0] - 1.0, b[1], b[2], b[3] - 1.0])
        .collect();
    Ok(ModalForm {
        n,
        blocks,
        g,
        c,
        kappa,
        residual,
        sensitivity,
    })
}
