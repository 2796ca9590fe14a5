//! The carbody's first free–free bending eigenfunction (Euler–Bernoulli beam).

/// βL of the first free–free bending mode: the first positive root of cos βL cosh βL = 1 above 0.
pub fn beta_l() -> f64 {
    // Newton on g(z) = cos z cosh z - 1 from the textbook value.
    let mut z: f64 = 4.73;
    for _ in 0..50 {
        let g = z.cos() * z.cosh() - 1.0;
        let dg = -z.sin() * z.cosh() + z.cos() * z.sinh();
        let step = g / dg;
        z -= step;
        if step.abs() < 1e-15 {
            break;
        }
    }
    z
}

/// X_c(x) = sin βx + sinh βx − [(sin βL − sinh βL)/(cos βL − cosh βL)](cos βx + cosh βx),
/// the paper's normalisation (its mean square over the body is 1.0359, so ρ_c∫X² = 1.036 m_c,
/// which is Table 1's modal mass 42 477 kg for m_c = 41 000 kg).
pub fn eigenfunction(x_m: f64, length_m: f64) -> f64 {
    let bl = beta_l();
    let b = bl / length_m;
    let alpha = (bl.sin() - bl.sinh()) / (bl.cos() - bl.cosh());
    (b * x_m).sin() + (b * x_m).sinh() - alpha * ((b * x_m).cos() + (b * x_m).cosh())
}

/// ε = X_c(L_c/2 + a_c) = X_c(L_c/2 − a_c) (the mode is symmetric).
pub fn epsilon(length_m: f64, ac_m: f64) -> f64 {
    eigenfunction(0.5 * length_m + ac_m, length_m)
}
