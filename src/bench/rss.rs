//! The default study's peak RSS, in-process.

use super::*;

/// Peak RSS (MiB) of this process while it runs the default study's sweep with
/// `realizations` per configuration on the CPU engine, in-process: the kernel's high-water mark
/// is reset first (Linux `clear_refs` 5), so the figure is the sweep's peak over the bench's own
/// baseline memory, not the bench's earlier peak.
pub(super) fn study_peak_rss(tmp: &Path, realizations: usize) -> anyhow::Result<(u64, f64)> {
    let text = format!("{STUDY_TOML}\n");
    let sc = Scenario::from_toml(
        &text,
        "the default study",
        &[format!("sweep.realizations={realizations}")],
    )?;
    std::fs::write("/proc/self/clear_refs", "5")
        .map_err(|e| anyhow::anyhow!("cannot reset the peak RSS (/proc/self/clear_refs): {e}"))?;
    let out_dir = tmp.join(format!("study_{realizations}"));
    let summary = crate::sweep::run_sweep(
        &sc,
        &BatchedBackend::new(),
        &crate::sweep::SweepOptions {
            out_dir: &out_dir,
            shard: crate::sweep::Shard::ALL,
            resume: false,
            progress: &|_, _| {},
            inputs: &[],
        },
    )?;
    let status = std::fs::read_to_string("/proc/self/status")?;
    let kib: f64 = status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| anyhow::anyhow!("no VmHWM in /proc/self/status (Linux only)"))?;
    Ok((summary.runs, kib / 1024.0))
}
