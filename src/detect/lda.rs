//! Gaussian classifier with a pooled covariance (linear discriminant analysis), equal priors.
//! Used two ways: as Fisher's two-class discriminant ([`fisher`]: `best2`, the held-out pair and
//! set scores) and as the isolation classifier ([`super::isolation::Isolator`]); both assemble
//! their samples through [`Lda::fit_rows`].

use nalgebra::{DMatrix, DVector};

/// A fitted classifier: per class the linear discriminant δ_k(x) = xᵀΣ⁻¹μ_k − ½ μ_kᵀΣ⁻¹μ_k.
pub(crate) struct Lda {
    /// Σ⁻¹μ_k per class.
    weights: Vec<DVector<f64>>,
    /// −½ μ_kᵀΣ⁻¹μ_k per class.
    offsets: Vec<f64>,
}

impl Lda {
    /// Fit on row-major samples `x` (`dim` values each) with class `labels` in 0..n_classes.
    ///
    /// Σ is the pooled within-class covariance (divisor N − K, at least 1), regularised to
    /// Σ + λI with λ = 1e-6·tr(Σ)/dim + 1e-12. `None` if a class has no sample or the shapes
    /// disagree.
    pub(crate) fn fit(dim: usize, x: &[f64], labels: &[usize], n_classes: usize) -> Option<Lda> {
        if dim == 0 || x.len() != dim * labels.len() || labels.iter().any(|&l| l >= n_classes) {
            return None;
        }
        // The class sums and the centred cross-products in flat buffers, row by row (no vector
        // per row): the same operations in the same order as the vector form, so the same bits.
        let mut sums = vec![0.0; n_classes * dim];
        let mut counts = vec![0usize; n_classes];
        for (row, &l) in x.chunks_exact(dim).zip(labels) {
            for (s, &v) in sums[l * dim..(l + 1) * dim].iter_mut().zip(row) {
                *s += v;
            }
            counts[l] += 1;
        }
        if counts.contains(&0) {
            return None;
        }
        for (s, &n) in sums.chunks_exact_mut(dim).zip(&counts) {
            for v in s.iter_mut() {
                *v /= n as f64;
            }
        }
        let means = sums;
        // Column-major, as DMatrix stores it: cov[i + j·dim] = Σ d_i d_j.
        let mut cov = vec![0.0; dim * dim];
        let mut d = vec![0.0; dim];
        for (row, &l) in x.chunks_exact(dim).zip(labels) {
            for ((d, &v), &m) in d.iter_mut().zip(row).zip(&means[l * dim..(l + 1) * dim]) {
                *d = v - m;
            }
            for (j, &dj) in d.iter().enumerate() {
                for (c, &di) in cov[j * dim..(j + 1) * dim].iter_mut().zip(&d) {
                    *c += dj * di;
                }
            }
        }
        let means: Vec<DVector<f64>> = means
            .chunks_exact(dim)
            .map(DVector::from_column_slice)
            .collect();
        let dof = labels.len().saturating_sub(n_classes).max(1);
        Self::from_moments(means, DMatrix::from_vec(dim, dim, cov), dof)
    }

    /// The classifier of the class means and the pooled sum of centred cross-products `cov`
    /// (divided here by `dof`), regularised as [`Lda::fit`] says.
    fn from_moments(means: Vec<DVector<f64>>, mut cov: DMatrix<f64>, dof: usize) -> Option<Lda> {
        let dim = cov.nrows();
        cov /= dof as f64;
        let mut lambda = 1e-6 * cov.trace() / dim as f64 + 1e-12;
        // λ dominates rounding in Σ, so the first try succeeds for finite data; the retries only
        // guard against pathological scales.
        for _ in 0..6 {
            let reg = &cov + DMatrix::<f64>::identity(dim, dim) * lambda;
            if let Some(chol) = reg.cholesky() {
                let weights: Vec<DVector<f64>> = means.iter().map(|m| chol.solve(m)).collect();
                let offsets = means
                    .iter()
                    .zip(&weights)
                    .map(|(m, w)| -0.5 * m.dot(w))
                    .collect();
                return Some(Lda { weights, offsets });
            }
            lambda *= 100.0;
        }
        None
    }

    /// Fit on labelled rows, of which the columns `cols` are taken, in the rows' order.
    pub(crate) fn fit_rows<'a>(
        cols: &[usize],
        rows: impl IntoIterator<Item = (&'a [f64], usize)>,
        n_classes: usize,
    ) -> Option<Lda> {
        let (mut x, mut labels) = (Vec::new(), Vec::new());
        for (row, class) in rows {
            x.extend(cols.iter().map(|&c| row[c]));
            labels.push(class);
        }
        Lda::fit(cols.len(), &x, &labels, n_classes)
    }

    /// δ_k(x) for every class.
    pub(crate) fn discriminants(&self, x: &[f64]) -> Vec<f64> {
        self.weights
            .iter()
            .zip(&self.offsets)
            .map(|(w, &c)| w.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + c)
            .collect()
    }

    /// The most likely class (first on ties).
    pub(crate) fn predict(&self, x: &[f64]) -> usize {
        let d = self.discriminants(x);
        let mut best = 0;
        for (k, &v) in d.iter().enumerate() {
            if v > d[best] {
                best = k;
            }
        }
        best
    }

    /// The linear form of δ_a − δ_b: (w, c) with δ_a(x) − δ_b(x) = w·x + c.
    pub(crate) fn linear(&self, a: usize, b: usize) -> (Vec<f64>, f64) {
        let w = (&self.weights[a] - &self.weights[b])
            .iter()
            .copied()
            .collect();
        (w, self.offsets[a] - self.offsets[b])
    }

    /// Log-likelihood ratio δ_a(x) − δ_b(x): Fisher's discriminant score, higher = class `a`.
    pub(crate) fn log_ratio(&self, x: &[f64], a: usize, b: usize) -> f64 {
        let d = self.discriminants(x);
        d[a] - d[b]
    }
}

/// Fisher's two-class discriminant of the columns `cols`: healthy rows class 0, faulty rows
/// class 1 (so [`Lda::log_ratio`]`(x, 1, 0)` and [`Lda::linear`]`(1, 0)` rise with the fault).
pub(crate) fn fisher<'a>(
    cols: &[usize],
    healthy: impl IntoIterator<Item = &'a [f64]>,
    faulty: impl IntoIterator<Item = &'a [f64]>,
) -> Option<Lda> {
    let rows = healthy
        .into_iter()
        .map(|r| (r, 0))
        .chain(faulty.into_iter().map(|r| (r, 1)));
    Lda::fit_rows(cols, rows, 2)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A standard normal deviate (Box–Muller), so the tests need no extra crate.
    pub(crate) fn normal(rng: &mut impl Rng) -> f64 {
        let u: f64 = 1.0 - rng.gen::<f64>();
        let v: f64 = rng.gen();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// `n` samples per class around `means`, with correlated noise shared across dimensions.
    fn sample(rng: &mut impl Rng, means: &[[f64; 4]], n: usize) -> (Vec<f64>, Vec<usize>) {
        let (mut x, mut labels) = (Vec::new(), Vec::new());
        for (k, m) in means.iter().enumerate() {
            for _ in 0..n {
                let common = normal(rng);
                for &mi in m {
                    x.push(mi + 0.8 * common + 0.6 * normal(rng));
                }
                labels.push(k);
            }
        }
        (x, labels)
    }

    fn accuracy(model: &Lda, x: &[f64], labels: &[usize]) -> f64 {
        let right = x
            .chunks_exact(4)
            .zip(labels)
            .filter(|(r, &l)| model.predict(r) == l)
            .count();
        right as f64 / labels.len() as f64
    }

    /// The flat accumulation of [`Lda::fit`] against the textbook vector form (a vector per
    /// row, the mean subtracted, a rank-one update of Σ): the same classifier to the bit.
    #[test]
    fn flat_moments_are_the_vector_forms_bit_for_bit() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let means = [
            [0.3, -1.0, 2.0, 0.0],
            [1.3, 0.1, -0.4, 0.7],
            [0.0, 0.0, 5.0, -2.0],
        ];
        let (x, labels) = sample(&mut rng, &means, 57);
        for (dim, cols) in [(4usize, vec![0, 1, 2, 3]), (2, vec![1, 3]), (1, vec![2])] {
            let xs: Vec<f64> = x
                .chunks_exact(4)
                .flat_map(|r| cols.iter().map(|&c| r[c]).collect::<Vec<_>>())
                .collect();
            let mut sums = vec![DVector::<f64>::zeros(dim); 3];
            let mut counts = [0usize; 3];
            for (row, &l) in xs.chunks_exact(dim).zip(&labels) {
                sums[l] += DVector::from_column_slice(row);
                counts[l] += 1;
            }
            let mu: Vec<DVector<f64>> = sums
                .into_iter()
                .zip(counts)
                .map(|(s, n)| s / n as f64)
                .collect();
            let mut cov = DMatrix::<f64>::zeros(dim, dim);
            for (row, &l) in xs.chunks_exact(dim).zip(&labels) {
                let d = DVector::from_column_slice(row) - &mu[l];
                cov.ger(1.0, &d, &d, 1.0);
            }
            let reference = Lda::from_moments(mu, cov, labels.len() - 3).unwrap();
            let fitted = Lda::fit(dim, &xs, &labels, 3).unwrap();
            let bits = |m: &Lda| {
                let mut b: Vec<u64> = m.offsets.iter().map(|v| v.to_bits()).collect();
                b.extend(m.weights.iter().flat_map(|w| w.iter().map(|v| v.to_bits())));
                b
            };
            assert_eq!(bits(&fitted), bits(&reference), "dim {dim}");
        }
    }

    #[test]
    fn separates_well_separated_gaussians() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        // Means 6 noise-σ apart along directions that the shared noise does not mask.
        let means = [[0.0; 4], [6.0, 0.0, 0.0, 0.0], [0.0, -6.0, 0.0, 6.0]];
        let (xt, lt) = sample(&mut rng, &means, 300);
        let model = Lda::fit(4, &xt, &lt, 3).unwrap();
        let (xs, ls) = sample(&mut rng, &means, 1000);
        let acc = accuracy(&model, &xs, &ls);
        assert!(acc > 0.99, "accuracy {acc}");
    }

    #[test]
    fn identical_classes_give_chance() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let means = [[1.0; 4]; 3];
        let (xt, lt) = sample(&mut rng, &means, 300);
        let model = Lda::fit(4, &xt, &lt, 3).unwrap();
        let (xs, ls) = sample(&mut rng, &means, 2000);
        // Predictions are independent of the true class, so the expected accuracy is exactly
        // 1/3; 6000 test samples give a standard error of 0.006, and 0.04 is ~6 of them.
        let acc = accuracy(&model, &xs, &ls);
        assert!((acc - 1.0 / 3.0).abs() < 0.04, "accuracy {acc}");
    }

    #[test]
    fn singular_covariance_is_regularised() {
        // Two identical columns and a constant one: Σ is singular without λ.
        let x: Vec<f64> = (0..40)
            .flat_map(|i| {
                let v = f64::from(i % 10) + if i >= 20 { 20.0 } else { 0.0 };
                [v, v, 1.0, 0.0]
            })
            .collect();
        let labels: Vec<usize> = (0..40).map(|i| usize::from(i >= 20)).collect();
        let model = Lda::fit(4, &x, &labels, 2).unwrap();
        assert_eq!(accuracy(&model, &x, &labels), 1.0);
        assert!(model.log_ratio(&[30.0, 30.0, 1.0, 0.0], 1, 0) > 0.0);
    }
}
