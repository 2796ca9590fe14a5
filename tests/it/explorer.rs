//! The fault-signature explorer's data: every instrumentable point, the window covariance of
//! the CPU engines and the spectral method, named features computed from it, and `simulate` of
//! one run of a sweep. Each test checks against an independent truth: the time histories of
//! the same run, the Monte Carlo mean, or the symmetry of the idealized vehicle.

use std::sync::Arc;

use railfault::engine::batched::BatchedBackend;
use railfault::engine::{self, reference, spectral, Backend, RunOutput};
use railfault::model::{DampingFactors, ModelKind, VehicleParams};
use railfault::scenario::features;
use railfault::track;

use crate::cli::{run, scratch, sweep, text};
use crate::common::{case, job, per_wheel, track_spec};

/// The built-in 20-DOF features, resolved.
fn default_features(kind: ModelKind) -> Vec<features::Feature> {
    features::resolve(features::defaults(kind).iter().copied(), kind).unwrap()
}

/// Mean square of Σ w_k y_k over the samples `range` of a history.
fn history_mean_square(
    y: &[Vec<f64>],
    range: std::ops::Range<usize>,
    terms: &[(usize, f64)],
) -> f64 {
    let n = range.len() as f64;
    range
        .map(|s| {
            let v: f64 = terms.iter().map(|&(p, w)| w * y[s][p]).sum();
            v * v
        })
        .sum::<f64>()
        / n
}

/// Guards the covariance of both CPU engines: its diagonal is the mean square bit for bit, and
/// the mean square of every default feature (and of a combination of every point) read from it
/// equals the mean square of the combined time series of the same run (reference history) to
/// 1e-6 relative — rounding of sums of ~10⁴ products (≤ 1e-12) and, for the batched engine,
/// its ≤ 1e-9 agreement with the reference are far below; a wrong pair index or a missing
/// factor 2 on the cross terms is O(1).
#[test]
fn covariance_gives_the_rms_of_a_combination_of_the_time_series() {
    let (_, sys) = per_wheel(&VehicleParams::default(), [0.5, 1.0, 1.0, 1.0]);
    let mut spec = track_spec(1.6);
    spec.cross_level_ratio = 0.3;
    let tr = Arc::new(track::realization(&spec, 5, 3));
    let j = job(&sys, &tr, 137.0, 600.0, 3.0);
    let (refr, hist) = reference::simulate_history(&j, 0).unwrap();
    let batched = BatchedBackend::new().run(std::slice::from_ref(&j)).unwrap();
    let p = sys.n_outputs();
    assert_eq!(p, ModelKind::Dof20.point_names().len());
    let mut combos: Vec<(String, Vec<(usize, f64)>)> = default_features(ModelKind::Dof20)
        .into_iter()
        .map(|f| (f.name, f.terms))
        .collect();
    combos.push((
        "every point".into(),
        (0..p)
            .map(|k| (k, 0.3 + 0.1 * k as f64 - 0.05 * (k % 3) as f64))
            .collect(),
    ));
    for (engine_name, out) in [("reference", &refr), ("batched", &batched[0])] {
        let cov = out
            .covariance
            .as_ref()
            .expect("CPU engines accumulate the covariance");
        assert_eq!(cov.len(), j.grid.n_windows);
        for (w, c) in cov.iter().enumerate() {
            assert_eq!(c.len(), engine::pair_count(p));
            for q in 0..p {
                assert_eq!(
                    c[engine::pair_index(p, q, q)].to_bits(),
                    out.mean_square[w][q].to_bits(),
                    "{engine_name}: window {w} point {q}: the diagonal is the mean square"
                );
            }
            for (name, terms) in &combos {
                let from_cov = engine::combination_mean_square(c, p, terms);
                let from_history = history_mean_square(&hist.y, j.grid.window(w), terms);
                let rel = (from_cov / from_history - 1.0).abs();
                assert!(
                    rel <= 1e-6,
                    "{engine_name}: window {w} {name}: covariance {from_cov} vs history \
                     {from_history} ({rel:.2e})"
                );
            }
        }
    }
    // Without the covariance the mean squares are the same bits.
    let plain = BatchedBackend::new()
        .with_covariance(false)
        .run(std::slice::from_ref(&j))
        .unwrap();
    assert_eq!(plain[0].covariance, None);
    assert_eq!(plain[0].mean_square, batched[0].mean_square);
    let plain_ref = reference::simulate_mean_squares(&j, 0).unwrap();
    assert_eq!(plain_ref.mean_square, refr.mean_square);
}

/// Guards the sweep's feature columns and `simulate --realization`: for one run of a fleet
/// sweep (tolerances, payload, cross-level, sensor gains and noise), every feature column of
/// runs.csv equals √(mean over the window's samples of (Σ w_i g_i y_i)² + Σ w_i² n_i²), with
/// y the accelerations simulate writes for that run, the window of each sample from its
/// `window` column and g, n from vehicles.csv; covariance.csv's diagonal is the square of the
/// point columns. 1e-6: the batched engine (sweep) against the reference (simulate) agree to
/// ~1e-11.
#[test]
fn sweep_features_are_the_rms_of_the_simulated_run_through_its_sensors() {
    let d = scratch("explorer-features");
    let out = d.join("sweep");
    let fleet = [
        "--set",
        "fleet.vehicles=2",
        "--set",
        "fleet.primary_damping={dist=\"lognormal\", median=1.0, cv=0.1}",
        "--set",
        "fleet.payload_kg={dist=\"uniform\", min=0, max=6400}",
        "--set",
        "sensors.gain={dist=\"lognormal\", median=1.0, cv=0.03}",
        "--set",
        "sensors.noise_m_s2=0.05",
        "--set",
        "track.cross_level_ratio=0.3",
        "--set",
        "vehicle.secondary_lateral_base=2.0",
        "--set",
        "vehicle.secondary_damper_lateral_base=2.0",
        "--set",
        "sweep.realizations=3",
        "--set",
        "track.length_m=600",
    ];
    let o = sweep(&out, &fleet);
    assert!(o.status.success(), "{}", text(&o));
    let (config, realization) = (2usize, 1u64);
    let csv = d.join("sim.csv");
    let mut args = vec!["simulate", "--out", csv.to_str().unwrap()];
    args.extend_from_slice(crate::cli::SMALL);
    args.extend_from_slice(&fleet);
    let (c, r) = (config.to_string(), realization.to_string());
    args.extend(["--realization", r.as_str(), "--config", c.as_str()]);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));

    let rows = |p: &std::path::Path| -> Vec<Vec<String>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let runs = rows(&out.join("runs.csv"));
    let cov = rows(&out.join("covariance.csv"));
    let veh = rows(&out.join("vehicles.csv"));
    let sim = rows(&csv);
    let kind = ModelKind::Dof20;
    let points = kind.point_names();
    let feats = default_features(kind);
    let head = &runs[0];
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let mine: Vec<&Vec<String>> = runs[1..]
        .iter()
        .filter(|row| row[0] == c && row[1] == r)
        .collect();
    assert!(mine.len() >= 2, "several windows");
    let v: usize = mine[0][2].parse().unwrap();
    let g: Vec<f64> = points
        .iter()
        .map(|p| {
            veh[1 + v][col(&veh[0], &format!("gain_{p}"))]
                .parse()
                .unwrap()
        })
        .collect();
    let n: Vec<f64> = points
        .iter()
        .map(|p| {
            veh[1 + v][col(&veh[0], &format!("noise_{p}_m_s2"))]
                .parse()
                .unwrap()
        })
        .collect();
    let wcol = col(&sim[0], "window");
    let ycol: Vec<usize> = points
        .iter()
        .map(|p| col(&sim[0], &format!("{p}_m_s2")))
        .collect();
    let mut all: Vec<(String, Vec<(usize, f64)>)> = feats
        .iter()
        .map(|f| (f.name.clone(), f.terms.clone()))
        .collect();
    all.extend(
        points
            .iter()
            .enumerate()
            .map(|(i, p)| (p.to_string(), vec![(i, 1.0)])),
    );
    for row in &mine {
        let w: i64 = row[3].parse().unwrap();
        let samples: Vec<Vec<f64>> = sim[1..]
            .iter()
            .filter(|s| s[wcol].parse::<i64>().unwrap() == w)
            .map(|s| ycol.iter().map(|&k| s[k].parse().unwrap()).collect())
            .collect();
        assert!(samples.len() > 1000, "window {w} has its samples");
        for (name, terms) in &all {
            let signal = history_mean_square(
                &samples,
                0..samples.len(),
                &terms
                    .iter()
                    .map(|&(i, wt)| (i, wt * g[i]))
                    .collect::<Vec<_>>(),
            );
            let noise: f64 = terms.iter().map(|&(i, wt)| wt * wt * n[i] * n[i]).sum();
            let want = (signal + noise).sqrt();
            let got: f64 = row[col(head, name)].parse().unwrap();
            let rel = (got / want - 1.0).abs();
            assert!(
                rel <= 1e-6,
                "window {w} {name}: runs.csv {got} vs simulated {want} ({rel:.2e})"
            );
        }
        // covariance.csv, keyed as the row, holds the square of each point column.
        let crow = cov[1..]
            .iter()
            .find(|x| {
                x[..4]
                    == row[..2]
                        .iter()
                        .chain(&row[2..4])
                        .cloned()
                        .collect::<Vec<_>>()[..]
            })
            .expect("a covariance row for every runs.csv row");
        for p in points {
            let ms: f64 = crow[col(&cov[0], &format!("cov_{p}_{p}"))].parse().unwrap();
            let rms: f64 = row[col(head, p)].parse().unwrap();
            assert_eq!(ms.sqrt(), rms, "window {w} {p}");
        }
    }
}

/// Guards the spectral covariance: the Monte Carlo mean of 12 full runs' window mean squares
/// of each combination (default features: roll, pitch, twist, left/right box differences…)
/// lies within 3 standard errors (+1e-4 relative, the line sum's own rounding) of wᵀΣw with Σ
/// the stationary covariance, on a 20-DOF vehicle with a weakened damper and independent rails
/// (so the left/right features are not zero); and Σ's diagonal is the stationary mean square.
#[test]
fn spectral_covariance_is_the_monte_carlo_mean_of_combinations() {
    let (ss, sys) = per_wheel(
        &VehicleParams {
            secondary_lateral_base: 2.0,
            secondary_damper_lateral_base: 2.0,
            ..VehicleParams::default()
        },
        [1.0, 1.0, 0.5, 1.0],
    );
    let mut spec = track_spec(1.55);
    spec.cross_level_ratio = 0.3;
    let jobs: Vec<_> = (0..12)
        .map(|r| {
            let tr = Arc::new(track::realization(&spec, 9, 60 + r));
            job(&sys, &tr, 137.0, 2000.0, 0.0)
        })
        .collect();
    let outs: Vec<RunOutput> = BatchedBackend::new().run(&jobs).unwrap();
    let delays = VehicleParams::default().wheelset_delays_m();
    let v = 137.0 / 3.6;
    let l = track::lines(&spec);
    let h = track::cross_lines(&spec).expect("ratio > 0");
    let centre = (&l.omega_rad_m[..], &l.amp_m[..]);
    let cross = Some((&h.omega_rad_m[..], &h.amp_m[..]));
    let sigma = spectral::stationary_covariance(&ss, centre, cross, v, &delays);
    let ms = spectral::stationary_mean_square(&ss, centre, cross, v, &delays);
    let p = ss.n_outputs();
    for q in 0..p {
        assert_eq!(sigma[engine::pair_index(p, q, q)], ms[q], "diagonal {q}");
    }
    for f in default_features(ModelKind::Dof20) {
        let want = engine::combination_mean_square(&sigma, p, &f.terms);
        let x: Vec<f64> = outs
            .iter()
            .map(|o| {
                engine::combination_mean_square(&o.covariance.as_ref().unwrap()[0], p, &f.terms)
            })
            .collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = sd / n.sqrt();
        assert!(want > 0.0, "{}: a real signal", f.name);
        assert!(
            (mean - want).abs() <= 3.0 * se + 1e-4 * want,
            "{}: MC mean square {mean} vs spectral {want} (SE {se})",
            f.name
        );
    }
}

/// Guards the artefact the design warns of, and that the features never go NaN: on the
/// idealized vehicle (identical rails, nominal dampers, centre-line secondary, perfect
/// sensors) the left and right points agree to ~1e-13, so left-minus-right features of a
/// healthy run are zero to rounding: the covariance form wᵀCw cancels to ~ε·C, hence an RMS of
/// at most ~1e-7 of the points' (1e-6 is the bound), never negative under the root (the sweep
/// clamps) and never NaN; a faulty damper makes them real.
#[test]
fn idealized_left_minus_right_features_are_zero_to_rounding() {
    let d = scratch("explorer-ideal");
    let out = d.join("sweep");
    let o = sweep(&out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let body = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = body.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|c| *c == n).unwrap();
    let mut faulty_roll = 0.0f64;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let val = |n: &str| -> f64 { f[col(n)].parse().unwrap() };
        for name in ["roll1", "roll2", "box_roll1", "box_roll2", "twist"] {
            let x = val(name);
            assert!(x.is_finite() && x >= 0.0, "{name} = {x}");
            if f[0] == "0" {
                assert!(
                    x <= 1e-6 * val("B11"),
                    "healthy {name} = {x} (B11 {})",
                    val("B11")
                );
            }
        }
        if f[0] != "0" {
            faulty_roll = faulty_roll.max(val("roll1").max(val("roll2")));
        }
        for name in ["pitch", "front_rear", "carbody_pitch"] {
            assert!(val(name) > 1e-3, "{name} is a real signal");
        }
    }
    assert!(
        faulty_roll > 1e-2,
        "a removed damper rolls the frame: {faulty_roll}"
    );
    // The reference engine on the same idealized healthy model: the same, run by run.
    let c = case(
        ModelKind::Dof20,
        DampingFactors::HEALTHY,
        1.7,
        2,
        400.0,
        0.0,
    );
    let o = reference::simulate(&c.job, 0).unwrap();
    let cov = &o.covariance.unwrap()[0];
    let p = c.ss.n_outputs();
    for f in default_features(ModelKind::Dof20)
        .iter()
        .filter(|f| f.name.contains("roll") || f.name == "twist")
    {
        let m = engine::combination_mean_square(cov, p, &f.terms);
        assert!(m.abs() <= 1e-12 * o.mean_square[0][0], "{}: {m}", f.name);
    }
}

/// Guards `[features]`: a scenario's own features become the columns after the points, in
/// name order; a bad expression or name is exit 2 naming the key and the syntax; the GPU
/// engine writes the same columns, within 1e-3 of the CPU engine's (a left-minus-right one
/// also within 1e-6 of the row's largest point RMS: on an idealized vehicle it is zero); a
/// missing Vulkan device is exit 2; `simulate --realization` outside the plan is exit 2.
#[test]
fn scenario_features_are_columns_and_bad_ones_are_exit_2() {
    let d = scratch("explorer-own");
    let out = d.join("sweep");
    let own = [
        "--set",
        "features.zz_lr=0.5*B11 - 0.5*B12",
        "--set",
        "features.a_sum=Bw3 + Bw4",
    ];
    let o = sweep(&out, &own);
    assert!(o.status.success(), "{}", text(&o));
    let body = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let head = body.lines().next().unwrap();
    assert!(head.ends_with(",C1,C2,a_sum,zz_lr"), "{head}");
    let bad: [(&str, &str); 4] = [
        ("features.roll1=B11 -", "features.roll1"),
        ("features.roll1=B11 - X7", "no point \"X7\""),
        ("features.B11=B21", "already a column"),
        ("features.roll1=B11 B12", "linear combination"),
    ];
    for (set, want) in bad {
        let o = sweep(&d.join("bad"), &["--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", text(&o));
        assert!(text(&o).contains(want), "{set}: {}", text(&o));
        assert!(!text(&o).contains("panicked"), "{}", text(&o));
    }
    let mut a = vec!["sweep", "--backend", "gpu", "--quiet", "--out"];
    let gout = d.join("gpu");
    a.push(gout.to_str().unwrap());
    a.extend_from_slice(crate::cli::SMALL);
    a.extend_from_slice(&own);
    let o = run(&a);
    if o.status.success() {
        let gpu = std::fs::read_to_string(gout.join("runs.csv")).unwrap();
        let (g, c): (Vec<&str>, Vec<&str>) = (gpu.lines().collect(), body.lines().collect());
        assert_eq!(g[0], c[0], "the GPU writes the same columns");
        assert_eq!(g.len(), c.len());
        let n = c[0].split(',').count();
        for (gl, cl) in g.iter().zip(&c).skip(1) {
            let num = |l: &str| -> Vec<f64> { l.split(',').map(|v| v.parse().unwrap()).collect() };
            let (gv, cv) = (num(gl), num(cl));
            let top = cv[n - 16..n - 2].iter().cloned().fold(0.0, f64::max);
            for k in n - 2..n {
                let d = ((gv[k] - cv[k]).abs() - 1e-6 * top).max(0.0);
                assert!(
                    d <= 1e-3 * cv[k].abs(),
                    "{}: GPU {} vs CPU {}",
                    c[0],
                    gv[k],
                    cv[k]
                );
            }
        }
    } else {
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains("Vulkan"), "{}", text(&o));
        if std::env::var_os("RAILFAULT_REQUIRE_GPU").is_some_and(|v| v == "1") {
            panic!("RAILFAULT_REQUIRE_GPU=1 and no GPU sweep: {}", text(&o));
        }
    }
    let o = run(&[
        "simulate",
        "--realization",
        "99",
        "--out",
        d.join("x.csv").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("realizations 0 ..="), "{}", text(&o));
}

/// Guards covariance.csv under the sweep folder's rules: shards merged give the one-shot
/// covariance.csv byte for byte; a shard whose covariance.csv lost the end of its last row is
/// refused naming the file and line (exit 2); a resume after covariance.csv was cut mid-run
/// cuts runs.csv back to the runs both hold, says so, and completes both to the one-shot bytes.
#[test]
fn covariance_csv_merges_resumes_and_refuses_a_torn_shard() {
    let d = scratch("explorer-merge");
    let one = d.join("one");
    assert!(sweep(&one, &[]).status.success());
    let read = |p: &std::path::Path| std::fs::read(p).unwrap();
    let cfile = railfault::runs_csv::COVARIANCE_FILE;
    let mut shards = Vec::new();
    for k in 1..=2 {
        let s = d.join(format!("s{k}"));
        let o = sweep(&s, &["--shard", &format!("{k}/2")]);
        assert!(o.status.success(), "{}", text(&o));
        shards.push(s);
    }
    let merged = d.join("merged");
    let (s1, s2) = (shards[0].join("runs.csv"), shards[1].join("runs.csv"));
    let o = run(&[
        "merge",
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(read(&merged.join(cfile)), read(&one.join(cfile)));
    assert_eq!(read(&merged.join("runs.csv")), read(&one.join("runs.csv")));

    // A torn last row in one shard's covariance.csv.
    let torn = shards[1].join(cfile);
    let body = read(&torn);
    let lines = body.iter().filter(|&&b| b == b'\n').count();
    std::fs::write(&torn, &body[..body.len() - 7]).unwrap();
    let o = run(&[
        "merge",
        s1.to_str().unwrap(),
        s2.to_str().unwrap(),
        "--out",
        d.join("m2").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let msg = text(&o);
    assert!(
        msg.contains(&format!("{cfile} line {lines}")) && msg.contains("truncated"),
        "{msg}"
    );

    // Resume after covariance.csv lost part of a run: both files are cut to the runs they
    // share and completed.
    let res = d.join("resume");
    assert!(sweep(&res, &[]).status.success());
    let cpath = res.join(cfile);
    let body = read(&cpath);
    let cut = body.len() * 2 / 3;
    std::fs::write(&cpath, &body[..cut]).unwrap();
    let o = run(&{
        // Not quiet: the cut is reported.
        let mut a = crate::cli::sweep_args(res.to_str().unwrap(), &[]);
        a.retain(|x| *x != "--quiet");
        a.push("--resume");
        a
    });
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("cut") && text(&o).contains(cfile),
        "{}",
        text(&o)
    );
    assert_eq!(read(&cpath), read(&one.join(cfile)));
    assert_eq!(read(&res.join("runs.csv")), read(&one.join("runs.csv")));
}

/// Guards a sweep on an engine without the window covariance (the GPU engine with
/// `skip_covariance`; here the batched engine with it off): it writes neither covariance.csv
/// nor the feature columns, refuses a scenario's own `[features]` naming the covariance, and a
/// folder started with the covariance is refused on resume by it, and the reverse, saying why
/// (the rows would not match), not merged into wrong rows.
#[test]
fn an_engine_without_the_covariance_writes_no_features_and_is_not_mixed_in() {
    use railfault::engine::batched::BatchedBackend;
    use railfault::sweep::{run_sweep, Shard, SweepError, SweepOptions};
    let d = scratch("explorer-no-covariance");
    let sets = |extra: &[&str]| {
        let mut s: Vec<String> = [
            "sweep.realizations=2",
            "sweep.reductions=[1.0]",
            "sweep.dampers=[\"c11\"]",
            "track.length_m=300",
            "sweep.window_s=0",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        s.extend(extra.iter().map(|s| s.to_string()));
        railfault::scenario::Scenario::defaults_with(&s).unwrap()
    };
    let no_progress = |_: u64, _: u64| {};
    let (plain_dir, full_dir, own_dir) = (d.join("plain"), d.join("full"), d.join("own"));
    let opts = |out: &'static str, resume: bool| SweepOptions {
        out_dir: match out {
            "plain" => &plain_dir,
            "full" => &full_dir,
            _ => &own_dir,
        },
        shard: Shard::ALL,
        resume,
        progress: &no_progress,
        inputs: &[],
    };
    let plain = BatchedBackend::new().with_covariance(false);
    let full = BatchedBackend::new();
    let sc = sets(&[]);
    run_sweep(&sc, &plain, &opts("plain", false)).unwrap();
    run_sweep(&sc, &full, &opts("full", false)).unwrap();
    let head = |dir: &str| {
        let s = std::fs::read_to_string(d.join(dir).join("runs.csv")).unwrap();
        s.lines().next().unwrap().to_string()
    };
    assert!(head("plain").ends_with(",C1,C2"), "{}", head("plain"));
    assert!(head("full").contains(",carbody_pitch,"), "{}", head("full"));
    assert!(head("full").ends_with(",trans22"), "{}", head("full"));
    assert!(!d
        .join("plain")
        .join(railfault::runs_csv::COVARIANCE_FILE)
        .exists());
    assert!(d
        .join("full")
        .join(railfault::runs_csv::COVARIANCE_FILE)
        .exists());

    let own = sets(&["features.zz=B11 - B12"]);
    let e = run_sweep(&own, &plain, &opts("own", false)).unwrap_err();
    assert!(
        matches!(&e, SweepError::Refused(r) if r.message.contains("window covariance")
            && r.remedy == railfault::remedy::Remedy::CpuEngine),
        "{e}"
    );
    for (dir, engine) in [("full", &plain), ("plain", &full)] {
        let e = run_sweep(&sc, engine, &opts(dir, true)).unwrap_err();
        assert!(
            matches!(&e, SweepError::Refused(r) if r.message.contains("would not match")),
            "{dir}: {e}"
        );
    }
}
