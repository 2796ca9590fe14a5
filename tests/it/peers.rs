//! `railfault export` and the peer benchmarks in benches/peers/: the exported files are the
//! engine's own matrices, lines and reference; an independent NumPy implementation of the same
//! method agrees with the reference engine, and scipy's lsim agrees where its first-order hold is
//! accurate. The Python checks skip (with a printed reason) where python3, numpy or scipy are
//! missing: they are a cross-check, not a requirement of CI.

use std::path::Path;
use std::process::{Command, Stdio};

use nalgebra::DMatrix;
use railfault::engine::{self, reference::ReferenceBackend, Backend};
use railfault::scenario::Scenario;
use railfault::{jobs, track};

use crate::cli::{run, scratch, text};

/// Two short 20-DOF runs: 300 m leaves ~4 s after the ramp, delays and settling.
const SHORT: &[&str] = &["--model", "20", "--set", "track.length_m=300"];

/// A `.npy` (format 1.0, '<f8', C order, 2-D) read back: (rows, cols, row-major data).
fn read_npy(path: &Path) -> (usize, usize, Vec<f64>) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &b[..8],
        b"\x93NUMPY\x01\x00",
        "{}: magic/version",
        path.display()
    );
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!(
        (10 + hl) % 64,
        0,
        "{}: header not 64-aligned",
        path.display()
    );
    let h = std::str::from_utf8(&b[10..10 + hl]).unwrap();
    assert!(
        h.ends_with('\n'),
        "{}: header lacks its newline",
        path.display()
    );
    assert!(
        h.contains("'descr': '<f8'") && h.contains("'fortran_order': False"),
        "{h}"
    );
    let shape = &h[h.find("'shape': (").unwrap() + 10..];
    let shape = &shape[..shape.find(')').unwrap()];
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(dims.len(), 2, "{}: shape {shape}", path.display());
    let data: Vec<f64> = b[10 + hl..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(
        data.len(),
        dims[0] * dims[1],
        "{}: data length",
        path.display()
    );
    (dims[0], dims[1], data)
}

#[track_caller]
fn assert_matrix(dir: &Path, name: &str, m: &DMatrix<f64>) {
    let (r, c, data) = read_npy(&dir.join(name));
    assert_eq!((r, c), m.shape(), "{name}: shape");
    assert_eq!(data, m.transpose().as_slice(), "{name}: values");
}

#[test]
fn export_files_are_the_engines_matrices_lines_and_reference() {
    let dir = scratch("export_readback").join("exp");
    let sets: Vec<String> = ["run.model=\"20\"", "track.length_m=300", "run.window_s=1"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let sc = Scenario::from_toml("", "test", &sets).unwrap();
    let runs = 3;
    railfault::export::export(&sc, runs, &dir).unwrap();

    // The matrices are engine::discretize of the scenario's model, and its state space.
    let ss = jobs::run_state_space(&sc).unwrap();
    let sys = engine::discretize(&ss, sc.run.dt_s);
    let (n, m, p) = (40, 4, 14);
    assert_eq!((sys.n_states(), sys.n_inputs(), sys.n_outputs()), (n, m, p));
    assert_matrix(&dir, "phi.npy", &sys.phi);
    assert_matrix(&dir, "gamma.npy", &sys.gamma);
    assert_matrix(&dir, "c.npy", &sys.c);
    assert_matrix(&dir, "d.npy", &sys.d);
    assert_matrix(&dir, "a.npy", &ss.a);
    assert_matrix(&dir, "b.npy", &ss.b);
    assert_matrix(&dir, "cc.npy", &ss.c);
    assert_matrix(&dir, "dc.npy", &ss.d);
    assert_eq!(read_npy(&dir.join("gamma.npy")).1, 2 * m);

    // Each row of the line files is realization r of run.seed.
    let spec = sc.track_spec(sc.sigma_mm());
    for file in ["omega.npy", "amp.npy", "phase.npy"] {
        let (r, k, data) = read_npy(&dir.join(file));
        assert_eq!((r, k), (runs, sc.track.components), "{file}: shape");
        for (i, row) in data.chunks(k).enumerate() {
            let tr = track::realization(&spec, sc.run.seed, i as u64);
            let want = match file {
                "omega.npy" => &tr.omega_rad_m,
                "amp.npy" => &tr.amp_m,
                _ => &tr.phase_rad,
            };
            assert_eq!(row, want.as_slice(), "{file}: row {i}");
        }
    }

    // meta.json: the grid and the reference engine's mean squares of the same runs.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    let jobs = jobs::run_jobs(&sc, &ss, 0..runs as u64).unwrap();
    let grid = jobs[0].grid;
    assert_eq!(meta["format"], railfault::export::FORMAT);
    assert_eq!(meta["n_steps"], grid.n_steps);
    assert_eq!(meta["eval_start"], grid.eval_start);
    assert_eq!(meta["window_steps"], grid.window_steps);
    assert_eq!(meta["n_windows"], grid.n_windows);
    assert!(grid.n_windows > 1, "run.window_s = 1 gives several windows");
    assert_eq!(meta["n_states"], n);
    assert_eq!(
        meta["points"],
        serde_json::json!(sc.run.model.point_names())
    );
    assert_eq!(meta["delays_m"], serde_json::json!(jobs[0].delays_m));
    assert_eq!(meta["speed_mps"].as_array().unwrap().len(), runs);
    let reference = ReferenceBackend.run(&jobs).unwrap();
    let exported = &meta["reference_mean_square"];
    for (r, out) in reference.iter().enumerate() {
        for (w, win) in out.mean_square.iter().enumerate() {
            for (i, v) in win.iter().enumerate() {
                let e = exported[r][w][i].as_f64().unwrap();
                // JSON text round trip: serde_json's parser may be one ulp off.
                assert!(
                    (e / v - 1.0).abs() < 1e-15,
                    "run {r} window {w} point {i}: {e} vs {v}"
                );
            }
        }
    }
}

/// Whether `python3` can import `modules`; prints why not.
pub(crate) fn python_with(modules: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .stdin(Stdio::null())
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        let _: Option<()> = super::common::skip(
            "RAILFAULT_REQUIRE_PEERS",
            "the Python peer cross-check",
            &format!("python3 cannot import {modules}"),
        );
    }
    ok
}

fn export_short(name: &str) -> std::path::PathBuf {
    let dir = scratch(name).join("exp");
    let mut args = vec!["export", "--runs", "2", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(SHORT);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    dir
}

/// Runs a peer script with --json; its one JSON line.
fn peer(script: &str, dir: &Path) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/peers")
        .join(script);
    let o = Command::new("python3")
        .arg(&path)
        .arg(dir)
        .arg("--json")
        .stdin(Stdio::null())
        .output()
        .expect("python3 runs");
    assert!(o.status.success(), "{script}: {}", text(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("{script}: {e}: {line}"))
}

#[test]
fn numpy_peer_agrees_with_the_reference_engine() {
    if !python_with("numpy") {
        return;
    }
    let dir = export_short("peer_numpy");
    let v = peer("numpy_peer.py", &dir);
    assert_eq!(v["peer"], "numpy");
    assert_eq!(v["runs"], 2);
    let worst = v["worst_rel_rms_diff"].as_f64().unwrap();
    // An independent implementation of the same exact discretisation and analytic input: only
    // rounding separates them (~1e-13 measured; the input's phasor re-anchoring bounds the
    // reference's own input error near 1e-13).
    assert!(worst <= 1e-9, "numpy peer vs reference: {v}");
    for key in [
        "seconds",
        "seconds_per_run",
        "system_steps_per_s",
        "n_steps",
        "threads",
    ] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}: {v}");
    }
}

#[test]
fn scipy_lsim_agrees_at_the_frame_points() {
    if !python_with("numpy, scipy.signal") {
        return;
    }
    let dir = export_short("peer_lsim");
    let v = peer("scipy_lsim.py", &dir);
    assert_eq!(v["peer"], "scipy_lsim");
    let by_point = v["rel_rms_diff_by_point"].as_object().unwrap();
    assert_eq!(by_point.len(), 14);
    for (point, rel) in by_point {
        let rel = rel.as_f64().unwrap();
        eprintln!("lsim (first-order hold) vs reference at {point}: {rel:.2e}");
        // The frame points see little of the hold's error (~5e-5 measured; docs/design.md §5: < 0.1 %);
        // 10 % is the cross-check's bound. The axle boxes carry its known ~4.5 % and are not
        // held to it.
        if !point.starts_with("Bw") {
            assert!(rel <= 0.10, "{point}: {rel} ({v})");
        }
    }
}
