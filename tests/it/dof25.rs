//! The 25-DOF model (both bogies roll) against the 20-DOF model where the two must agree, and
//! against the coach's front–rear symmetry: exact spectral RMS, the matrices and the modes.

use railfault::jobs;
use railfault::model::{self, modes, DampingFactors, Direction, Inputs, ModelKind};
use railfault::scenario::Scenario;

/// The exact spectral RMS of `rms --format json`, by point name, for the defaults with `sets`.
fn rms(sets: &[&str]) -> Vec<(String, f64)> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scenario::defaults_with(&sets).expect("a valid scenario");
    let ss = jobs::run_state_space(&sc).expect("a valid model");
    let names = sc.run.model.point_names();
    names
        .iter()
        .map(|n| n.to_string())
        .zip(jobs::spectral_rms(&sc, &ss))
        .collect()
}

fn point(v: &[(String, f64)], name: &str) -> f64 {
    v.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no point {name}"))
        .1
}

/// A realistic coach (secondary springs at ±1 m, dampers at ±1.2 m) plus `extra`.
fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut s = vec![
        "vehicle.secondary_lateral_base=2.0",
        "vehicle.secondary_damper_lateral_base=2.4",
    ];
    s.extend_from_slice(extra);
    s
}

const FRONT: [&str; 8] = ["B11", "B21", "Bw11", "Bw21", "B12", "B22", "Bw12", "Bw22"];

#[test]
fn identical_rails_nominal_dampers_match_the_20_dof_model() {
    for base in [
        "vehicle.secondary_lateral_base=0.0",
        "vehicle.secondary_lateral_base=2.0",
        "vehicle.secondary_damper_lateral_base=2.4",
    ] {
        let a = rms(&[base, "run.model=\"20\""]);
        let b = rms(&[base, "run.model=\"25\""]);
        let mut worst = 0.0f64;
        for p in FRONT.iter().chain(&["C1", "C2"]) {
            worst = worst.max((point(&a, p) - point(&b, p)).abs());
        }
        for (rear20, rear25) in [
            ("B3", ["B31", "B32"]),
            ("B4", ["B41", "B42"]),
            ("Bw3", ["Bw31", "Bw32"]),
            ("Bw4", ["Bw41", "Bw42"]),
        ] {
            for p in rear25 {
                worst = worst.max((point(&a, rear20) - point(&b, p)).abs());
            }
        }
        eprintln!("{base}: max |25-DOF − 20-DOF| = {worst:.2e} m/s²");
        assert!(worst < 1e-9, "{base}: {worst:e}");
    }
}

#[test]
fn a_front_fault_on_differing_rails_matches_the_20_dof_model_at_the_front_and_the_carbody() {
    // The rear bogie's roll, excited by the cross-level under wheelsets 3 and 4, does not reach
    // the carbody's vertical motion while the rear bogie is left–right symmetric.
    for fault in ["damping.c11=0.5", "damping.c22=0.0"] {
        let sets = with(&["track.cross_level_ratio=0.3", fault]);
        let a = rms(&[&sets[..], &["run.model=\"20\""]].concat());
        let b = rms(&[&sets[..], &["run.model=\"25\""]].concat());
        let worst = FRONT
            .iter()
            .chain(&["C1", "C2"])
            .map(|p| (point(&a, p) - point(&b, p)).abs())
            .fold(0.0, f64::max);
        eprintln!("{fault}, ratio 0.3: max |25-DOF − 20-DOF| = {worst:.2e} m/s²");
        assert!(worst < 1e-9, "{fault}: {worst:e}");
        // Whereas the rear axle boxes of the 25-DOF model see the rails apart.
        assert!(point(&b, "Bw31") > point(&a, "Bw3") * 1.01);
    }
}

/// The point of the turned coach (wheelset j → 5 − j, side k → 3 − k; C1 ↔ C2) that is where
/// `name` was.
fn turned(name: &str) -> String {
    match name {
        "C1" => return "C2".into(),
        "C2" => return "C1".into(),
        _ => {}
    }
    let digits = name.trim_start_matches(|c: char| c.is_ascii_alphabetic());
    let prefix = &name[..name.len() - digits.len()];
    let d: Vec<u32> = digits.chars().map(|c| c.to_digit(10).unwrap()).collect();
    format!("{prefix}{}{}", 5 - d[0], 3 - d[1])
}

#[test]
fn the_turned_coach_in_reverse_sees_a_c42_fault_where_the_coach_saw_c11() {
    let base = with(&["track.cross_level_ratio=0.3", "run.model=\"25\""]);
    let a = rms(&[&base[..], &["damping.c11=0.5"]].concat());
    let b = rms(&[&base[..], &["damping.c42=0.5", "run.direction=\"reverse\""]].concat());
    let mut worst = 0.0f64;
    for (p, v) in &a {
        let q = turned(p);
        worst = worst.max((v - point(&b, &q)).abs());
    }
    eprintln!("turned coach in reverse, c42 vs c11: max |difference| = {worst:.2e} m/s²");
    assert!(worst < 1e-9);
    for (p, q) in [
        ("B11", "B42"),
        ("Bw11", "Bw42"),
        ("B21", "B32"),
        ("B12", "B41"),
        ("Bw21", "Bw32"),
    ] {
        assert_eq!(turned(p), q);
    }
    // And running reverse is not the same as running forward: the sensors see the difference.
    let c = rms(&[&base[..], &["damping.c42=0.5"]].concat());
    assert!((point(&b, "B42") - point(&c, "B42")).abs() > 1e-4);
}

#[test]
fn the_25_dof_matrices_are_symmetric_and_the_points_read_the_right_dofs() {
    let p = model::VehicleParams {
        secondary_lateral_base: 2.0,
        secondary_damper_lateral_base: 2.4,
        ..Default::default()
    };
    let d = DampingFactors::from_all([0.0, 0.5, 1.0, 0.25, 0.7, 1.0, 0.0, 0.9]);
    let m = model::assemble_with(ModelKind::Dof25, &p, &d, Inputs::PerWheel);
    assert_eq!(m.inputs, Inputs::BothBogies);
    assert_eq!((m.n_dofs(), m.f.ncols(), m.s.nrows()), (25, 8, 18));
    let ss = m.state_space();
    assert_eq!((ss.n_states(), ss.b.ncols(), ss.n_outputs()), (50, 8, 18));
    for (name, mat) in [("M", &m.m), ("C", &m.c), ("K", &m.k)] {
        let asym = (mat - mat.transpose()).amax() / mat.amax();
        assert!(asym == 0.0, "{name} asymmetric by {asym:e}");
    }
    assert!((&m.m - nalgebra::DMatrix::from_diagonal(&m.m.diagonal())).amax() == 0.0);
    // A static unit lift of everything raises every point by 1 (the frames' and axle boxes'
    // rows sum to 1 over z, and the carbody's over z_c).
    for r in 0..18 {
        let z: f64 = [0usize, 3, 6, 9, 11, 13, 15]
            .iter()
            .map(|&c| m.s[(r, c)])
            .sum();
        assert_eq!(z, 1.0, "row {r} ({})", ModelKind::Dof25.point_names()[r]);
    }
    // The reversed delays: wheelset 4 meets the irregularity first.
    let f = p.delays_m(Direction::Forward);
    let r = p.delays_m(Direction::Reverse);
    assert_eq!(r[3], 0.0);
    assert_eq!(r[0], f[3]);
}

#[test]
fn the_25_dof_modes_are_the_20_dof_modes_and_a_second_set_of_its_roll_modes() {
    // The nominal coach splits into the motions symmetric about the track centre line (the
    // 15-DOF model's, the same in all three models: the secondaries' vertical parts sum to 2k_c,
    // 2c_c) and, per rolling bogie, its roll with its wheelsets' and the antisymmetric rail
    // motions under them; for a coach symmetric front to rear the rear bogie's roll subsystem is
    // a copy of the front one's. So, as multisets of eigenvalues of A,
    // eig(25) + eig(15) = 2 eig(20).
    let p = model::VehicleParams {
        secondary_lateral_base: 2.0,
        secondary_damper_lateral_base: 2.4,
        ..Default::default()
    };
    let h = DampingFactors::HEALTHY;
    let eig = |k: ModelKind| -> Vec<nalgebra::Complex<f64>> {
        let a = model::assemble(k, &p, &h).state_space().a;
        a.complex_eigenvalues().iter().copied().collect()
    };
    let sorted = |mut v: Vec<nalgebra::Complex<f64>>| {
        v.sort_by(|a, b| a.im.total_cmp(&b.im).then(a.re.total_cmp(&b.re)));
        v
    };
    let (e15, e20, e25) = (
        eig(ModelKind::Dof15),
        eig(ModelKind::Dof20),
        eig(ModelKind::Dof25),
    );
    assert_eq!((e15.len(), e20.len(), e25.len()), (30, 40, 50));
    let lhs = sorted([e25, e15].concat());
    let rhs = sorted([e20.clone(), e20].concat());
    let worst = lhs
        .iter()
        .zip(&rhs)
        .map(|(a, b)| (a - b).norm() / b.norm().max(1.0))
        .fold(0.0, f64::max);
    eprintln!("eig(25) + eig(15) vs 2 eig(20): max relative difference {worst:.2e}");
    assert!(worst < 1e-7, "{worst:e}");
    // The modal analysis agrees: the 25-DOF model's two lowest bogie-roll modes coincide.
    let m25 = modes::modes(&model::assemble(ModelKind::Dof25, &p, &h));
    let roll: Vec<f64> = m25
        .iter()
        .filter(|m| m.participation[0].0.starts_with("phb"))
        .map(|m| m.frequency_hz)
        .collect();
    assert!(roll.len() >= 2, "{roll:?}");
    assert!((roll[0] / roll[1] - 1.0).abs() < 1e-8, "{roll:?}");
}

#[test]
fn monte_carlo_mean_square_of_the_25_dof_model_in_reverse_is_the_spectral_one() {
    // A rear fault, differing rails, the coach in reverse: the batched CPU engine's mean of 12
    // full runs' mean squares lies within 3 standard errors of the exact spectral value at all
    // 18 points, and the reference engine gives the batched one's first run to rounding.
    use railfault::engine::{batched::BatchedBackend, reference, Backend};
    let sets: Vec<String> = with(&[
        "run.model=\"25\"",
        "track.cross_level_ratio=0.3",
        "damping.c42=0.5",
        "damping.c11=0.8",
        "run.direction=\"reverse\"",
    ])
    .iter()
    .map(|s| s.to_string())
    .collect();
    let sc = Scenario::defaults_with(&sets).unwrap();
    let ss = jobs::run_state_space(&sc).unwrap();
    assert_eq!((ss.n_states(), ss.b.ncols(), ss.n_outputs()), (50, 8, 18));
    let want: Vec<f64> = jobs::spectral_rms(&sc, &ss).iter().map(|r| r * r).collect();
    let runs = jobs::run_jobs(&sc, &ss, 30..42).unwrap();
    assert!(
        runs.iter().all(|j| j.delays_m[3] == 0.0),
        "wheelset 4 leads"
    );
    let out = BatchedBackend::new().run(&runs).unwrap();
    let one = reference::simulate(&runs[0], 0).unwrap();
    let mut worst_ref = 0.0f64;
    let mut worst_se = 0.0f64;
    for (q, name) in ModelKind::Dof25.point_names().iter().enumerate() {
        worst_ref = worst_ref.max((one.mean_square[0][q] / out[0].mean_square[0][q] - 1.0).abs());
        let x: Vec<f64> = out.iter().map(|o| o.mean_square[0][q]).collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = sd / n.sqrt();
        worst_se = worst_se.max((mean - want[q]).abs() / se);
        assert!(
            (mean - want[q]).abs() <= 3.0 * se + 1e-4 * want[q],
            "{name}: MC mean square {mean} vs spectral {} (SE {se})",
            want[q]
        );
    }
    eprintln!(
        "25-DOF reverse: MC vs spectral at most {worst_se:.2} SE; reference vs batched {worst_ref:.1e}"
    );
    assert!(worst_ref < 1e-6, "reference vs batched: {worst_ref:e}");
}

#[test]
fn the_gpu_refuses_the_25_dof_model_and_auto_takes_the_cpu() {
    use railfault::backend::{select_for, BackendChoice};
    let e = select_for(BackendChoice::Gpu, ModelKind::Dof25, Inputs::PerWheel)
        .err()
        .expect("--backend gpu refuses the 25-DOF model");
    let msg = e.to_string();
    assert!(msg.contains("25-DOF") && msg.contains("50 states"), "{msg}");
    let auto = select_for(BackendChoice::Auto, ModelKind::Dof25, Inputs::Centreline).unwrap();
    assert!(
        auto.backend.describe().contains("CPU"),
        "{}",
        auto.backend.describe()
    );
    // The command line: exit 2 with the reason, and auto runs it on the CPU.
    let out = crate::cli::run(&[
        "rms",
        "--model",
        "25",
        "--method",
        "time",
        "--backend",
        "gpu",
        "--set",
        "track.length_m=200",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("50 states"), "{err}");
    let out = crate::cli::run(&[
        "rms",
        "--model",
        "25",
        "--method",
        "time",
        "--backend",
        "auto",
        "--format",
        "json",
        "--set",
        "track.length_m=200",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_sweep_both_ways_alternates_by_section_and_writes_the_direction_and_all_eight_dampers() {
    // 3 vehicles × 4 sections: realization r runs on vehicle r mod 3 over section r div 3,
    // forward on even sections. A rear fault reads back as a c42 fault, and each row's
    // baseline key separates its vehicle's two directions.
    use railfault::detect::{baseline_keys, read_runs, ConfigKind, Damper};
    let dir = crate::cli::scratch("dof25_both_ways");
    let out = dir.join("sweep");
    let o = crate::cli::run(&[
        "sweep",
        "--model",
        "25",
        "--direction",
        "both",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "sweep.realizations=12",
        "--set",
        "fleet.vehicles=3",
        "--set",
        "sweep.dampers=[\"c11\", \"c42\"]",
        "--set",
        "sweep.reductions=[1.0]",
        "--set",
        "track.length_m=300.0",
        "--set",
        "sweep.window_s=0.0",
        "--set",
        "track.cross_level_ratio=0.3",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::cli::text(&o));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert!(csv.starts_with(
        "config,realization,vehicle,window,direction,c11,c12,c21,c22,c31,c32,c41,c42,sigma_mm,"
    ));
    let table = read_runs(&out.join("runs.csv")).unwrap();
    assert_eq!(table.rows.len(), 3 * 12);
    for r in &table.rows {
        let section = r.realization / 3;
        let want = if section % 2 == 0 {
            Direction::Forward
        } else {
            Direction::Reverse
        };
        assert_eq!((r.vehicle as u64, r.direction), (r.realization % 3, want));
    }
    let kinds: Vec<ConfigKind> = table
        .rows
        .iter()
        .map(|r| ConfigKind::classify(&r.factors()))
        .collect();
    assert!(kinds.contains(&ConfigKind::Single {
        damper: Damper::C42,
        reduction: 1.0
    }));
    let keys = baseline_keys(&table.rows);
    for (r, k) in table.rows.iter().zip(&keys) {
        assert_eq!(
            *k,
            2 * r.vehicle + u32::from(r.direction == Direction::Reverse)
        );
    }
    // The same realization forward and reverse differs (the track meets wheelset 4 first).
    let b11 = table.points.iter().position(|p| p == "B11").unwrap();
    assert_ne!(table.rows[0].rms[b11], table.rows[3].rms[b11]);
    // A rear-bogie damper is refused on the 20-DOF model, naming the key and the fix.
    let o = crate::cli::run(&[
        "sweep",
        "--model",
        "20",
        "--out",
        dir.join("x").to_str().unwrap(),
        "--set",
        "sweep.dampers=[\"c42\"]",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let t = crate::cli::text(&o);
    assert!(
        t.contains("sweep.dampers") && t.contains("sweep.model = \"25\""),
        "{t}"
    );
    let o = crate::cli::run(&["rms", "--direction", "sideways"]);
    assert_eq!(o.status.code(), Some(2));
    let o = crate::cli::run(&["rms", "--set", "run.direction=\"both\""]);
    assert_eq!(o.status.code(), Some(2));
    assert!(crate::cli::text(&o).contains("run.direction"));
}

#[test]
fn the_rear_bogie_findings_score_each_dampers_own_rows_and_the_front_sensors_miss_a_rear_fault() {
    // A small 25-DOF fleet both ways with a front (c11) and a rear (c31) fault. The findings
    // must take each damper's own rows: every paper sensor's AUC equals the Mann–Whitney
    // statistic recomputed here from the table, ties counting half. Physics: the front frame
    // sees the front fault (B11: AUC near 1) and barely the rear one (it reaches the front
    // bogie only through the carbody's bounce and pitch).
    use railfault::detect::{self, bogies, explore, read_runs, ConfigKind, Damper, History};
    let dir = crate::cli::scratch("dof25_rear_findings");
    let out = dir.join("sweep");
    let o = crate::cli::run(&[
        "sweep",
        "--model",
        "25",
        "--direction",
        "both",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "sweep.realizations=32",
        "--set",
        "fleet.vehicles=4",
        "--set",
        "sweep.dampers=[\"c11\", \"c31\"]",
        "--set",
        "sweep.reductions=[1.0]",
        "--set",
        "sweep.speed_kmh=137.0",
        "--set",
        "track.length_m=400.0",
        "--set",
        "sweep.window_s=0.0",
        "--set",
        "track.cross_level_ratio=0.3",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", crate::cli::text(&o));
    let runs = out.join("runs.csv");
    let table = read_runs(&runs).unwrap();
    let (_, res) =
        detect::analyze_paper_points(&table, &detect::Targets::default(), History::default())
            .unwrap();
    let opts = explore::ExploreOptions {
        max_sensors: 1,
        replicates: 20,
        ..Default::default()
    };
    let e = railfault::commands::explore::exploration(&table, &runs, &opts, None).unwrap();
    let b = bogies::bogie_sight(&res, &e).expect("a rear damper fails");
    let got: Vec<(Damper, bool)> = b.dampers.iter().map(|d| (d.damper, d.rear)).collect();
    assert_eq!(got, [(Damper::C11, false), (Damper::C31, true)]);
    assert_eq!(b.paper_sensors, ["B11", "B21", "Bw11", "Bw21"]);
    let column = |name: &str, kind: ConfigKind| -> Vec<f64> {
        let k = table.points.iter().position(|p| p == name).unwrap();
        table
            .rows
            .iter()
            .filter(|r| ConfigKind::classify(&r.factors()) == kind)
            .map(|r| r.rms[k])
            .collect()
    };
    for d in &b.dampers {
        assert_eq!(d.loss, 1.0);
        assert_eq!(d.sets[0].label, "the paper's");
        assert_eq!(d.point_auc.len(), 4);
        for (p, auc) in &d.point_auc {
            let healthy = column(p, ConfigKind::Healthy);
            let fault = column(
                p,
                ConfigKind::Single {
                    damper: d.damper,
                    reduction: 1.0,
                },
            );
            let wins: f64 = fault
                .iter()
                .flat_map(|f| healthy.iter().map(move |h| f.total_cmp(h)))
                .map(|o| match o {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                })
                .sum();
            let want = wins / (fault.len() * healthy.len()) as f64;
            assert!(
                (auc.value - want).abs() < 1e-12,
                "{} at {p}: {} against {want}",
                d.damper,
                auc.value
            );
            if d.rear {
                assert!((auc.value - 0.5).abs() < 0.15, "c31 at {p}: {}", auc.value);
            }
        }
    }
    assert!(b.dampers[0].point_auc[0].1.value > 0.9, "c11 at B11");
}
