//! Band-limited, correlation and ratio features. Each test checks against an independent truth:
//! scipy's own filter design and `sosfilt` run over `simulate`'s time series of the same run,
//! the Monte Carlo mean of the stationary spectral band covariance, the reference engine for
//! the batched one, and the refusals of bad bands (exit 2, naming the feature).

use std::process::{Command, Stdio};
use std::sync::Arc;

use railfault::engine::band::{butter_bandpass, BandSet};
use railfault::engine::batched::BatchedBackend;
use railfault::engine::{self, reference, spectral, Backend, RunOutput};
use railfault::model::VehicleParams;
use railfault::track;

use crate::cli::{run, scratch, sweep, text, SMALL};
use crate::common::{job, per_wheel, track_spec, DT_S};
use crate::peers::python_with;

/// The scenario of the time-series check: the 20-DOF model with differing rails (cross-level
/// 0.3, the secondary at ±2 m so that the roll is real), a weakened damper, perfect sensors.
const RAILS: &[&str] = &[
    "--set",
    "track.cross_level_ratio=0.3",
    "--set",
    "vehicle.secondary_lateral_base=2.0",
    "--set",
    "track.length_m=600",
    "--set",
    "features.band_B11={ expr = \"B11\", band_hz = [4.0, 9.0] }",
    "--set",
    "features.band_roll1={ expr = \"B11 - B12\", band_hz = [5.0, 8.0] }",
    "--set",
    "features.corr_frames={ corr = [\"B11\", \"B21\"] }",
    "--set",
    "features.corr_band={ corr = [\"B12\", \"B22\"], band_hz = [4.0, 9.0] }",
    "--set",
    "features.trans21={ ratio = [\"B21\", \"Bw21\"], band_hz = [4.0, 9.0] }",
];

/// What scipy computes from simulate's CSV for the features of [`RAILS`], per window: one
/// JSON object per window, each feature's value.
const SCIPY_FEATURES: &str = r#"
import json, sys
import numpy as np
from scipy.signal import butter, sosfilt
d = np.genfromtxt(sys.argv[1], delimiter=",", names=True)
fs = 1.0 / (d["t_s"][1] - d["t_s"][0])
y = lambda p: d[p + "_m_s2"]
bp = lambda x, b: sosfilt(butter(2, b, btype="bandpass", fs=fs, output="sos"), x)
sig = {
    "band_B11": (bp(y("B11"), [4.0, 9.0]),),
    "band_roll1": (bp(y("B11") - y("B12"), [5.0, 8.0]),),
    "corr_frames": (y("B11"), y("B21")),
    "corr_band": (bp(y("B12"), [4.0, 9.0]), bp(y("B22"), [4.0, 9.0])),
    "trans21": (bp(y("B21"), [4.0, 9.0]), bp(y("Bw21"), [4.0, 9.0])),
}
out = {}
for w in sorted(set(int(v) for v in d["window"] if v >= 0)):
    m = d["window"] == w
    v = {}
    for k, s in sig.items():
        if k.startswith("corr"):
            x, z = s[0][m], s[1][m]
            v[k] = float(np.sum(x * z) / np.sqrt(np.sum(x * x) * np.sum(z * z)))
        elif k.startswith("trans"):
            v[k] = float(np.sqrt(np.mean(s[0][m] ** 2) / np.mean(s[1][m] ** 2)))
        else:
            v[k] = float(np.sqrt(np.mean(s[0][m] ** 2)))
    out[str(w)] = v
print(json.dumps(out))
"#;

/// Guards the band-limited features against scipy, the design's stated truth: with perfect
/// sensors, every band RMS and ratio of a sweep's run equals the RMS of `simulate`'s time series
/// of the same run through `scipy.signal.butter(2, band, "bandpass", fs, output="sos")` and
/// `sosfilt` (from its first sample, zero state) to 1e-4, and a correlation to 1e-6, on the
/// 20-DOF model with differing rails. Measured: ~1e-12 (the batched sweep against the reference
/// engine's series, ~1e-11 apart; the filter itself adds rounding only).
#[test]
fn sweep_band_features_are_scipys_filter_over_the_simulated_series() {
    if !python_with("numpy, scipy.signal") {
        return;
    }
    let d = scratch("band-scipy");
    let out = d.join("sweep");
    let o = sweep(&out, RAILS);
    assert!(o.status.success(), "{}", text(&o));
    let (config, realization) = ("2", "1");
    let csv = d.join("sim.csv");
    let mut args = vec!["simulate", "--out", csv.to_str().unwrap()];
    args.extend_from_slice(SMALL);
    args.extend_from_slice(RAILS);
    args.extend(["--realization", realization, "--config", config]);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    let py = Command::new("python3")
        .args(["-c", SCIPY_FEATURES, csv.to_str().unwrap()])
        .stdin(Stdio::null())
        .output()
        .expect("python3 runs");
    assert!(py.status.success(), "{}", text(&py));
    let want: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();

    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = runs.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|c| *c == n).unwrap();
    let mut checked = 0;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[0] != config || f[1] != realization {
            continue;
        }
        let w = &want[f[3]];
        for name in [
            "band_B11",
            "band_roll1",
            "corr_frames",
            "corr_band",
            "trans21",
        ] {
            let got: f64 = f[col(name)].parse().unwrap();
            let exp = w[name].as_f64().unwrap();
            let rtol = if name.starts_with("corr") { 1e-6 } else { 1e-4 };
            let rel = (got / exp - 1.0).abs();
            assert!(
                rel <= rtol,
                "window {} {name}: runs.csv {got} vs scipy {exp} ({rel:.2e})",
                f[3]
            );
            checked += 1;
        }
    }
    assert!(checked >= 10, "several windows checked ({checked})");
    // The manifest says which columns are correlations, ratios and band-limited.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(
        m["correlations"],
        serde_json::json!(["corr_band", "corr_frames"])
    );
    assert_eq!(m["ratios"], serde_json::json!(["trans21"]));
    assert_eq!(m["bands_hz"]["band_roll1"], serde_json::json!([5.0, 8.0]));
}

/// Guards the design against scipy's coefficients themselves: `butter_bandpass` gives
/// `scipy.signal.butter(2, band, btype="bandpass", fs, output="sos")`'s two sections, in scipy's
/// order, to 1e-12 of each coefficient's scale (the same formulas, rounded differently).
#[test]
fn the_design_is_scipys_sos() {
    if !python_with("numpy, scipy.signal") {
        return;
    }
    let bands = [
        [4.0, 9.0],
        [5.0, 8.0],
        [0.5, 2.0],
        [50.0, 400.0],
        [300.0, 1000.0],
    ];
    let script = format!(
        "import json\nfrom scipy.signal import butter\nprint(json.dumps([butter(2, b, \
         btype='bandpass', fs={}, output='sos').tolist() for b in {:?}]))",
        1.0 / DT_S,
        bands
    );
    let py = Command::new("python3")
        .args(["-c", &script])
        .stdin(Stdio::null())
        .output()
        .expect("python3 runs");
    assert!(py.status.success(), "{}", text(&py));
    let want: Vec<Vec<Vec<f64>>> = serde_json::from_slice(&py.stdout).unwrap();
    for (b, w) in bands.iter().zip(&want) {
        let sos = butter_bandpass(b[0], b[1], DT_S);
        for (s, row) in sos.sections.iter().zip(w) {
            let got = [s.b[0], s.b[1], s.b[2], 1.0, s.a[0], s.a[1]];
            let scale = row.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (g, e) in got.iter().zip(row) {
                assert!(
                    (g - e).abs() <= 1e-12 * scale,
                    "{b:?}: section {got:?} vs scipy {row:?}"
                );
            }
        }
    }
}

/// Guards the spectral band covariance: the Monte Carlo mean of 12 full runs' band mean squares
/// (the reference engine's filters) of points and of a left-minus-right difference lies within 3
/// standard errors (+1e-4 relative, the line sum's rounding and the filter's decayed transient)
/// of the spectral sum weighted by |H(e^{iωΔt})|², on a 20-DOF vehicle with a weakened damper
/// and independent rails; and the batched engine's band covariance is the reference's to 1e-9.
#[test]
fn spectral_band_rms_is_the_monte_carlo_mean() {
    let (ss, sys) = per_wheel(
        &VehicleParams {
            secondary_lateral_base: 2.0,
            ..VehicleParams::default()
        },
        [1.0, 1.0, 0.5, 1.0],
    );
    let mut spec = track_spec(1.55);
    spec.cross_level_ratio = 0.3;
    spec.jitter = true;
    let jobs: Vec<_> = (0..12)
        .map(|r| {
            let tr = Arc::new(track::realization(&spec, 9, 80 + r));
            job(&sys, &tr, 137.0, 2000.0, 0.0)
        })
        .collect();
    // Points B11, B21, Bw11, B12 (model order 0, 1, 2, 4) in the bogie band.
    let set = BandSet {
        band_hz: [4.0, 9.0],
        points: vec![0, 1, 2, 4],
    };
    let bands = std::slice::from_ref(&set);
    let outs: Vec<RunOutput> = reference::ReferenceBackend.run_bands(&jobs, bands).unwrap();
    let batched = BatchedBackend::new().run_bands(&jobs, bands).unwrap();
    for (a, b) in batched.iter().zip(&outs) {
        for (x, y) in a.band_covariance[0][0].iter().zip(&b.band_covariance[0][0]) {
            assert!(
                (x - y).abs() <= 1e-9 * y.abs().max(1e-6),
                "batched {x} vs reference {y}"
            );
        }
    }
    let delays = VehicleParams::default().wheelset_delays_m();
    let v = 137.0 / 3.6;
    let l = track::lines(&spec);
    let h = track::cross_lines(&spec).expect("ratio > 0");
    let sos = set.sos(DT_S);
    let sigma = spectral::stationary_band_covariance(
        &ss,
        (&l.omega_rad_m, &l.amp_m),
        Some((&h.omega_rad_m, &h.amp_m)),
        v,
        &delays,
        &sos,
        DT_S,
        &set.points,
    );
    let n_pts = set.points.len();
    // The set's local indices: B11 = 0, B21 = 1, Bw11 = 2, B12 = 3.
    let combos: [(&str, Vec<(usize, f64)>); 4] = [
        ("B11", vec![(0, 1.0)]),
        ("B21", vec![(1, 1.0)]),
        ("Bw11", vec![(2, 1.0)]),
        ("B11 - B12", vec![(0, 1.0), (3, -1.0)]),
    ];
    for (name, terms) in combos {
        let want = engine::combination_mean_square(&sigma, n_pts, &terms);
        let x: Vec<f64> = outs
            .iter()
            .map(|o| engine::combination_mean_square(&o.band_covariance[0][0], n_pts, &terms))
            .collect();
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let sd = (x.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let se = sd / n.sqrt();
        assert!(want > 0.0, "{name}: a real signal");
        assert!(
            (mean - want).abs() <= 3.0 * se + 1e-4 * want,
            "{name}: MC band mean square {mean} vs spectral {want} (SE {se})"
        );
    }
}

/// Guards the batched engine's promise for the filters: a run's band covariance is bit for
/// bit the same whatever its block mates, block size or job order (each lane's own arithmetic).
#[test]
fn batched_band_sums_do_not_depend_on_the_block() {
    let (_, sys) = per_wheel(&VehicleParams::default(), [1.0, 0.7, 1.0, 1.0]);
    let (_, other) = per_wheel(&VehicleParams::default(), [1.0, 1.0, 1.0, 0.4]);
    let mut spec = track_spec(1.7);
    spec.cross_level_ratio = 0.3;
    let jobs: Vec<_> = (0..6)
        .map(|r| {
            let tr = Arc::new(track::realization(&spec, 5, r));
            job(
                if r % 2 == 0 { &sys } else { &other },
                &tr,
                130.0 + r as f64,
                500.0,
                2.0,
            )
        })
        .collect();
    let bands = [
        BandSet {
            band_hz: [4.0, 9.0],
            points: vec![0, 1, 4, 5],
        },
        BandSet {
            band_hz: [5.0, 8.0],
            points: vec![2, 6],
        },
    ];
    let all = BatchedBackend::new().run_bands(&jobs, &bands).unwrap();
    let reversed: Vec<_> = jobs.iter().rev().cloned().collect();
    let rev = BatchedBackend::new()
        .with_lanes(8)
        .run_bands(&reversed, &bands)
        .unwrap();
    for (i, j) in jobs.iter().enumerate() {
        let alone = BatchedBackend::new()
            .run_bands(std::slice::from_ref(j), &bands)
            .unwrap();
        assert_eq!(
            all[i].band_covariance, alone[0].band_covariance,
            "run {i} alone"
        );
        assert_eq!(all[i].mean_square, alone[0].mean_square, "run {i} alone");
        assert_eq!(
            all[i].band_covariance,
            rev[jobs.len() - 1 - i].band_covariance,
            "run {i}, reversed in blocks of 8"
        );
        assert_eq!(all[i].band_covariance.len(), 2);
        assert_eq!(all[i].band_covariance[0].len(), j.grid.n_windows);
    }
    // Without bands the outputs are those of `run`, bit for bit.
    let plain = BatchedBackend::new().run(&jobs).unwrap();
    for (a, b) in plain.iter().zip(&all) {
        assert_eq!(a.mean_square, b.mean_square);
        assert_eq!(a.covariance, b.covariance);
        assert!(a.band_covariance.is_empty());
    }
}

/// Guards the refusals: a band at or below 0 Hz, inverted, at or above Nyquist, or too narrow
/// (or too low) for the window and a malformed table are each exit 2 with a message naming
/// `features.NAME` (a band plan past the GPU kernels' limits: tests/it/gpu_band.rs).
#[test]
fn bad_bands_are_exit_2_naming_the_feature() {
    let d = scratch("band-bad");
    for (i, (value, why)) in [
        ("{ expr = \"B11\", band_hz = [0.0, 9.0] }", "> 0"),
        ("{ expr = \"B11\", band_hz = [-2, 9] }", "> 0"),
        (
            "{ expr = \"B11\", band_hz = [9.0, 4.0] }",
            "upper edge must exceed",
        ),
        ("{ expr = \"B11\", band_hz = [4.0, 1024.0] }", "Nyquist"),
        ("{ expr = \"B11\", band_hz = [4.0, 4.1] }", "resolves"),
        (
            "{ corr = [\"B11\", \"B21\"], band_hz = [0.1, 9.0] }",
            "resolves",
        ),
        ("{ expr = \"B11\", band_hz = [4.0] }", "two numbers"),
        (
            "{ expr = \"B11\", corr = [\"B11\", \"B21\"] }",
            "exactly one",
        ),
        ("{ ratio = [\"B11\"] }", "two expressions"),
        ("{ expr = \"B11\", band = [4.0, 9.0] }", "unknown key"),
        ("{ ratio = [\"B11\", \"X9\"] }", "no point"),
    ]
    .iter()
    .enumerate()
    {
        let set = format!("features.bad={value}");
        let o = sweep(&d.join(format!("s{i}")), &["--set", &set]);
        assert_eq!(o.status.code(), Some(2), "{value}: {}", text(&o));
        let msg = text(&o);
        assert!(msg.contains("features.bad"), "{value}: {msg}");
        assert!(msg.contains(why), "{value}: {msg}");
        assert!(!msg.contains("panicked"), "{value}: {msg}");
    }
}

/// Guards the explorer's offer: a 20-DOF table with the built-in columns offers each
/// band-limited feature to exactly the sets that hold every point it reads (the correlation
/// along the left side needs B11 and B21, a wheel's transmissibility its frame point and axle
/// box), and a column the table lacks (a table without the band family) is not offered.
#[test]
fn the_explorer_offers_band_features_to_the_sets_with_their_points() {
    use railfault::model::ModelKind;
    use railfault::scenario::features;
    let all = features::builtin(ModelKind::Dof20, None).unwrap();
    let mut points: Vec<String> = ModelKind::Dof20
        .point_names()
        .iter()
        .map(|p| p.to_string())
        .collect();
    let n = points.len();
    points.extend(
        all.iter()
            .filter(|f| f.name != "trans22")
            .map(|f| f.name.clone()),
    );
    let table = railfault::detect::RunTable {
        points: points.clone(),
        rows: Vec::new(),
    };
    let dir = scratch("band-explorer");
    let (sensors, named) = railfault::commands::explore::columns(
        &table,
        &dir.join("runs.csv"),
        railfault::detect::explore::FeatureFamily::All,
    )
    .unwrap();
    assert_eq!(
        sensors,
        (0..n).collect::<Vec<_>>(),
        "the model's points are the sensors"
    );
    let needs = |name: &str| -> Option<Vec<&str>> {
        let c = named.iter().find(|c| c.name == name)?;
        let mut v: Vec<&str> = c
            .needs
            .iter()
            .map(|&s| points[sensors[s]].as_str())
            .collect();
        v.sort_unstable();
        Some(v)
    };
    assert_eq!(needs("corr_left"), Some(vec!["B11", "B21"]));
    assert_eq!(needs("corr_right"), Some(vec!["B12", "B22"]));
    assert_eq!(needs("trans21"), Some(vec!["B21", "Bw21"]));
    assert_eq!(needs("band_roll2"), Some(vec!["B21", "B22"]));
    assert_eq!(needs("band_B12"), Some(vec!["B12"]));
    assert_eq!(needs("trans22"), None, "not a column of this table");
}

/// Guards how an analysis reads a correlation column: with the sweep's manifest beside it, a
/// negative correlation is read, held as e^{atanh ρ} (so the ln every score takes is Fisher's
/// z); without the manifest (measured data) the column is an RMS and a negative value is
/// refused as before.
#[test]
fn analyses_read_a_correlation_column_on_fishers_scale() {
    let d = scratch("band-read");
    let head = railfault::runs_csv::LEADING_COLUMNS.join(",") + ",B11,c";
    let rows = format!("{head}\n0,0,0,0,1,1,1,1,1.5,137,0,1.2,-0.5\n");
    std::fs::write(d.join("runs.csv"), &rows).unwrap();
    let e = railfault::detect::read_runs(&d.join("runs.csv")).unwrap_err();
    assert!(e.to_string().contains("negative"), "{e}");
    std::fs::write(d.join("manifest.json"), r#"{"correlations": ["c"]}"#).unwrap();
    let t = railfault::detect::read_runs(&d.join("runs.csv")).unwrap();
    let z = t.rows[0].rms[1].ln();
    assert!(
        (z - (-0.5f64).atanh()).abs() < 1e-15,
        "ln {z} vs atanh(-0.5)"
    );
    assert_eq!(t.rows[0].rms[0], 1.2);
}
