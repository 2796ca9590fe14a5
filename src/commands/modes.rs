//! `railfault modes`: natural frequencies, damping ratios and dominant DOFs of the model.

use super::{print_stdout, Format};
use crate::model;
use crate::scenario::Scenario;

/// Prints the modes of the scenario's `[run]` model in `format`.
pub fn run(sc: &Scenario, format: Format) -> anyhow::Result<()> {
    let m = crate::jobs::run_model(sc)?;
    let modes = model::modes::modes(&m);
    let mut out = String::new();
    match format {
        Format::Table => {
            out += &format!(
                "{}-DOF model: {} modes\n{:>4} {:>10} {:>10} {:>8}  dominant DOFs (kinetic-energy share)\n",
                sc.run.model.label(),
                modes.len(),
                "#",
                "f_n [Hz]",
                "f_d [Hz]",
                "zeta"
            );
            for (i, md) in modes.iter().enumerate() {
                let dom: Vec<String> = md
                    .participation
                    .iter()
                    .take(3)
                    .filter(|(_, s)| *s >= 0.05)
                    .map(|(n, s)| format!("{n} {:.0}%", 100.0 * s))
                    .collect();
                out += &format!(
                    "{:>4} {:>10.3} {:>10.3} {:>8.4}  {}\n",
                    i + 1,
                    md.frequency_hz,
                    md.damped_frequency_hz,
                    md.damping_ratio,
                    dom.join(", ")
                );
            }
        }
        Format::Csv => {
            out += "mode,frequency_hz,damped_frequency_hz,damping_ratio,dominant_dof,share\n";
            for (i, md) in modes.iter().enumerate() {
                let (n, s) = md.participation[0];
                out += &format!(
                    "{},{},{},{},{},{}\n",
                    i + 1,
                    md.frequency_hz,
                    md.damped_frequency_hz,
                    md.damping_ratio,
                    n,
                    s
                );
            }
        }
        Format::Json => {
            let v: Vec<serde_json::Value> = modes
                .iter()
                .map(|md| {
                    serde_json::json!({
                        "frequency_hz": md.frequency_hz,
                        "damped_frequency_hz": md.damped_frequency_hz,
                        "damping_ratio": md.damping_ratio,
                        "dominant": md.participation.iter().take(3)
                            .map(|(n, s)| serde_json::json!({"dof": n, "share": s}))
                            .collect::<Vec<_>>(),
                    })
                })
                .collect();
            out = serde_json::to_string_pretty(&serde_json::json!({
                "model": sc.run.model.label(), "modes": v }))?
                + "\n";
        }
    }
    print_stdout(&out)
}
