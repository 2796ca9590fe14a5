//! `railfault rms`: RMS accelerations at the measurement points, by the exact stationary
//! spectral method or from one simulated realization.

use super::{print_stdout, Format};
use crate::backend::BackendChoice;
use crate::jobs;
use crate::scenario::Scenario;

/// How `rms` computes the RMS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Exact stationary RMS over the synthesis lines.
    Spectral,
    /// One simulated realization.
    Time,
}

/// Prints the RMS of the scenario's `[run]` configuration.
pub fn run(sc: &Scenario, method: Method, format: Format, b: BackendChoice) -> anyhow::Result<()> {
    let ss = jobs::run_state_space(sc)?;
    let names = sc.run.model.point_names();
    let values = match method {
        Method::Spectral => jobs::spectral_rms(sc, &ss),
        Method::Time => {
            let mut s = sc.clone();
            s.run.window_s = 0.0;
            let job = jobs::single_job(&s, &ss)?;
            let backend = super::backend(
                b,
                format == Format::Json || format == Format::Csv,
                sc.run.model,
                sc.inputs(),
            )?;
            let out = backend.run(std::slice::from_ref(&job))?;
            out[0].rms()[0].clone()
        }
    };
    let method_name = match method {
        Method::Spectral => "spectral",
        Method::Time => "time",
    };
    let out = match format {
        Format::Table => {
            let mut s = format!(
                "RMS acceleration [m/s²], {}-DOF, σ = {} mm, {} km/h, {} method\n",
                sc.run.model.label(),
                sc.sigma_mm(),
                sc.run.speed_kmh,
                method_name
            );
            for (n, v) in names.iter().zip(&values) {
                s += &format!("{n:>6} {v:>9.4}\n");
            }
            s
        }
        Format::Csv => {
            let mut s = String::from("point,rms_m_s2\n");
            for (n, v) in names.iter().zip(&values) {
                s += &format!("{n},{v}\n");
            }
            s
        }
        Format::Json => {
            let points: serde_json::Map<String, serde_json::Value> = names
                .iter()
                .zip(&values)
                .map(|(n, v)| (n.to_string(), serde_json::json!(v)))
                .collect();
            serde_json::to_string_pretty(&serde_json::json!({
                "points": points,
                "units": "m/s^2",
                "model": sc.run.model.label(),
                "method": method_name,
                "sigma_mm": sc.sigma_mm(),
                "speed_kmh": sc.run.speed_kmh,
                "damping": sc.damping,
            }))? + "\n"
        }
    };
    print_stdout(&out)
}
