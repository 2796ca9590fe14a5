//! `railfault export`: the matrices, track lines and reference results of N runs of the `[run]`
//! configuration, as `.npy` files and a `meta.json`, for the peer benchmarks in `benches/peers/`.
//!
//! Owns the export layout and a minimal `.npy` (format 1.0) writer. Computes no physics of its
//! own: the matrices come from `engine::discretize` and the model, the lines from `track`, the
//! reference mean squares from the CPU f64 engine. Writes into a temporary sibling folder and
//! renames it into place, so a failed export leaves nothing half-written.
//!
//! Layout of `DIR` (n states, m = 4 inputs, p points, N runs, K lines):
//! - `phi.npy` n×n, `gamma.npy` n×2m, `c.npy` p×n, `d.npy` p×2m: the shifted-state recursion
//!   x̃ₙ₊₁ = Φ x̃ₙ + Γ wₙ, yₙ = C̃ x̃ₙ + D̃ wₙ, wₙ = [η₁..η₄, η̇₁..η̇₄] (η̇ = dη/dt);
//! - `a.npy` n×n, `b.npy` n×m, `cc.npy` p×n, `dc.npy` p×m: ẋ = A x + B η, y = C x + D η;
//! - `omega.npy` N×K (rad/m), `amp.npy` N×K (m), `phase.npy` N×K (rad): each run's lines;
//! - `meta.json`: the time grid, speeds, delays, ramp, point names and the reference mean squares.
//!
//! `DIR` may be absent, an empty folder, or an earlier export (a folder holding only export files,
//! with a `meta.json` whose `format` is [`FORMAT`]), which is replaced whole. Anything else is
//! refused, so an export never deletes files it did not write.

use std::path::Path;

use nalgebra::DMatrix;

use crate::engine::{reference::ReferenceBackend, Backend};
use crate::files::OutputSet;
use crate::jobs;
use crate::scenario::Scenario;

/// The `format` tag of an export's `meta.json`.
pub const FORMAT: &str = "railfault-export";
/// Version of the layout; bump when a file or field changes meaning.
pub const FORMAT_VERSION: u32 = 1;

/// Every file an export writes.
pub const FILES: [&str; 12] = [
    "phi.npy",
    "gamma.npy",
    "c.npy",
    "d.npy",
    "a.npy",
    "b.npy",
    "cc.npy",
    "dc.npy",
    "omega.npy",
    "amp.npy",
    "phase.npy",
    "meta.json",
];

/// A `.npy` file (format 1.0) of a row-major f64 matrix `rows × cols`.
pub fn npy_bytes(rows: usize, cols: usize, row_major: &[f64]) -> Vec<u8> {
    assert_eq!(
        row_major.len(),
        rows * cols,
        "npy: data does not fill the shape"
    );
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // magic (6) + version (2) + header length (2) + header, padded to a multiple of 64 with spaces
    // and closed by a newline.
    let unpadded = 10 + dict.len() + 1;
    let header_len = dict.len() + 1 + (64 - unpadded % 64) % 64;
    let mut out = Vec::with_capacity(10 + header_len + 8 * row_major.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(10 + header_len - 1, b' ');
    out.push(b'\n');
    for v in row_major {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

fn matrix_npy(m: &DMatrix<f64>) -> Vec<u8> {
    // nalgebra stores columns; the transpose's storage is the row-major order.
    npy_bytes(m.nrows(), m.ncols(), m.transpose().as_slice())
}

fn rows_npy(rows: &[&[f64]]) -> Vec<u8> {
    let cols = rows.first().map_or(0, |r| r.len());
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
    npy_bytes(rows.len(), cols, &flat)
}

/// Writes the discrete system, the continuous state space, the track lines and the reference mean
/// squares of realizations 0..`runs` of `run.seed` into `out` (see the module docs for the layout).
pub fn export(sc: &Scenario, runs: usize, out: &Path) -> anyhow::Result<crate::engine::TimeGrid> {
    if runs == 0 {
        anyhow::bail!("0 runs: an export needs at least one run (realizations 0..N of run.seed)");
    }
    if sc.run.model == crate::model::ModelKind::Dof20 && sc.track.cross_level_ratio > 0.0 {
        anyhow::bail!(
            "track.cross_level_ratio = {}: the export layout (and its peers) take the four \
             centreline inputs of identical rails; export with track.cross_level_ratio = 0",
            sc.track.cross_level_ratio
        );
    }
    if sc.run.wheel_eccentricity_mm > 0.0 {
        anyhow::bail!(
            "run.wheel_eccentricity_mm = {}: the export layout (and its peers) take the track \
             lines alone; export with run.wheel_eccentricity_mm = 0",
            sc.run.wheel_eccentricity_mm
        );
    }
    let set = OutputSet::begin(out, "export", &[], &[])?;
    let written = (|| -> anyhow::Result<crate::engine::TimeGrid> {
        let ss = jobs::run_state_space(sc)?;
        let jobs = jobs::run_jobs(sc, &ss, 0..runs as u64)?;
        let reference = ReferenceBackend.run(&jobs)?;
        let sys = &jobs[0].system;
        let grid = jobs[0].grid;

        let mut files: Vec<(&str, Vec<u8>)> = vec![
            ("phi.npy", matrix_npy(&sys.phi)),
            ("gamma.npy", matrix_npy(&sys.gamma)),
            ("c.npy", matrix_npy(&sys.c)),
            ("d.npy", matrix_npy(&sys.d)),
            ("a.npy", matrix_npy(&ss.a)),
            ("b.npy", matrix_npy(&ss.b)),
            ("cc.npy", matrix_npy(&ss.c)),
            ("dc.npy", matrix_npy(&ss.d)),
        ];
        let lines = |f: fn(&crate::track::Realization) -> &[f64]| {
            rows_npy(&jobs.iter().map(|j| f(&j.track)).collect::<Vec<_>>())
        };
        files.push(("omega.npy", lines(|t| t.omega_rad_m.as_slice())));
        files.push(("amp.npy", lines(|t| t.amp_m.as_slice())));
        files.push(("phase.npy", lines(|t| t.phase_rad.as_slice())));

        let d = &sc.damping;
        let meta = serde_json::json!({
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "railfault_version": env!("CARGO_PKG_VERSION"),
            "model": sc.run.model.label(),
            "n_states": sys.n_states(),
            "n_inputs": sys.n_inputs(),
            "points": sc.run.model.point_names(),
            "runs": runs,
            "seed": sc.run.seed,
            "realizations": [0, runs],
            "damping": {"c11": d.c11, "c12": d.c12, "c21": d.c21, "c22": d.c22},
            "sigma_mm": sc.sigma_mm(),
            "speed_kmh": sc.run.speed_kmh,
            "speed_mps": jobs.iter().map(|j| j.speed_mps).collect::<Vec<_>>(),
            "delays_m": jobs[0].delays_m,
            "ramp_m": jobs[0].track.ramp_m,
            "length_m": sc.track.length_m,
            "components": sc.track.components,
            "jitter": sc.track.jitter,
            "dt_s": sys.dt_s,
            "n_steps": grid.n_steps,
            "eval_start": grid.eval_start,
            "window_steps": grid.window_steps,
            "n_windows": grid.n_windows,
            "input": "w_n = [eta_1..eta_4, deta_1/dt..deta_4/dt] at t_n = n*dt_s; for wheelset j, \
                      x = (speed_mps*dt_s)*n - delays_m[j], eta_j = f(x) * sum_k amp_k \
                      cos(omega_k x + phase_k), deta_j/dt = speed_mps * d(eta_j)/dx",
            "ramp": "f(x) = 0 for x <= 0, 1 for x >= ramp_m (or ramp_m <= 0), else 10s^3 - 15s^4 + \
                     6s^5 with s = x/ramp_m",
            "windows": "window w covers samples eval_start + w*window_steps .. + window_steps \
                        (exclusive); mean square = sum of y^2 / window_steps",
            "reference_engine": ReferenceBackend.describe(),
            "reference_mean_square_units": "(m/s^2)^2",
            "reference_mean_square": reference.iter().map(|o| &o.mean_square).collect::<Vec<_>>(),
        });
        files.push((
            "meta.json",
            (serde_json::to_string_pretty(&meta)? + "\n").into_bytes(),
        ));
        debug_assert!(files.iter().map(|f| f.0).eq(FILES));
        for (name, bytes) in &files {
            set.write(name, bytes)?;
        }
        Ok(grid)
    })();
    let grid =
        written.map_err(|e| e.context(format!("{}: the export was not written", out.display())))?;
    set.commit()?;
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_padded_to_64_bytes_and_data_follows_in_row_order() {
        let b = npy_bytes(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let header_len = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        assert_eq!(b[10 + header_len - 1], b'\n');
        let h = std::str::from_utf8(&b[10..10 + header_len]).unwrap();
        assert!(h.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }"));
        assert_eq!(b.len(), 10 + header_len + 48);
        let v = f64::from_le_bytes(
            b[10 + header_len + 8..10 + header_len + 16]
                .try_into()
                .unwrap(),
        );
        assert_eq!(v, 2.0);
        let m = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(matrix_npy(&m), b);
    }
}
