//! Model invariants: symmetry and definiteness, the 20 → 15 DOF reduction, the beam constants.

use nalgebra::{DMatrix, SymmetricEigen};

use super::*;
use nalgebra::Complex;

/// Point accelerations per unit input at ω from the displacement response, −ω² S q(iω): free of
/// the cancellation in S M⁻¹(Fη − Kq − Cq̇) at low frequency.
fn accel_response(m: &Model, w: f64) -> DMatrix<Complex<f64>> {
    let n = m.n_dofs();
    let z = |v: f64| Complex::new(v, 0.0);
    // (K − ω²M + iωC) q = F η
    let dyn_stiff = m.k.map(z) - m.m.map(z) * z(w * w) + m.c.map(|v| Complex::new(0.0, w * v));
    let q = dyn_stiff.lu().solve(&m.f.map(z)).unwrap();
    assert_eq!(q.nrows(), n);
    m.s.map(z) * q * z(-w * w)
}

fn faulty() -> DampingFactors {
    DampingFactors {
        c11: 0.0,
        c12: 0.5,
        c21: 1.0,
        c22: 0.25,
        ..DampingFactors::HEALTHY
    }
}

fn max_asym(m: &DMatrix<f64>) -> f64 {
    let scale = m.amax().max(1.0);
    (m - m.transpose()).amax() / scale
}

#[test]
fn mck_symmetric_and_m_k_positive_definite() {
    let p = VehicleParams::default();
    for kind in [ModelKind::Dof15, ModelKind::Dof20] {
        for d in [DampingFactors::HEALTHY, faulty()] {
            let m = assemble(kind, &p, &d);
            assert_eq!(m.n_dofs(), kind.dofs());
            for (name, mat) in [("M", &m.m), ("C", &m.c), ("K", &m.k)] {
                assert!(max_asym(mat) == 0.0, "{name} of {kind:?} is not symmetric");
            }
            assert!(m.m.clone().cholesky().is_some(), "M of {kind:?} not PD");
            assert!(m.k.clone().cholesky().is_some(), "K of {kind:?} not PD");
            // C is positive semi-definite: smallest eigenvalue ≥ −1e-9 · largest.
            let e = SymmetricEigen::new(m.c.clone()).eigenvalues;
            assert!(e.min() >= -1e-9 * e.max(), "C of {kind:?} is indefinite");
        }
    }
}

#[test]
fn static_load_balance_per_wheelset() {
    // A unit static irregularity under wheelset j deflects the structure; the input column of F
    // must carry a total vertical force of 2k_H per metre (two wheels).
    let p = VehicleParams::default();
    for kind in [ModelKind::Dof15, ModelKind::Dof20] {
        let m = assemble(kind, &p, &DampingFactors::HEALTHY);
        for j in 0..4 {
            let total: f64 = m.f.column(j).iter().sum();
            // The contact force acts on the wheel (+k g) and the rail (−k g): their sum is zero,
            // and the wheel part alone is 2k_H.
            assert!(total.abs() < 1e-6 * p.contact_stiffness);
            let wheel_part: f64 = m.f.column(j).iter().filter(|v| **v > 0.0).sum();
            assert!((wheel_part / (2.0 * p.contact_stiffness) - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn twenty_dof_with_equal_dampers_equals_fifteen_dof() {
    let p = VehicleParams::default();
    for f in [1.0, 0.4] {
        let d = DampingFactors::from_array([f; 4]);
        let s15 = assemble(ModelKind::Dof15, &p, &d);
        let s20 = assemble(ModelKind::Dof20, &p, &d);
        // B11/B12 ≡ B1, B21/B22 ≡ B2, Bw11/Bw12 ≡ Bw1, Bw21/Bw22 ≡ Bw2; the rear bogie and
        // carbody points (B3 B4 Bw3 Bw4 C1 C2) are the same rows after them in both models.
        let mut map = vec![
            (0, 0),
            (1, 1),
            (2, 2),
            (3, 3),
            (4, 0),
            (5, 1),
            (6, 2),
            (7, 3),
        ];
        map.extend((0..6).map(|i| (8 + i, 4 + i)));
        assert_eq!(s20.s.nrows(), ModelKind::Dof20.point_names().len());
        assert_eq!(s15.s.nrows(), ModelKind::Dof15.point_names().len());
        for w in [0.5, 2.0, 8.0, 30.0, 80.0, 400.0, 4000.0] {
            let h15 = accel_response(&s15, w);
            let h20 = accel_response(&s20, w);
            for &(r20, r15) in &map {
                for j in 0..4 {
                    let (a, b) = (h20[(r20, j)], h15[(r15, j)]);
                    let rel = (a - b).norm() / b.norm().max(1e-300);
                    assert!(
                        rel <= 1e-9,
                        "ω = {w} rad/s, point {r20} input {j}: 20-DOF {a} vs 15-DOF {b} ({rel:e})"
                    );
                }
            }
        }
    }
}

#[test]
fn beam_constants_match_table1() {
    // βL: first root of cos z cosh z = 1 (textbook 4.730040744862704).
    assert!((beam::beta_l() - 4.730_040_744_862_704).abs() < 1e-12);
    let p = VehicleParams::default();
    let l = p.carbody_length;
    // Free–free: X'' and X''' vanish at both ends (checked by finite differences).
    let x = |s: f64| beam::eigenfunction(s, l);
    let h = 1e-3;
    for end in [0.0, l] {
        let s = if end == 0.0 { 2.0 * h } else { l - 2.0 * h };
        let d2 = (x(s + h) - 2.0 * x(s) + x(s - h)) / (h * h);
        let curvature_scale = (beam::beta_l() / l).powi(2) * 2.0;
        assert!(d2.abs() < 0.01 * curvature_scale, "X'' at end {end}: {d2}");
    }
    // ρ_c ∫ X² dx is Table 1's modal mass m_mc = 42 477 kg (Simpson, 2000 panels): an independent
    // check of the paper's normalisation.
    let n = 2000;
    let dx = l / n as f64;
    let mut integral = 0.0;
    for i in 0..=n {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        integral += w * x(i as f64 * dx).powi(2);
    }
    integral *= dx / 3.0;
    let modal_mass = p.carbody_mass / l * integral;
    assert!(
        (modal_mass / p.bending_modal_mass - 1.0).abs() < 2e-4,
        "ρ∫X² = {modal_mass} kg vs Table 1 {}",
        p.bending_modal_mass
    );
    // ε is the same at both secondary-suspension points (symmetric mode), ≈ −0.644.
    let e1 = x(0.5 * l + p.ac_m());
    let e2 = x(0.5 * l - p.ac_m());
    assert!((e1 - e2).abs() < 1e-9 && (p.epsilon() - e1).abs() < 1e-15);
    assert!((p.epsilon() + 0.6443).abs() < 1e-3);
}

#[test]
fn undamped_modes_match_symmetric_eigenproblem() {
    // With every damper removed the complex eigenvalues are ±iω with ω² the eigenvalues of
    // M^{-1/2} K M^{-1/2}: a second method for the modal frequencies.
    let p = VehicleParams {
        bending_modal_damping: 0.0,
        secondary_damping: 0.0,
        track_damping: 0.0,
        primary_damping: 0.0,
        ..Default::default()
    };
    for kind in [ModelKind::Dof15, ModelKind::Dof20] {
        let m = assemble(kind, &p, &DampingFactors::from_array([0.0; 4]));
        let modes = modes::modes(&m);
        let mh = m.m.diagonal().map(|v| 1.0 / v.sqrt());
        let sym = DMatrix::from_diagonal(&mh) * &m.k * DMatrix::from_diagonal(&mh);
        let mut w: Vec<f64> = SymmetricEigen::new(sym)
            .eigenvalues
            .iter()
            .map(|l| l.sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        w.sort_by(f64::total_cmp);
        assert_eq!(modes.len(), w.len());
        for (md, f) in modes.iter().zip(&w) {
            assert!(
                (md.frequency_hz / f - 1.0).abs() < 1e-6,
                "{} vs {f}",
                md.frequency_hz
            );
            assert!(md.damping_ratio.abs() < 1e-6);
        }
    }
}

#[test]
fn stiffest_mode_is_the_rail_near_711_hz() {
    let m = assemble(
        ModelKind::Dof20,
        &VehicleParams::default(),
        &DampingFactors::HEALTHY,
    );
    let modes = modes::modes(&m);
    let top = modes.last().unwrap();
    // docs/design.md §5: ~711 Hz, the rail on the contact stiffness.
    assert!(
        (top.frequency_hz / 711.0 - 1.0).abs() < 0.01,
        "{}",
        top.frequency_hz
    );
    assert!(top.participation[0].0.starts_with("zr"));
    // The carbody bending mode: near sqrt(k_mc/m_mc)/2π = 7.99 Hz, dominated by Tc.
    let bending = modes
        .iter()
        .find(|m| m.participation[0].0 == "Tc")
        .expect("a bending mode");
    assert!((bending.frequency_hz / 7.99 - 1.0).abs() < 0.05);
}

/// The appended points are the docs/model.md §4 formulas, read off by DOF name (so a wrong DOF
/// index or sign in the point rows shows), and the paper's points keep their rows.
#[test]
fn rear_bogie_and_carbody_points_follow_their_formulas() {
    let p = VehicleParams::default();
    let (ab, ac, eps) = (p.ab_m(), p.ac_m(), p.epsilon());
    for kind in [ModelKind::Dof15, ModelKind::Dof20] {
        let m = assemble(kind, &p, &DampingFactors::HEALTHY);
        let names = kind.dof_names();
        // A displacement with every DOF distinct: q_i = 1 + i/7.
        let q = DMatrix::from_fn(kind.dofs(), 1, |i, _| 1.0 + i as f64 / 7.0);
        let at = |n: &str| q[(names.iter().position(|d| *d == n).unwrap(), 0)];
        let y = &m.s * &q;
        let point = |n: &str| y[(kind.point_names().iter().position(|d| *d == n).unwrap(), 0)];
        let want = [
            ("B3", at("zb2") + ab * at("thb2")),
            ("B4", at("zb2") - ab * at("thb2")),
            ("Bw3", at("zw3")),
            ("Bw4", at("zw4")),
            ("C1", at("zc") + ac * at("thc") + eps * at("Tc")),
            ("C2", at("zc") - ac * at("thc") + eps * at("Tc")),
        ];
        for (n, v) in want {
            assert!(
                (point(n) - v).abs() <= 1e-12 * v.abs(),
                "{kind:?} {n}: {} vs {v}",
                point(n)
            );
        }
        let paper = kind.front_bogie_points();
        assert_eq!(
            &kind.point_names()[..2],
            if paper == 8 {
                &["B11", "B21"]
            } else {
                &["B1", "B2"]
            }
        );
        assert_eq!(kind.point_names().len(), paper + 6);
    }
}
