//! The paper reproduction as physics: Table 2 (exact stationary RMS and one time-domain
//! realization on the reference engine), the failure curves of Figs 16–20, the bogie roll
//! inertia sensitivity and the realism variants, returned as a [`PaperReproduction`] that
//! `report::paper` renders.
//!
//! Must not: print, touch files or format text.

use crate::findings::{
    FailureCurve, PaperReproduction, RealismVariant, RollInertiaRow, Table2Ours, SIGNATURE_POINTS,
};
use crate::jobs;
use crate::model::{DampingFactors, ModelKind};
use crate::paper::{
    B11_RISE_C11_FAILED_PCT, B11_RISE_C22_FAILED_PCT, MEASURED_MEAN, MEASURED_RANGE,
    MEASURED_SPEED_KMH, TABLE2_QN1, TABLE2_QN2,
};
use crate::scenario::Scenario;
use crate::track::Quality;

/// The damping losses of Figs 16–20.
pub const LOSSES: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
/// The bogie roll inertias of the sensitivity (kg m²).
pub const ROLL_INERTIAS: [f64; 6] = [1200.0, 1500.0, 1700.0, 2000.0, 2300.0, 2600.0];

/// The reproduction on `base` at the measurement's speed.
pub fn reproduce(base: &Scenario) -> anyhow::Result<PaperReproduction> {
    let mut sc = base.clone();
    sc.run.speed_kmh = MEASURED_SPEED_KMH;
    let table2 = [
        table2_ours(&sc, Quality::QN1)?,
        table2_ours(&sc, Quality::QN2)?,
    ];
    let mut worst: f64 = 0.0;
    let mut one_dev: f64 = 0.0;
    let mut outside = Vec::new();
    for (q, (ours, printed)) in table2.iter().zip([TABLE2_QN1, TABLE2_QN2]).enumerate() {
        for p in 0..4 {
            let gap = pct(ours.spectral[p], MEASURED_MEAN[p]).abs() - printed[p];
            worst = worst.max(gap.abs());
            one_dev = one_dev.max(pct(ours.one_realization[p], ours.spectral[p]).abs());
            let (lo, hi) = MEASURED_RANGE[p];
            if !(lo..=hi).contains(&ours.spectral[p]) {
                outside.push((q, p));
            }
        }
    }

    let frame_above_axle_box = table2
        .iter()
        .all(|t| t.spectral[0].min(t.spectral[1]) > t.spectral[2].max(t.spectral[3]));

    let healthy = failure_rms(&sc, 0, 0.0)?;
    let failure = (0..4)
        .map(|d| failure_curve(&sc, d, &healthy))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut axle_change: f64 = 0.0;
    let mut axle_inside = true;
    for c in &failure {
        let (healthy, worst_loss) = (&c.rms[0], &c.rms[c.rms.len() - 1]);
        for p in [2, 3] {
            axle_change = axle_change.max(pct(worst_loss[p], healthy[p]).abs());
            let (lo, hi) = MEASURED_RANGE[p];
            axle_inside &= c.rms.iter().all(|v| (lo..=hi).contains(&v[p]));
        }
    }

    let pattern_holds = failure.iter().all(|c| {
        let (healthy, last) = (&c.rms[0], &c.rms[c.rms.len() - 1]);
        let p = SIGNATURE_POINTS[c.damper];
        pct(last[p], healthy[p]) > pct(last[1 - p], healthy[1 - p])
    });
    let b11_rise = |d: usize| {
        let c = &failure[d];
        pct(c.rms[c.rms.len() - 1][0], c.rms[0][0])
    };
    let b11_rise_below_paper =
        b11_rise(0) < B11_RISE_C11_FAILED_PCT && b11_rise(3) < B11_RISE_C22_FAILED_PCT;

    let roll_inertia = ROLL_INERTIAS
        .iter()
        .map(|&j| {
            let mut v = sc.clone();
            v.vehicle.bogie_roll_inertia = j;
            Ok(RollInertiaRow {
                inertia: j,
                increase_pct: frame_increases(&v, &[1.0])?[0].map(|(at_signature, _)| at_signature),
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (first, last) = (&roll_inertia[0], &roll_inertia[roll_inertia.len() - 1]);
    let ratio = (0..4)
        .map(|k| last.increase_pct[k] / first.increase_pct[k])
        .sum::<f64>()
        / 4.0;

    let realism = realism_variants(&sc)?;
    let realism_max_shift_pp = realism
        .iter()
        .flat_map(|v| v.shift_pp)
        .fold(0.0, |m: f64, s| m.max(s.abs()));
    Ok(PaperReproduction {
        table2,
        table2_worst_gap_pp: worst,
        one_realization_max_dev_pct: one_dev,
        outside_measured_range: outside,
        frame_above_axle_box,
        losses: LOSSES.to_vec(),
        failure,
        failure_pattern_holds: pattern_holds,
        b11_rise_below_paper,
        axle_box_max_change_pct: axle_change,
        axle_boxes_inside: axle_inside,
        roll_inertia,
        roll_inertia_signature_ratio: ratio,
        realism_pattern_holds: realism.iter().all(|v| v.pattern_holds),
        realism_max_shift_pp,
        realism,
        scenario: sc,
    })
}

/// Our Table 2 for `quality`: the 15-DOF healthy vehicle's spectral RMS and one realization.
fn table2_ours(base: &Scenario, quality: Quality) -> anyhow::Result<Table2Ours> {
    let mut sc = base.clone();
    sc.run.model = ModelKind::Dof15;
    sc.track.quality = quality;
    sc.track.sigma_mm = None;
    sc.damping = DampingFactors::HEALTHY;
    sc.run.window_s = 0.0;
    let ss = jobs::run_state_space(&sc)?;
    let spectral = jobs::spectral_rms(&sc, &ss);
    let job = jobs::single_job(&sc, &ss)?;
    let out = crate::engine::reference::simulate(&job, 0)?;
    let one = &out.rms()[0];
    Ok(Table2Ours {
        spectral: std::array::from_fn(|p| spectral[p]),
        one_realization: std::array::from_fn(|p| one[p]),
    })
}

/// 20-DOF spectral RMS of all eight points with damper `d` (0..4) reduced by `loss`.
fn failure_rms(base: &Scenario, d: usize, loss: f64) -> anyhow::Result<[f64; 8]> {
    let mut sc = base.clone();
    sc.run.model = ModelKind::Dof20;
    let mut a = [1.0; 4];
    a[d] = 1.0 - loss;
    sc.damping = DampingFactors::from_array(a);
    let ss = jobs::run_state_space(&sc)?;
    let rms = jobs::spectral_rms(&sc, &ss);
    // The paper's eight front-bogie points come first (the rear bogie's were appended).
    anyhow::ensure!(
        ModelKind::Dof20.front_bogie_points() == 8 && rms.len() >= 8,
        "the 20-DOF model gave {} points, not the paper's 8 first",
        rms.len()
    );
    Ok(std::array::from_fn(|p| rms[p]))
}

/// Damper `d`'s curve over [`LOSSES`]; `healthy` is `sc`'s RMS with no loss.
fn failure_curve(sc: &Scenario, d: usize, healthy: &[f64; 8]) -> anyhow::Result<FailureCurve> {
    let rms = LOSSES
        .iter()
        .map(|&r| {
            if r == 0.0 {
                Ok(*healthy)
            } else {
                failure_rms(sc, d, r)
            }
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let first_above = LOSSES.iter().zip(&rms).find_map(|(&r, v)| {
        if v[0] > MEASURED_RANGE[0].1 {
            Some((r, 0))
        } else if v[1] > MEASURED_RANGE[1].1 {
            Some((r, 1))
        } else {
            None
        }
    });
    Ok(FailureCurve {
        damper: d,
        rms,
        first_above,
    })
}

/// Per loss of `losses` and per damper, the RMS increase (%) over the healthy `sc` at the
/// damper's signature point and at the other front frame point (the healthy vehicle solved
/// once).
fn frame_increases(sc: &Scenario, losses: &[f64]) -> anyhow::Result<Vec<[(f64, f64); 4]>> {
    let healthy = failure_rms(sc, 0, 0.0)?;
    losses
        .iter()
        .map(|&loss| {
            let mut out = [(0.0, 0.0); 4];
            for (d, &p) in SIGNATURE_POINTS.iter().enumerate() {
                let v = failure_rms(sc, d, loss)?;
                out[d] = (pct(v[p], healthy[p]), pct(v[1 - p], healthy[1 - p]));
            }
            Ok(out)
        })
        .collect()
}

/// The secondary's lateral base and the cross-level ratio of the default study (the realistic
/// vehicle and track whose effect on the signatures `reproduce` shows).
fn study_realism() -> anyhow::Result<(f64, f64)> {
    let st = Scenario::from_toml(crate::scenario::STUDY_TOML, "the default study", &[])?;
    Ok((
        st.vehicle.secondary_lateral_base,
        st.track.cross_level_ratio,
    ))
}

/// The failure signatures on the paper's model, with the secondary at ±b_s, with independent
/// rails, and with both.
fn realism_variants(sc: &Scenario) -> anyhow::Result<Vec<RealismVariant>> {
    let (base_m, ratio) = study_realism()?;
    let mut variants = [
        ("paper (centre-line secondary, identical rails)", 0.0, 0.0),
        ("secondary at ±b_s", base_m, 0.0),
        ("independent rails", 0.0, ratio),
        ("both (the default study)", base_m, ratio),
    ]
    .into_iter()
    .map(|(name, b, r)| {
        let mut v = sc.clone();
        v.vehicle.secondary_lateral_base = b;
        v.vehicle.secondary_damper_lateral_base = b;
        v.track.cross_level_ratio = r;
        let inc = frame_increases(&v, &[0.5, 1.0])?;
        let (half, full) = (inc[0], inc[1]);
        Ok(RealismVariant {
            name,
            secondary_lateral_base_m: b,
            cross_level_ratio: r,
            increase_pct: std::array::from_fn(|d| (half[d].0, full[d].0)),
            shift_pp: [0.0; 4],
            pattern_holds: full.iter().all(|&(at, other)| at > other),
        })
    })
    .collect::<anyhow::Result<Vec<_>>>()?;
    let paper: [f64; 4] = std::array::from_fn(|d| variants[0].increase_pct[d].1);
    for v in &mut variants {
        v.shift_pp = std::array::from_fn(|d| v.increase_pct[d].1 - paper[d]);
    }
    Ok(variants)
}

/// `ours` relative to `reference`, in %.
fn pct(ours: f64, reference: f64) -> f64 {
    100.0 * (ours - reference) / reference
}
