//! `railfault bench`: every engine and peer on the same runs, one markdown table.

use std::path::Path;

use super::print_stdout;
use crate::backend::BackendChoice;
use crate::scenario::Scenario;

/// Prints the Vulkan adapters present, one a line, best first: `hardware` or `software`, then
/// the adapter (for benches/gpu_check.sh's preflight).
#[cfg(feature = "gpu")]
pub fn adapters() -> anyhow::Result<()> {
    let found = crate::gpu::adapters_present();
    let mut s = String::new();
    for a in &found {
        let kind = if a.is_software {
            "software"
        } else {
            "hardware"
        };
        s.push_str(&format!("{kind}\t{a}\n"));
    }
    if found.is_empty() {
        s.push_str("none\tno Vulkan adapter found\n");
    }
    print_stdout(&s)
}

/// Without the GPU engine there are no adapters to list: refused (exit 2).
#[cfg(not(feature = "gpu"))]
pub fn adapters() -> anyhow::Result<()> {
    Err(crate::gpu::GpuError::NotBuilt.into())
}

/// Prints the bench table (and writes it to `out`).
pub fn run(
    sc: &Scenario,
    runs: usize,
    b: BackendChoice,
    gpu_only: bool,
    out: Option<&Path>,
) -> anyhow::Result<()> {
    if !(1..=crate::bench::MAX_RUNS).contains(&runs) {
        anyhow::bail!("--runs {runs}: allowed 1..={}", crate::bench::MAX_RUNS);
    }
    if gpu_only && b == BackendChoice::Cpu {
        anyhow::bail!("--gpu-only measures the GPU engine: use --backend gpu or auto");
    }
    let gpu = match b {
        BackendChoice::Cpu => crate::gpu::GpuOptions::default(),
        _ => crate::backend::gpu_options(b)?,
    };
    let table = crate::bench::run(sc, runs, b, gpu_only, &gpu)?;
    print_stdout(&table)?;
    if let Some(p) = out {
        crate::files::write_atomic(p, table.as_bytes())?;
    }
    Ok(())
}

/// Prints the host-share table (and writes it to `out`).
pub fn host_share(sc: &Scenario, runs: usize, out: Option<&Path>) -> anyhow::Result<()> {
    let table = crate::bench::render_host_share(&crate::bench::host_share(sc, runs)?);
    print_stdout(&table)?;
    if let Some(p) = out {
        crate::files::write_atomic(p, table.as_bytes())?;
    }
    Ok(())
}

/// Runs the study of `sc` into a temporary folder (removed afterwards, whatever the outcome) and
/// prints its time by stage against the budget (and writes the table to `out`).
pub fn study_time(
    sc: &Scenario,
    b: BackendChoice,
    inputs: &[&Path],
    out: Option<&Path>,
) -> anyhow::Result<()> {
    let tmp = std::env::temp_dir().join(format!("railfault-bench-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    eprintln!(
        "bench: the study into {} (removed afterwards; ~4 minutes on 2 cores)",
        tmp.display()
    );
    let times = super::study::run(
        sc,
        &tmp.join("study"),
        b,
        super::RunMode {
            resume: false,
            quiet: true,
        },
        inputs,
        &crate::detect::Targets::default(),
    );
    let _ = std::fs::remove_dir_all(&tmp);
    let table = crate::bench::render_study_time(&times?, rayon::current_num_threads());
    print_stdout(&table)?;
    if let Some(p) = out {
        crate::files::write_atomic(p, table.as_bytes())?;
    }
    Ok(())
}
