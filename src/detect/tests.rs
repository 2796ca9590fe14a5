//! End-to-end checks of `analyze` and `write_outputs` on synthetic tables with known answers.

use super::lda::tests::normal;
use super::*;
use rand::SeedableRng;

fn row(config: u32, realization: u64, damping: [f64; 4], rms: Vec<f64>) -> RunRow {
    RunRow {
        config,
        realization,
        vehicle: 0,
        window: 0,
        damping,
        rear: [1.0; 4],
        direction: crate::model::Direction::Forward,
        sigma_mm: 1.4,
        speed_kmh: 137.0,
        payload_kg: 0.0,
        rms,
    }
}

fn damping(damper: usize, reduction: f64) -> [f64; 4] {
    let mut d = [1.0; 4];
    d[damper] = 1.0 - reduction;
    d
}

/// Track severity `s` (lognormal, σ_ln 0.15) scales every point; a c11 loss raises B11 and a
/// c21 loss raises B21. B11/B21 carry little own noise, the axle boxes a lot, so the best pair
/// for a c11 fault is B11+B21.
fn synthetic(n_real: u64) -> RunTable {
    let mut rng = rand::rngs::StdRng::seed_from_u64(99);
    let mut configs = vec![(0u32, [1.0; 4])];
    for (k, r) in [0.1, 0.25, 0.5, 1.0].into_iter().enumerate() {
        configs.push((1 + k as u32, damping(0, r)));
    }
    for (k, r) in [0.5, 1.0].into_iter().enumerate() {
        configs.push((5 + k as u32, damping(2, r)));
    }
    configs.push((7, [0.5, 1.0, 1.0, 0.75]));
    let mut rows = Vec::new();
    for &(config, d) in &configs {
        for real in 0..n_real {
            let s = (0.15 * normal(&mut rng)).exp();
            let b11 = s * (1.0 + 0.4 * (1.0 - d[0])) * (0.02 * normal(&mut rng)).exp();
            let b21 = s * (1.0 + 0.4 * (1.0 - d[2])) * (0.02 * normal(&mut rng)).exp();
            let bw11 = 2.0 * s * (0.2 * normal(&mut rng)).exp();
            let bw21 = 2.0 * s * (0.2 * normal(&mut rng)).exp();
            rows.push(row(config, real, d, vec![b11, b21, bw11, bw21]));
        }
    }
    RunTable {
        points: ["B11", "B21", "Bw11", "Bw21"].map(String::from).to_vec(),
        rows,
    }
}

#[test]
fn synthetic_study_finds_the_expected_structure() {
    let table = synthetic(200);
    let opts = DetectOptions {
        paper_limits: vec![
            ("B11".into(), 1.25),
            ("B21".into(), 1.25),
            ("X9".into(), 1.0),
        ],
        ..DetectOptions::default()
    };
    let r = analyze(&table, &opts).unwrap();
    assert_eq!(r.n_healthy, 200);
    assert_eq!(r.configs.len(), 8);
    // 7 fault configs × (4 points + 12 ratios + best2).
    assert_eq!(r.features.len(), 7 * 17);

    let b11 = r.feature("B11", 2).unwrap();
    let ratio = r.feature("B11/B21", 2).unwrap();
    let best = r.feature("best2", 2).unwrap();
    assert_eq!(
        best.kind,
        Feature::Best2 {
            a: "B11".into(),
            b: "B21".into()
        }
    );
    // Binormal AUC = Φ(Δ/√(σ₀² + σ₁²)) with Δ = ln 1.1 (a 25% c11 loss): the ratio cancels the
    // severity (σ = 0.02·√2 per class) → Φ(2.38) = 0.9914; B11 alone keeps it
    // (σ = √(0.15² + 0.02²)) → Φ(0.445) = 0.6720. The sampling σ of an AUC from 200 × 200 samples
    // is ≤ 0.03 (≈ 0.005 near 0.99), so the bounds are ~2.5σ.
    assert!((ratio.auc - 0.9914).abs() < 0.015, "{}", ratio.auc);
    assert!((b11.auc - 0.6720).abs() < 0.08, "{}", b11.auc);
    // best2 on 100 × 100 held-out samples: the same separation as the ratio.
    assert!((best.auc - 0.9914).abs() < 0.02, "{}", best.auc);
    assert_eq!((best.n_pos, best.n_neg), (100, 100));
    assert!(best.roc.is_some() && b11.roc.is_some() && ratio.roc.is_none());

    // The AUC interval's width against the Hanley–McNeil standard error of an AUC of 0.672 from
    // 200 × 200 independent samples (0.0268; a 95 % interval ≈ 3.92 SE = 0.105 wide).
    let width = b11.auc_ci.hi - b11.auc_ci.lo;
    assert!((0.07..0.15).contains(&width), "{:?}", b11.auc_ci);
    assert!(b11.auc_ci.lo <= b11.auc && b11.auc <= b11.auc_ci.hi);

    // Held out, B11/B21 as a detector of c11: Pd at a threshold z_T healthy SDs up is
    // Φ(Δ/σ − z_T) with σ = 0.0283: at 10 % loss (Δ = ln 1.04) at most Φ(1.386 − 1.645) = 0.40,
    // at 25 % (ln 1.1) Φ(3.37 − z_T) ≥ 0.8 for a calibrated z_T ≤ 2.5, at 50 % ~1: so its
    // smallest detectable loss lies between 10 % and 35 %.
    let h = r.heldout.as_ref().unwrap();
    let ratio_c11 = h.modes[0]
        .features
        .iter()
        .find(|f| f.damper == Damper::C11 && f.feature == "B11/B21")
        .unwrap();
    let levels: Vec<f64> = ratio_c11.levels.iter().map(|l| l.0).collect();
    assert_eq!(levels, [0.1, 0.25, 0.5, 1.0]);
    let ml = ratio_c11.min_loss;
    assert!(ml.value > 0.1 && ml.value < 0.35, "{ml:?}");

    // The paper rule, counted independently from the table.
    assert!(r.warnings.iter().any(|w| w.contains("X9")));
    assert_eq!(r.paper_rule.len(), 3);
    let any = &r.paper_rule[2];
    assert_eq!(any.rule, "any");
    let healthy_alarms = table
        .rows
        .iter()
        .filter(|row| row.config == 0 && (row.rms[0] > 1.25 || row.rms[1] > 1.25))
        .count();
    assert_eq!(any.false_alarms, healthy_alarms);
    let c11_full = any.per_config.iter().find(|d| d.config == 4).unwrap();
    let alarms = table
        .rows
        .iter()
        .filter(|row| row.config == 4 && (row.rms[0] > 1.25 || row.rms[1] > 1.25))
        .count();
    assert_eq!((c11_full.alarms, c11_full.n), (alarms, 200));

    // Isolation: healthy, c11, c21; a full loss is recognised, the multi config is left out.
    let iso = r.isolation.as_ref().unwrap();
    assert_eq!(
        iso.classes,
        [
            IsoClass::Healthy,
            IsoClass::Damper(Damper::C11),
            IsoClass::Damper(Damper::C21)
        ]
    );
    assert_eq!((iso.n_train, iso.n_test), (700, 700));
    let full = iso
        .by_reduction
        .iter()
        .find(|l| l.reduction == 1.0)
        .unwrap();
    assert_eq!(full.n_test, 200);
    assert!(full.accuracy > 0.95, "{}", full.accuracy);
    assert_eq!(iso.by_reduction[0].reduction, 0.0);
    assert_eq!(iso.by_reduction[0].n_test, 100);
}

#[test]
fn min_detectable_known_answer() {
    // Healthy B1 = ⌊r/2⌋ + 1 for realizations r = 0..200: training (even r) and held-out (odd
    // r) units both hold 1..=100, so whatever the calibrated threshold T, the held-out
    // false-alarm rate is the share of 1..=100 above e^T, and T lies at or above the training
    // rows' own 95 % quantile (ln 95: the calibration only adds margin for new units).
    let mut rows: Vec<RunRow> = (0..200u64)
        .map(|r| row(0, r, [1.0; 4], vec![(r / 2 + 1) as f64]))
        .collect();
    // Faults on realizations 0..20, 10 on each side, far below or above any threshold: Pd 0 at
    // 20 %, 0.5 at 40 %, 1 at 60 %.
    for (config, red) in [(1, 0.2), (2, 0.4), (3, 0.6)] {
        for r in 0..20u64 {
            let v = match config {
                1 => 1.0,
                2 if (r / 2) % 2 == 0 => 1e6,
                2 => 1.0,
                _ => 1e6,
            };
            rows.push(row(config, r, damping(1, red), vec![v]));
        }
    }
    let table = RunTable {
        points: vec!["B1".into()],
        rows,
    };
    let r = analyze(&table, &DetectOptions::default()).unwrap();
    let h = r.heldout.as_ref().unwrap();
    let f = &h.modes[0].features[0];
    assert_eq!((f.damper, f.feature.as_str()), (Damper::C12, "B1"));
    // Scores are ln RMS.
    assert_eq!(f.direction, 1.0);
    assert!(f.threshold >= 95f64.ln(), "{}", f.threshold);
    let above = (1..=100).filter(|&v| (v as f64).ln() > f.threshold).count();
    assert_eq!(f.pfa.value, above as f64 / 100.0);
    let pds: Vec<f64> = f.levels.iter().map(|l| l.1.value).collect();
    assert_eq!(pds, [0.0, 0.5, 1.0]);
    // Pd rises from 0.5 at 40 % to 1 at 60 %: a monotone fit crosses 0.9 between them.
    assert!(
        f.min_loss.value > 0.4 && f.min_loss.value < 0.6,
        "{:?}",
        f.min_loss
    );
    // One point: no ratio, no pair for best2; isolation still runs.
    assert!(r.warnings.iter().any(|w| w.contains("best2")));
    assert!(r.isolation.is_some());
}

#[test]
fn no_healthy_rows_is_an_error() {
    let table = RunTable {
        points: vec!["B1".into()],
        rows: vec![row(1, 0, damping(0, 0.5), vec![1.0])],
    };
    assert!(matches!(
        analyze(&table, &DetectOptions::default()),
        Err(DetectError::NoHealthy)
    ));
}

#[test]
fn bad_options_and_tables_are_rejected() {
    let table = synthetic(4);
    let bad = DetectOptions {
        sensitivity_pfa: 1.5,
        ..DetectOptions::default()
    };
    assert!(matches!(
        analyze(&table, &bad),
        Err(DetectError::BadOption { name: "pfa", .. })
    ));
    let mut t = table.clone();
    t.rows[3].rms.pop();
    assert!(matches!(
        analyze(&t, &DetectOptions::default()),
        Err(DetectError::RowWidth { row: 3, .. })
    ));
    let mut t = table.clone();
    t.rows[2].rms[1] = f64::NAN;
    assert!(matches!(
        analyze(&t, &DetectOptions::default()),
        Err(DetectError::InvalidValue { row: 2, .. })
    ));
    let mut t = table;
    t.rows[5].damping[3] = 0.5;
    assert!(matches!(
        analyze(&t, &DetectOptions::default()),
        Err(DetectError::ConfigMismatch { .. })
    ));
}

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("railfault-detect-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn outputs_round_trip_and_leave_no_temporaries() {
    let table = synthetic(20);
    let opts = DetectOptions {
        paper_limits: vec![("B11".into(), 1.2)],
        ..DetectOptions::default()
    };
    let r = analyze(&table, &opts).unwrap();
    let dir = temp_dir("out");
    // A stale, longer file is replaced, not patched.
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("auc.csv"), "x".repeat(1 << 20)).unwrap();
    write_outputs(&r, &dir).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    let mut expected: Vec<String> = OUTPUT_FILES.map(String::from).to_vec();
    expected.sort();
    assert_eq!(names, expected);

    let mut auc = csv::Reader::from_path(dir.join("auc.csv")).unwrap();
    let header: Vec<String> = auc.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header[..8],
        [
            "feature",
            "config",
            "label",
            "damper",
            "reduction",
            "auc",
            "auc_lo",
            "auc_hi"
        ]
    );
    let records: Vec<csv::StringRecord> = auc.records().map(Result::unwrap).collect();
    assert_eq!(records.len(), r.features.len());
    for (rec, f) in records.iter().zip(&r.features) {
        assert_eq!(rec[0], f.kind.name());
        // Display of f64 round-trips exactly.
        assert_eq!(rec[5].parse::<f64>().unwrap(), f.auc);
    }
    let multi = records.iter().find(|rec| &rec[1] == "7").unwrap();
    assert_eq!(&multi[2], "multi:c11=0.50,c22=0.75");

    let roc_points: usize = r
        .features
        .iter()
        .filter_map(|f| f.roc.as_ref())
        .map(|c| c.fpr.len())
        .sum();
    let roc = std::fs::read_to_string(dir.join("roc.csv")).unwrap();
    assert_eq!(roc.lines().count(), roc_points + 1);
    let first: Vec<&str> = roc.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[3], first[4], first[7]), ("0", "0", "inf"));
    let iso = std::fs::read_to_string(dir.join("isolation.csv")).unwrap();
    assert!(iso.starts_with("reduction,n_test,accuracy,accuracy_lo,accuracy_hi\nall,"));
    // Every statistic in every file carries its interval: each table has `_lo`/`_hi` columns
    // and each numeric estimate column one pair.
    for name in OUTPUT_FILES {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let head = text.lines().next().unwrap();
        assert!(
            head.contains("_lo,") && head.contains("_hi"),
            "{name}: {head}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failed_write_leaves_no_partial_file() {
    let r = analyze(&synthetic(6), &DetectOptions::default()).unwrap();
    let dir = temp_dir("fail");
    std::fs::create_dir_all(&dir).unwrap();
    // A non-empty folder in the place of roc.csv makes its rename fail.
    std::fs::create_dir_all(dir.join("roc.csv/x")).unwrap();
    let e = write_outputs(&r, &dir).unwrap_err();
    assert!(matches!(e, DetectError::Write { .. }), "{e}");
    // Nothing but the obstacle is left: no temporary file, no partial roc.csv.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["roc.csv".to_string()]);
    assert!(dir.join("roc.csv/x").is_dir());
    std::fs::remove_dir_all(&dir).unwrap();
}
