//! The real modal decomposition Φ W = W Λ of a discrete system, shared by the batched CPU
//! engine's modal kernel and the GPU's f32 modal kernel; each applies its own acceptance gate
//! (conditioning, residual, the sensitivity of its precision) to what this returns.
//!
//! Φ is balanced by powers of two (exact: Φ_b = D⁻¹ Φ D, so W = D W_b), its eigenvalues come
//! from the real Schur form, and each eigenvector from inverse iteration. Λ is block diagonal:
//! one 2×2 block [[a, b], [−b, a]] per conjugate pair a ± ib (its two columns the real and
//! imaginary parts of the unit complex eigenvector), then the real eigenvalues two per diagonal
//! block (unit columns).

use nalgebra::{Complex, DMatrix, DVector};

/// What [`decompose`] found.
pub(crate) struct Decomposition {
    /// W with the balancing undone.
    pub w: DMatrix<f64>,
    /// W⁻¹ with the balancing undone.
    pub winv: DMatrix<f64>,
    /// Λ's 2×2 blocks, row-major [a, b, c, d]: the conjugate pairs, then the reals two per
    /// block (with an odd state count the last block's d is 0).
    pub blocks: Vec<[f64; 4]>,
    /// Conjugate pairs (the first `n_pairs` blocks).
    pub n_pairs: usize,
    /// κ₁(W_b) = ‖W_b‖₁ ‖W_b⁻¹‖₁.
    pub kappa: f64,
    /// ‖Φ_b W_b − W_b Λ‖_F / (‖Φ_b‖_F ‖W_b‖_F).
    pub residual: f64,
    /// ‖Φ_b‖_F.
    pub scale: f64,
    /// Per state column j: ‖W_b e_j‖ ‖e_jᵀ W_b⁻¹‖ (the eigenvalue's condition number).
    pub cond: Vec<f64>,
}

/// Inverse iteration for the eigenvector of `a` at eigenvalue `mu` (unit 2-norm), from start
/// vector number `seed`, kept orthogonal to `cluster` (the unit eigenvectors already found for
/// eigenvalues within rounding of `mu`: a repeated eigenvalue gets an orthonormal basis of its
/// eigenspace; the residual check refuses the result if the eigenvalues were in fact distinct
/// with skewed vectors).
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

/// Why a transition matrix has no modal decomposition (the dense kernels take it instead).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoModalForm {
    #[error("the system has no states")]
    NoStates,
    #[error("the real Schur form did not converge")]
    NoSchurForm,
    #[error("eigenvalues do not split into conjugate pairs and real ones")]
    Unpaired,
    #[error("no eigenvector at {0}")]
    NoEigenvector(Complex<f64>),
    #[error("a zero eigenvector")]
    ZeroEigenvector,
    #[error("the modal matrix is singular")]
    Singular,
}

/// The modal decomposition of `phi`, or why there is none.
pub(crate) fn decompose(phi: &DMatrix<f64>) -> Result<Decomposition, NoModalForm> {
    let n = phi.nrows();
    if n == 0 {
        return Err(NoModalForm::NoStates);
    }
    let mut pb = phi.clone();
    let dbal = nalgebra::linalg::balancing::balance_parlett_reinsch(&mut pb);
    let Some(schur) = nalgebra::linalg::Schur::try_new(pb.clone(), f64::EPSILON, 10_000) else {
        return Err(NoModalForm::NoSchurForm);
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
        return Err(NoModalForm::Unpaired);
    }
    pairs.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    reals.sort_by(|a, b| a.total_cmp(b));
    let mut wb = DMatrix::<f64>::zeros(n, n);
    let mut blocks = Vec::new();
    let mut col = 0;
    let mut found: Vec<(Complex<f64>, DVector<Complex<f64>>)> = Vec::new();
    let cluster_tol = 1e-9 * scale;
    let mut solve = |mu: Complex<f64>| {
        let near: Vec<&DVector<Complex<f64>>> = found
            .iter()
            .filter(|(m, _)| (m - mu).norm() <= cluster_tol)
            .map(|(_, v)| v)
            .collect();
        let v = eigenvector(&pb, mu, found.len(), &near)?;
        found.push((mu, v.clone()));
        Some(v)
    };
    for &mu in &pairs {
        let Some(v) = solve(mu) else {
            return Err(NoModalForm::NoEigenvector(mu));
        };
        for i in 0..n {
            wb[(i, col)] = v[i].re;
            wb[(i, col + 1)] = v[i].im;
        }
        // Φ [vr vi] = [vr vi] [[a, b], [−b, a]] for μ = a + ib.
        blocks.push([mu.re, mu.im, -mu.im, mu.re]);
        col += 2;
    }
    for (k, &mu) in reals.iter().enumerate() {
        let Some(mut v) = solve(Complex::new(mu, 0.0)) else {
            return Err(NoModalForm::NoEigenvector(Complex::new(mu, 0.0)));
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
            blocks.push([mu, 0.0, 0.0, 0.0]);
        } else {
            blocks.last_mut().expect("a block")[3] = mu;
        }
        col += 1;
    }
    // Unit columns for the reals; a pair's two columns share the scale of their complex vector
    // (already of unit norm), which keeps its block a scaled rotation.
    for j in 2 * pairs.len()..n {
        let nj = wb.column(j).norm();
        if nj == 0.0 || !nj.is_finite() {
            return Err(NoModalForm::ZeroEigenvector);
        }
        wb.column_mut(j).unscale_mut(nj);
    }
    let Some(wbinv) = wb.clone().try_inverse() else {
        return Err(NoModalForm::Singular);
    };
    let norm1 = |m: &DMatrix<f64>| {
        (0..m.ncols())
            .map(|j| m.column(j).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let kappa = norm1(&wb) * norm1(&wbinv);
    let mut lam = DMatrix::<f64>::zeros(n, n);
    for (b, m) in blocks.iter().enumerate() {
        for (r, c, v) in [(0, 0, m[0]), (0, 1, m[1]), (1, 0, m[2]), (1, 1, m[3])] {
            if 2 * b + r < n && 2 * b + c < n {
                lam[(2 * b + r, 2 * b + c)] = v;
            }
        }
    }
    let residual = (&pb * &wb - &wb * &lam).norm() / (scale * wb.norm());
    let cond = (0..n)
        .map(|j| wb.column(j).norm() * wbinv.row(j).norm())
        .collect();
    // Undo the balancing exactly: W = D W_b, W⁻¹ = W_b⁻¹ D⁻¹.
    let mut w = wb;
    let mut winv = wbinv;
    for i in 0..n {
        w.row_mut(i).scale_mut(dbal[i]);
        winv.column_mut(i).unscale_mut(dbal[i]);
    }
    Ok(Decomposition {
        w,
        winv,
        blocks,
        n_pairs: pairs.len(),
        kappa,
        residual,
        scale,
        cond,
    })
}
