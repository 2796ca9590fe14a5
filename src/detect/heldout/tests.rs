use rand::{Rng, SeedableRng};

use super::fit::{choose, fold_fits, folds_of};
use super::rows::{whole, AnalysisTable, SideRows};
use super::*;
use crate::detect::calibrate::normal_cdf;
use crate::detect::lda::tests::normal;
use crate::detect::RunRow;

/// A row of damping `damping` with ln RMS `ln` at B11, B21, Bw11.
fn row(
    config: u32,
    real: u64,
    vehicle: u32,
    window: u32,
    damping: [f64; 4],
    ln: [f64; 3],
) -> RunRow {
    RunRow {
        config,
        realization: real,
        vehicle,
        window,
        damping,
        rear: [1.0; 4],
        direction: crate::model::Direction::Forward,
        sigma_mm: 1.5,
        speed_kmh: 137.0,
        payload_kg: 0.0,
        rms: ln.iter().map(|x| x.exp()).collect(),
    }
}

fn c11(r: f64) -> [f64; 4] {
    [1.0 - r, 1.0, 1.0, 1.0]
}

/// A synthetic fleet: `v` vehicles × `k` sections each; ln B11, B21, Bw11 = vehicle offset (on
/// B11 only, sd `veh_sd`: a sensor gain) + a common track factor (sd 0.15) + noise (sd 0.03); a
/// c11 loss r raises ln B11 by 0.3·r. Healthy and c11 at 50 %, 100 %; 2 windows.
fn fleet(v: u32, k: u64, veh_sd: f64, seed: u64) -> RunTable {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let offsets: Vec<f64> = (0..v).map(|_| veh_sd * normal(&mut rng)).collect();
    let mut rows = Vec::new();
    for real in 0..u64::from(v) * k {
        let veh = (real % u64::from(v)) as u32;
        let track: Vec<f64> = (0..2).map(|_| 0.15 * normal(&mut rng)).collect();
        for (config, r) in [(0u32, 0.0), (1, 0.5), (2, 1.0)] {
            for w in 0..2u32 {
                let t = track[w as usize];
                let b11 = offsets[veh as usize] + t + 0.3 * r + 0.03 * normal(&mut rng);
                let b21 = t + 0.03 * normal(&mut rng);
                let bw = t + 0.03 * normal(&mut rng);
                rows.push(row(config, real, veh, w, c11(r), [b11, b21, bw]));
            }
        }
    }
    RunTable {
        points: vec!["B11".into(), "B21".into(), "Bw11".into()],
        rows,
    }
}

fn opts(replicates: usize) -> HeldOutOptions {
    HeldOutOptions {
        replicates,
        ..HeldOutOptions::default()
    }
}

#[test]
fn a_realization_never_straddles_the_split_and_units_are_vehicles() {
    let t = fleet(6, 4, 0.1, 1);
    let prep = AnalysisTable::new(&t);
    assert!(prep.multi_vehicle);
    assert_eq!((prep.sides[0].len(), prep.sides[1].len()), (3, 3));
    for (side, units) in prep.sides.iter().enumerate() {
        for u in units {
            let veh: Vec<u32> = u
                .clusters
                .iter()
                .flat_map(|&c| prep.clusters[c].iter().map(|&r| t.rows[r].vehicle))
                .collect();
            assert!(veh.iter().all(|&x| x == veh[0]), "a unit is one vehicle");
            assert_eq!(veh[0] as usize % 2, side, "even vehicle ids train");
            for &c in &u.clusters {
                let reals: Vec<u64> = prep.clusters[c]
                    .iter()
                    .map(|&r| t.rows[r].realization)
                    .collect();
                assert!(reals.iter().all(|&x| x == reals[0]));
                // Every configuration and window of the realization is in its cluster.
                assert_eq!(reals.len(), 6);
            }
        }
    }
}

#[test]
fn vehicle_offsets_cancel_in_the_baseline_but_not_in_a_fleet_threshold() {
    // Sensor offsets (sd 0.3 in ln B11) dwarf the 50 % signature (0.15): a fleet threshold
    // cannot separate it from a vehicle that reads high; the vehicle's own baseline can.
    let h = held_out(&fleet(24, 6, 0.3, 2), &opts(0)).unwrap();
    let pd50 = |m: Mode| {
        let mr = h.modes.iter().find(|x| x.mode == m).unwrap();
        mr.detectors[0].levels[0].pd.value
    };
    assert!(
        pd50(Mode::Baseline) > 0.9,
        "baseline Pd {}",
        pd50(Mode::Baseline)
    );
    assert!(pd50(Mode::Fleet) < 0.6, "fleet Pd {}", pd50(Mode::Fleet));
}

#[test]
fn calibrated_thresholds_hold_the_target_on_new_vehicles() {
    // Vehicle offsets on B11 (sd 0.05, between-vehicle share as in the study) and few training
    // vehicles: an empirical 95 % quantile of the training rows would overshoot on new vehicles.
    // The calibrated detectors, applied to 400 fresh vehicles of the same population, stay within
    // the target on average over training sets (fleet: a 90 % bound; baseline: a prediction bound).
    let mut fleet_rates = Vec::new();
    let mut base_rates = Vec::new();
    for seed in 0..12 {
        let h = held_out(&fleet(32, 8, 0.05, 100 + seed), &opts(0)).unwrap();
        let fresh = fleet(400, 8, 0.05, 9_000 + seed);
        let file = crate::detect::DetectorFile::from_heldout(&h, &fresh.points, &[]);
        for (mode, out) in [
            (Mode::Fleet, &mut fleet_rates),
            (Mode::Baseline, &mut base_rates),
        ] {
            let applied = crate::detect::apply(&file, mode, &fresh).unwrap();
            let healthy = applied
                .achieved
                .iter()
                .find(|a| a.label == "healthy")
                .unwrap();
            out.push(healthy.rate.value);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&fleet_rates) <= 0.05, "fleet {fleet_rates:?}");
    assert!(mean(&base_rates) <= 0.06, "baseline {base_rates:?}");
    // Not vacuous: the monitor still alarms on some healthy windows.
    assert!(mean(&base_rates) > 0.01, "baseline {base_rates:?}");
}

#[test]
fn the_cross_fitted_score_never_sees_its_calibration_rows() {
    // The score that standardises fold f's healthy rows is fitted without them: poisoning every
    // row of fold 0 (relabelled and moved far away) leaves fold 0's score bit-identical, while
    // the scores that do see fold 0 change.
    let t = fleet(16, 4, 0.05, 3);
    let prep = AnalysisTable::new(&t);
    let view = SideRows::build(
        &prep,
        &prep.x,
        &whole(&prep.sides[0]),
        Mode::Fleet,
        History::OtherSections,
    );
    let fit = |v: &SideRows| fold_fits(v, &|keep| choose(v, 0, keep, false));
    let clean = fit(&view);
    let (_, fold_of) = folds_of(&view);
    let mut poisoned = SideRows::build(
        &prep,
        &prep.x,
        &whole(&prep.sides[0]),
        Mode::Fleet,
        History::OtherSections,
    );
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    for i in 0..poisoned.len() {
        if fold_of[i] == 0 {
            for q in 0..poisoned.p {
                poisoned.x[i * poisoned.p + q] = 5.0 + rng.gen::<f64>();
            }
        }
    }
    let dirty = fit(&poisoned);
    assert_eq!(clean[0], dirty[0], "fold 0's score saw fold 0's rows");
    assert!(clean[1..].iter().zip(&dirty[1..]).any(|(a, b)| a != b));
}

#[test]
fn drawn_reductions_give_the_closed_form_smallest_detectable_loss() {
    // Beside the 50 % and 100 % levels, a configuration whose runs each draw their c11 loss r
    // uniform in [0, 1]. ln B11 − ln B21 = 0.3·r + noise (σ = 0.03·√2 = 0.0424), so a detector
    // (the ratio or a Fisher pair ≈ it) whose threshold stands z_T healthy SDs above the healthy
    // mean has Pd(r) = Φ(0.3 r / σ − z_T): it reaches 0.9 at r = (z_T + 1.2816)·σ / 0.3.
    let mut t = fleet(40, 6, 0.0, 5);
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut seen = std::collections::BTreeSet::new();
    let reals: Vec<u64> = t.rows.iter().map(|r| r.realization).collect();
    for &real in &reals {
        if !seen.insert(real) {
            continue;
        }
        let r: f64 = rng.gen();
        let track: f64 = 0.15 * normal(&mut rng);
        for w in 0..2u32 {
            let b21 = track + 0.03 * normal(&mut rng);
            let b11 = track + 0.3 * r + 0.03 * normal(&mut rng);
            let bw = track + 0.03 * normal(&mut rng);
            t.rows
                .push(row(3, real, (real % 40) as u32, w, c11(r), [b11, b21, bw]));
        }
    }
    let h = held_out(&t, &opts(50)).unwrap();
    let d = &h.modes[0].detectors[0];
    assert_eq!(d.levels.len(), 2, "the drawn runs are not levels");
    assert_eq!(d.n_drawn_test, 20 * 6 * 2);
    let z_t = (d.threshold - d.center) / d.scale;
    assert!(
        (1.645..3.0).contains(&z_t),
        "the calibrated threshold {z_t} SDs"
    );
    let sigma = 0.03 * 2f64.sqrt();
    let want = (z_t + 1.281_55) * sigma / 0.3;
    assert!(
        (d.min_loss.value - want).abs() < 0.05,
        "{:?} want {want} ({})",
        d.min_loss,
        d.feature
    );
    assert!(
        (d.min_loss_isotonic.value - want).abs() < 0.07,
        "{:?}",
        d.min_loss_isotonic
    );
    assert!(d.min_loss.lo < want + 0.02 && want - 0.02 < d.min_loss.hi);
    // The probit curve is monotone and near Φ(0.3·0.3/σ − z_T) at 30 %.
    let v: Vec<f64> = d
        .curve
        .iter()
        .map(|c| c.1.value)
        .filter(|x| x.is_finite())
        .collect();
    assert!(v.windows(2).all(|w| w[0] <= w[1]));
    let at03 = d
        .curve
        .iter()
        .find(|c| (c.0 - 0.3).abs() < 1e-9)
        .unwrap()
        .1
        .value;
    let pd03 = normal_cdf(0.09 / sigma - z_t);
    assert!((at03 - pd03).abs() < 0.1, "{at03} vs {pd03}");
    // Every probability interval lies in [0, 1].
    for l in &d.levels {
        for iv in [l.pd, l.auc, l.monitor_pd] {
            assert!(
                (0.0..=1.0).contains(&iv.lo) && (0.0..=1.0).contains(&iv.hi),
                "{iv:?}"
            );
        }
    }
}

#[test]
fn conditional_isolation_names_separable_dampers_every_time() {
    // c11 moves only B11 and c12 only B21, each by far more than the noise: every detected fault
    // is named right, whatever the loss.
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    let mut rows = Vec::new();
    for real in 0..96u64 {
        let veh = (real % 24) as u32;
        for (config, damping, shift) in [
            (0u32, [1.0; 4], [0.0, 0.0]),
            (1, [0.5, 1.0, 1.0, 1.0], [1.0, 0.0]),
            (2, [1.0, 0.5, 1.0, 1.0], [0.0, 1.0]),
        ] {
            for w in 0..2u32 {
                let ln = [
                    shift[0] + 0.03 * normal(&mut rng),
                    shift[1] + 0.03 * normal(&mut rng),
                    0.03 * normal(&mut rng),
                ];
                rows.push(row(config, real, veh, w, damping, ln));
            }
        }
    }
    let t = RunTable {
        points: vec!["B11".into(), "B21".into(), "Bw11".into()],
        rows,
    };
    let h = held_out(&t, &opts(0)).unwrap();
    for m in &h.modes {
        assert_eq!(m.isolation_conditional.value, 1.0, "{:?}", m.mode);
        assert!(m.isolation.iter().all(|l| l.detected.value > 0.99));
        assert!(m.healthy_recall.value > 0.99);
    }
}

#[test]
fn more_history_and_longer_decisions_do_not_hurt_the_calibrated_rate() {
    // The aggregation and history tables keep their false-alarm rates near the target: each
    // threshold is calibrated for its N and its history.
    let h = held_out(&fleet(32, 8, 0.05, 12), &opts(0)).unwrap();
    let base = h.modes.iter().find(|m| m.mode == Mode::Baseline).unwrap();
    assert_eq!(base.history.len(), HISTORY_SECTIONS.len());
    for hist in &base.history {
        let pfa = hist.dampers[0].1.value;
        assert!(pfa < 0.12, "history {}: {pfa}", hist.sections);
    }
    for m in &h.modes {
        assert_eq!(m.aggregation.len(), AGGREGATE_WINDOWS.len());
        for a in &m.aggregation {
            assert!(
                a.monitor_pfa.value < 0.15,
                "{:?} N {}: {:?}",
                m.mode,
                a.windows,
                a.monitor_pfa
            );
        }
        // Longer decisions average the window noise: Pd at 50 % does not fall.
        let pd = |k: usize| m.aggregation[k].dampers[0].pd[0].1.value;
        assert!(
            pd(3) + 0.05 >= pd(0),
            "{:?}: {} vs {}",
            m.mode,
            pd(3),
            pd(0)
        );
    }
}

/// A fleet whose sections run at speeds uniform in 80–160 km/h and whose ln RMS rise with speed
/// by `beta` per km/h (B11, B21, Bw11; about what the model's features do): common track factor
/// (sd 0.05), noise (sd 0.02), vehicle offsets on B11 (sd 0.1); a c11 loss r raises ln B11 by
/// 0.3·r.
fn speed_fleet(v: u32, k: u64, beta: [f64; 3], seed: u64) -> RunTable {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let offsets: Vec<f64> = (0..v).map(|_| 0.1 * normal(&mut rng)).collect();
    let mut rows = Vec::new();
    for real in 0..u64::from(v) * k {
        let veh = (real % u64::from(v)) as u32;
        let speed = rng.gen_range(80.0..160.0);
        let track: Vec<f64> = (0..2).map(|_| 0.05 * normal(&mut rng)).collect();
        for (config, r) in [(0u32, 0.0), (1, 0.5), (2, 1.0)] {
            for w in 0..2u32 {
                let t = track[w as usize];
                let s = |q: usize| beta[q] * (speed - 120.0);
                let b11 = offsets[veh as usize] + t + s(0) + 0.3 * r + 0.02 * normal(&mut rng);
                let b21 = t + s(1) + 0.02 * normal(&mut rng);
                let bw = t + s(2) + 0.02 * normal(&mut rng);
                let mut x = row(config, real, veh, w, c11(r), [b11, b21, bw]);
                x.speed_kmh = speed;
                rows.push(x);
            }
        }
    }
    RunTable {
        points: vec!["B11".into(), "B21".into(), "Bw11".into()],
        rows,
    }
}

#[test]
fn speed_conditioning_recovers_the_slope_and_restores_the_baseline() {
    // Slopes that differ between the points: a ratio that cancels the track keeps a speed drift
    // of 0.007 per km/h, ±0.28 over 80–160 km/h, beyond a 50 % signature (0.15). No pair
    // can cancel both the track and the speed, so without conditioning the baseline cannot see a
    // 50 % loss at 5 % false alarms; with it, the ratio's residual is the noise.
    let beta = [0.009, 0.002, 0.004];
    let table = speed_fleet(24, 8, beta, 7);
    let on = held_out(&table, &opts(0)).unwrap();
    let off = held_out(
        &table,
        &HeldOutOptions {
            speed: SpeedConditioning::None,
            ..opts(0)
        },
    )
    .unwrap();
    // The slope, fitted on the 12 training vehicles' healthy rows, is the generating one: its
    // standard error is about sd(track + noise) / (sd(speed) √n) = 0.054 / (23 · √192) ≈ 1.7e-4.
    for (q, b) in beta.iter().enumerate() {
        let got = on.speed_slope.per_kmh[q];
        assert!((got - b).abs() < 7e-4, "point {q}: slope {got} against {b}");
    }
    assert!((on.speed_slope.reference_kmh - 120.0).abs() < 8.0);
    assert!(off.speed_slope.is_zero());
    let base = |h: &HeldOut| {
        let m = h.modes.iter().find(|x| x.mode == Mode::Baseline).unwrap();
        (m.detectors[0].levels[0].pd.value, m.detectors[0].pfa.value)
    };
    let (pd_on, pfa_on) = base(&on);
    let (pd_off, _) = base(&off);
    assert!(pd_on > 0.9, "conditioned Pd at 50 %: {pd_on}");
    assert!(pfa_on < 0.12, "conditioned held-out Pfa {pfa_on}");
    assert!(pd_off < 0.7, "unconditioned Pd at 50 %: {pd_off}");
    // detector.json carries the slope, and `detect` applies it: on a fresh fleet the conditioned
    // detector keeps its false-alarm rate and finds the 50 % loss.
    let file = crate::detect::DetectorFile::from_heldout(&on, &table.points, &[]);
    let text = serde_json::to_string(&file).unwrap();
    let back = crate::detect::DetectorFile::parse(&text, "detector.json").unwrap();
    assert_eq!(back.speed.as_ref(), Some(&on.speed_slope));
    let fresh = speed_fleet(200, 8, beta, 8);
    let applied = crate::detect::apply(&back, Mode::Baseline, &fresh).unwrap();
    let rate = |label: &str| {
        applied
            .achieved
            .iter()
            .find(|a| a.label == label)
            .unwrap()
            .rate
            .value
    };
    assert!(rate("healthy") < 0.08, "fresh healthy {}", rate("healthy"));
    let fault = applied
        .achieved
        .iter()
        .find(|a| a.label.starts_with("c11=0.5"))
        .unwrap();
    assert!(fault.rate.value > 0.85, "fresh Pd {}", fault.rate.value);
}
