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

use nalgebra::{Complex, DMatrix, DVector};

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

/// Inverse iteration for the eigenvector of `a` at `mu` (unit 2-norm), orthogonal to `cluster`
/// (the vectors already found for eigenvalues within rounding of `mu`).
fn eigenvector(
    a: &DMatrix<f64>,
    mu: Complex<f64>,
    seed: usize,
    cluster: &[&DVector<Complex<f64>>],
) -> Option<DVector<Complex<f64>>> {
    let n = a.nrows();
    let scale = a.norm().max(f64::MIN_POSITIVE);
    let shift = mu + Complex::new(1.0, 1.0) * (8.0 * f64::EPSILON * scale);
    let mut m: DMatrix<Complex<f64>> = a.map(|v| Complex::new(v, 0.0));
    for i in 0..n {
        m[(i, i)] -= shift;
    }
    let lu = m.lu();
    let mut v = DVector::from_fn(n, |i, _| {
        let k = i + 3 * seed;
        Complex::new(
            1.0 + 0.37 * ((7 * k) % 11) as f64,
            0.21 * ((5 * k) % 13) as f64,
        )
    });
    for _ in 0..3 {
        v = lu.solve(&v)?;
        for u in cluster {
            let proj = u.dotc(&v);
            v -= *u * proj;
        }
        let nv = v.norm();
        if !nv.is_finite() || nv == 0.0 {
            return None;
        }
        v /= Complex::new(nv, 0.0);
    }
    Some(v)
}

/// The modal form of `sys`, or why the f32 modal kernel should not run it.
pub fn modal_form(sys: &DiscreteSystem) -> Result<ModalForm, Refused> {
    let n = sys.n_states();
    if n == 0 {
        return refuse("the system has no states");
    }
    let mut pb = sys.phi.clone();
    let dbal = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut pb);
    let Some(schur) = nalgebra::linalg::Schur::try_new(pb.clone(), f64::EPSILON, 10_000) else {
        return refuse("the real Schur form did not converge");
    };
    let eig = schur.complex_eigenvalues();
    let scale = pb.norm();
    let tol = 1e3 * f64::EPSILON * scale;
    let mut pairs: Vec<Complex<f64>> = eig.iter().filter(|e| e.im > tol).copied().collect();
    let mut reals: Vec<f64> = eig
        .iter()
        .filter(|e| e.im.abs() <= tol)
        .map(|e| e.re)
        .collect();
    if 2 * pairs.len() + reals.len() != n {
        return refuse("the eigenvalues do not split into conjugate pairs and real ones");
    }
    pairs.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    reals.sort_by(|a, b| a.total_cmp(b));
    let ns = n + n % 2;
    let mut wb = DMatrix::<f64>::zeros(n, n);
    let mut lam: Vec<[f64; 4]> = Vec::new();
    let mut found: Vec<(Complex<f64>, DVector<Complex<f64>>)> = Vec::new();
    let cluster_tol = 1e-9 * scale;
    let mut solve = |mu: Complex<f64>| -> Option<DVector<Complex<f64>>> {
        let near: Vec<&DVector<Complex<f64>>> = found
            .iter()
            .filter(|(m, _)| (m - mu).norm() <= cluster_tol)
            .map(|(_, v)| v)
            .collect();
        let v = eigenvector(&pb, mu, found.len(), &near)?;
        found.push((mu, v.clone()));
        Some(v)
    };
    let mut col = 0;
    for &mu in &pairs {
        let Some(v) = solve(mu) else {
            return refuse(format!("no eigenvector at {mu}"));
        };
        for i in 0..n {
            wb[(i, col)] = v[i].re;
            wb[(i, col + 1)] = v[i].im;
        }
        // Φ [vr vi] = [vr vi] [[a, b], [−b, a]] for μ = a + ib.
        lam.push([mu.re, mu.im, -mu.im, mu.re]);
        col += 2;
    }
    for (k, &mu) in reals.iter().enumerate() {
        let Some(mut v) = solve(Complex::new(mu, 0.0)) else {
            return refuse(format!("no eigenvector at {mu}"));
        };
        let imax = (0..n)
            .max_by(|&a, &b| v[a].norm().total_cmp(&v[b].norm()))
            .unwrap_or(0);
        let ph = v[imax].conj() / v[imax].norm();
        v *= ph;
        for i in 0..n {
            wb[(i, col)] = v[i].re;
        }
        if k % 2 == 0 {
            lam.push([mu, 0.0, 0.0, 1.0]);
        } else {
            lam.last_mut().expect("a block")[3] = mu;
        }
        col += 1;
    }
    for j in 2 * pairs.len()..n {
        let nj = wb.column(j).norm();
        if nj == 0.0 || !nj.is_finite() {
            return refuse("a zero eigenvector");
        }
        wb.column_mut(j).unscale_mut(nj);
    }
    let Some(wbinv) = wb.clone().try_inverse() else {
        return refuse("the modal matrix is singular");
    };
    let norm1 = |m: &DMatrix<f64>| {
        (0..m.ncols())
            .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let kappa = norm1(&wb) * norm1(&wbinv);
    let mut lm = DMatrix::<f64>::zeros(n, n);
    for (b, m) in lam.iter().enumerate() {
        for (r, c, v) in [(0, 0, m[0]), (0, 1, m[1]), (1, 0, m[2]), (1, 1, m[3])] {
            if 2 * b + r < n && 2 * b + c < n {
                lm[(2 * b + r, 2 * b + c)] = v;
            }
        }
    }
    let residual = (&pb * &wb - &wb * &lm).norm() / (scale * wb.norm());
    let eps32 = f32::EPSILON as f64;
    let mut sensitivity = 0.0f64;
    for s in 0..n {
        let (b, r) = (s / 2, s % 2);
        let m = lam[b];
        let (mag, dist) = if s < 2 * pairs.len() {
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
    // Undo the balancing exactly: W = D W_b, W⁻¹ = W_b⁻¹ D⁻¹.
    let mut w = wb;
    let mut winv = wbinv;
    for i in 0..n {
        w.row_mut(i).scale_mut(dbal[i]);
        winv.column_mut(i).unscale_mut(dbal[i]);
    }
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
