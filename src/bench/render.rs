//! The markdown of the main bench table.

use super::*;

pub(super) fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// What the main bench table reports: the runs measured, a row per engine and peer, and what
/// was measured beside them.
pub(super) struct MainTable<'a> {
    /// The bench's scenario (its `[run]` and track).
    pub sc: &'a Scenario,
    /// A run's job (its system's states).
    pub job: &'a RunJob,
    /// Runs asked for.
    pub runs: usize,
    /// Steps per run.
    pub steps: f64,
    /// Dense-equivalent flops per system-step.
    pub flops: f64,
    /// Threads of the CPU engines.
    pub threads: usize,
    pub rows: &'a [Row],
    /// The GEMM ceiling (f64, f32) in GFLOP/s, where measured.
    pub gemm: (Option<f64>, Option<f64>),
    /// The default study's peak RSS: (realizations, (runs, MiB)) per sweep measured.
    pub rss: &'a [(usize, (u64, f64))],
    /// Lines added below the table (what was not run, and why).
    pub notes: &'a [String],
}

/// The main table's markdown.
pub(super) fn render(table: &MainTable) -> String {
    let &MainTable {
        sc,
        job,
        runs,
        steps,
        flops,
        threads,
        rows,
        gemm,
        rss,
        notes,
    } = table;
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "# railfault bench\n");
    let _ = writeln!(
        s,
        "Machine: {} ({threads} threads). Runs: {runs} × {}-DOF, {} m at {} km/h, σ = {} mm, \
         dt = {:.6} s ({} steps per run, {} states), lines on the common grid (jitter off). \
         Dense-equivalent work: {:.2} kflop per system-step.\n",
        cpu_model(),
        sc.run.model.label(),
        sc.track.length_m,
        sc.run.speed_kmh,
        sc.sigma_mm(),
        sc.run.dt_s,
        steps,
        job.system.n_states(),
        flops / 1e3
    );
    match gemm {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                s,
                "Measured GEMM ceiling (NumPy BLAS, all cores): {a:.1} GFLOP/s f64, {b:.1} \
                 GFLOP/s f32.\n"
            );
        }
        _ => {
            let _ = writeln!(s, "GEMM ceiling: not measured (see notes).\n");
        }
    }
    let base = rows
        .iter()
        .find(|r| r.kind == Kind::Batched)
        .map(|r| r.per_run_ms());
    let _ = writeln!(
        s,
        "| engine | runs | ms per run | system-steps/s | GFLOP/s (dense-eq.) | % of ceiling | \
         × slower than railfault CPU batched | worst rel. RMS diff vs reference |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let gf = r.steps_per_s() * flops / 1e9;
        let pct = r
            .ceiling
            .map(|(c, name)| format!("{:.0} % of {name}", 100.0 * gf / c))
            .unwrap_or_else(|| "—".into());
        let ratio = base
            .map(|b| format!("{:.2}", r.per_run_ms() / b))
            .unwrap_or_else(|| "—".into());
        let acc = match r.accuracy {
            _ if r.kind == Kind::Reference => "(reference)".to_string(),
            Some(a) => format!("{a:.1e}"),
            None => "—".into(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.2} | {:.3e} | {:.2} | {} | {} | {} |",
            r.engine,
            r.runs,
            r.per_run_ms(),
            r.steps_per_s(),
            gf,
            pct,
            ratio,
            acc
        );
    }
    let _ = writeln!(s);
    for r in rows.iter().filter(|r| !r.note.is_empty()) {
        let _ = writeln!(s, "- {}: {}", r.engine, r.note);
    }
    let _ = writeln!(
        s,
        "- GFLOP/s are dense-equivalent (the same {:.2} kflop per system-step for every engine): \
         the batched CPU engine's modal kernel does a fraction of those flops, so its \
         dense-equivalent rate measures speed against the dense GEMM ceiling, not arithmetic \
         efficiency.",
        flops / 1e3
    );
    if let (Some(np), Some(b)) = (rows.iter().find(|r| r.kind == Kind::NumPy), base) {
        let _ = writeln!(
            s,
            "- railfault CPU batched is {:.1}× faster than the NumPy peer per run (target ≥ 5×).",
            np.per_run_ms() / b
        );
    }
    if let (Some(ls), Some(b)) = (rows.iter().find(|r| r.kind == Kind::Lsim), base) {
        let _ = writeln!(
            s,
            "- railfault CPU batched is {:.0}× faster than scipy.signal.lsim per run (target ≥ 100×).",
            ls.per_run_ms() / b
        );
    }
    if !rss.is_empty() {
        let parts: Vec<String> = rss
            .iter()
            .map(|(r, (runs, mib))| format!("{r} realizations ({runs} runs): {mib:.1} MiB"))
            .collect();
        let _ = writeln!(
            s,
            "- Peak RSS of the default study's sweep (CPU engine): {}.",
            parts.join("; ")
        );
    }
    for n in notes {
        let _ = writeln!(s, "- {n}");
    }
    s
}
