//! The GPU kernel section of the bench: the dense and modal kernels and the fleet layout on
//! the scenario's runs, end to end and kernel only.

use super::sharing::inputs_label;
use super::*;

/// One row of the GPU kernel section.
struct GpuRow {
    kernel: &'static str,
    case: String,
    runs: usize,
    systems: usize,
    /// Best wall time over the trials, setup of the systems included (s).
    seconds: f64,
    /// Best over the trials of the device's time on the dispatches alone
    /// ([`crate::gpu::GpuContext::kernel_seconds`]: no setup, upload, readback or conversion).
    kernel_s: f64,
    /// The assembly and discretisation part of `seconds` (the modal transform is in the rest).
    setup_s: f64,
    system_steps: f64,
    /// Arithmetic the kernel executes per system-step, padding lanes included (flops).
    flops_per_step: f64,
    accuracy: f64,
}

/// Trials of each GPU kernel case (interleaved, the best kept).
pub const GPU_TRIALS: usize = 3;

/// Flops the dense kernel executes per system-step: the padded 4×4 blocks of Φ − I, Γ, C̃, D̃.
/// Whether the device's compiler keeps the kernels' Kahan compensation
/// ([`crate::gpu::numerics::kahan_sums`] over 60,000 values of 0.1–0.16), as one sentence.
fn kahan_line(ctx: &crate::gpu::GpuContext) -> String {
    let values = crate::gpu::numerics::check_values();
    let exact: f64 = values.iter().map(|&v| v as f64).sum();
    match crate::gpu::numerics::kahan_sums(ctx, &values) {
        Ok(k) => {
            let off = (k.kahan1.0 as f64 - k.kahan1.1 as f64) - exact;
            let kept = off.abs() <= 4.0 * f64::powi(2.0, -24) * exact;
            format!(
                "Kahan sums on the device ({} values, exact sum {exact:.2}): the kernels' sum − \
                 compensation off by {off:.1e}, the plain f32 sum by {:.3} ({}); the idiom with \
                 a literal zero {}.",
                values.len(),
                k.plain as f64 - exact,
                if kept {
                    "the compensation is kept"
                } else {
                    "THE COMPENSATION IS LOST: the window sums are plain f32 sums"
                },
                if k.literal_zero.1 == 0.0 {
                    "loses its compensation (the compiler reassociates)"
                } else {
                    "keeps it"
                }
            )
        }
        Err(e) => format!("Kahan sums on the device: not checked ({e})."),
    }
}

fn dense_kernel_flops(sys: &DiscreteSystem) -> f64 {
    let n4 = 4.0 * sys.n_states().div_ceil(4) as f64;
    let p4 = 4.0 * sys.n_outputs().div_ceil(4) as f64;
    let w = if sys.n_inputs() == 6 { 12.0 } else { 8.0 };
    2.0 * (n4 * n4 + n4 * w + p4 * n4 + p4 * w)
}

/// Flops of the window covariance per system-step: a difference and a square per pair of
/// outputs, over the pair slots the kernel runs (⌈pairs / L⌉ · L on the fleet kernel).
fn pair_flops(sys: &DiscreteSystem, lanes: Option<usize>) -> f64 {
    let p = sys.n_outputs();
    let pairs = p * p.saturating_sub(1) / 2;
    let slots = lanes.map_or(pairs, |l| pairs.div_ceil(l) * l);
    2.0 * slots as f64
}

/// Flops the fleet kernel executes per system-step with `lanes` lanes per run: per block slot
/// (⌈blocks / L⌉ · L, padding included) the 2×2 block, two Ĝ rows and its Ĉ columns for the
/// ⌈outputs / 2⌉ output pairs; D̃ w of the owned outputs (of the padded blocks); the
/// butterfly's adds.
fn fleet_kernel_flops(sys: &DiscreteSystem, lanes: usize) -> f64 {
    let blocks = sys.n_states().div_ceil(2);
    let slots = blocks.div_ceil(lanes) * lanes;
    let w = if sys.n_inputs() == 6 { 12.0 } else { 8.0 };
    let p4 = 4.0 * sys.n_outputs().div_ceil(4) as f64;
    let p2 = 2.0 * sys.n_outputs().div_ceil(2) as f64;
    let per_block = 2.0 * (4.0 + 2.0 * w + 2.0 * p2);
    slots as f64 * per_block + 2.0 * p4 * w + p2 * lanes.trailing_zeros() as f64 * lanes as f64
}

/// The GPU kernels on the scenario's runs with the per-wheel inputs (m = 6, the scenario's
/// cross-level ratio or 0.35; m = 4 on the 15-DOF model): the dense kernel and the modal
/// kernel on one system shared by all runs, and the fleet layout with a system per run and with
/// [`RUNS_PER_SYSTEM`] runs per system (vehicles with perturbed primary dampers, their assembly
/// and discretisation included in the time). Each row's accuracy is its worst relative RMS
/// difference from the batched CPU f64 engine over its first runs.
pub fn gpu_kernels(sc: &Scenario, runs: usize, gpu: &GpuOptions) -> anyhow::Result<String> {
    use crate::gpu::GpuContext;
    use std::fmt::Write as _;
    let modal_ctx = GpuContext::new(gpu.clone())?;
    let dense_ctx = GpuContext::new(GpuOptions {
        dense_only: true,
        ..gpu.clone()
    })?;
    let squares_ctx = GpuContext::new(GpuOptions {
        skip_covariance: true,
        ..gpu.clone()
    })?;
    let info = modal_ctx.adapter_info().clone();
    let peak = crate::gpu::ceiling::fma_ceiling_gflops(&modal_ctx).ok();
    let kahan = kahan_line(&modal_ctx);
    let lanes = modal_ctx.fleet_layout().map(|(l, _)| l as usize);
    let inputs = if sc.run.model == ModelKind::Dof20 {
        Inputs::PerWheel
    } else {
        Inputs::Centreline
    };
    let mut spec = sc.track_spec(sc.sigma_mm());
    spec.jitter = false;
    spec.cross_level_ratio = match inputs {
        Inputs::Centreline => 0.0,
        Inputs::PerWheel | Inputs::BothBogies if sc.track.cross_level_ratio > 0.0 => {
            sc.track.cross_level_ratio
        }
        Inputs::PerWheel | Inputs::BothBogies => 0.35,
    };
    let speed_mps = sc.run.speed_kmh / 3.6;
    let delays = sc.vehicle.wheelset_delays_m();
    let grid = crate::jobs::grid(sc, speed_mps, &delays, 0.0)?;
    let tracks: Vec<_> = (0..runs as u64)
        .into_par_iter()
        .map(|r| Arc::new(track::realization(&spec, sc.run.seed, r)))
        .collect();
    // `per` runs per system; `per` = 0: one system and one track for all runs (the node
    // kernel then evaluates one track input, so the difference from the shared-system row is
    // the cost of the track input).
    let build = |per: usize| {
        let count = if per == 0 { 1 } else { runs.div_ceil(per) };
        let systems = fleet_systems(sc, inputs, count);
        tracks
            .iter()
            .enumerate()
            .map(|(r, tr)| RunJob {
                system: systems[r.checked_div(per).unwrap_or(0)].clone(),
                track: if per == 0 {
                    tracks[0].clone()
                } else {
                    tr.clone()
                },
                speed_mps,
                delays_m: delays,
                grid,
                eccentricity: None,
            })
            .collect::<Vec<_>>()
    };
    let n_acc = runs.min(8);
    let cpu = BatchedBackend::new();
    // (kernel, case, context, runs per system)
    let cases: Vec<(&'static str, String, &GpuContext, usize)> = vec![
        (
            "dense",
            "one system shared by all runs".into(),
            &dense_ctx,
            runs,
        ),
        (
            "modal",
            "one system shared by all runs".into(),
            &modal_ctx,
            runs,
        ),
        (
            "modal",
            "one system shared by all runs, mean squares only (no covariance)".into(),
            &squares_ctx,
            runs,
        ),
        (
            "modal",
            "one system and one track for all runs".into(),
            &modal_ctx,
            0,
        ),
        (
            "fleet layout (modal)",
            format!("{RUNS_PER_SYSTEM} runs per system"),
            &modal_ctx,
            RUNS_PER_SYSTEM.min(runs),
        ),
        (
            "fleet layout (modal)",
            "a system per run".into(),
            &modal_ctx,
            1,
        ),
    ];
    // Warm-up: pipelines of both contexts.
    let warm = build(runs);
    let mut short = warm[0].clone();
    short.grid = short.grid.truncated(short.grid.eval_start + 2);
    for c in [&modal_ctx, &dense_ctx, &squares_ctx] {
        c.run(std::slice::from_ref(&short))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let mut best = vec![f64::INFINITY; cases.len()];
    let mut kernel_best = vec![f64::INFINITY; cases.len()];
    let mut acc = vec![0.0f64; cases.len()];
    let mut flops = vec![0.0f64; cases.len()];
    let mut setup = vec![0.0f64; cases.len()];
    for trial in 0..GPU_TRIALS {
        // Each trial starts at another case, so a burst of load elsewhere on the machine does
        // not always fall on the same one.
        for i in (0..cases.len()).map(|k| (k + trial) % cases.len()) {
            let (_, _, ctx, per) = &cases[i];
            let t0 = Instant::now();
            let jobs = build(*per);
            let t1 = Instant::now();
            let k0 = ctx.kernel_seconds();
            let out = ctx.run(&jobs).map_err(|e| anyhow::anyhow!("{e}"))?;
            let t = t0.elapsed().as_secs_f64();
            kernel_best[i] = kernel_best[i].min(ctx.kernel_seconds() - k0);
            if t < best[i] {
                best[i] = t;
                setup[i] = (t1 - t0).as_secs_f64();
            }
            if trial == 0 {
                let want = cpu.run(&jobs[..n_acc])?;
                acc[i] = worst_rel(&out[..n_acc], &want);
                let plan = crate::gpu::schedule::Schedule::with_layout(
                    &jobs[..1],
                    0,
                    &ctx.kernel_layout(),
                    u16::MAX as u32,
                )?;
                let sys = &jobs[0].system;
                // The kernel's own flops, and its lanes per run (None: one invocation a run).
                let (step, per_run) = match (plan.kernel_of_job[0], lanes) {
                    (crate::gpu::schedule::Kernel::Modal, Some(l)) => {
                        (fleet_kernel_flops(sys, l), Some(l))
                    }
                    _ => (dense_kernel_flops(sys), None),
                };
                let pairs = ctx.kernel_layout().covariance;
                flops[i] = step + if pairs { pair_flops(sys, per_run) } else { 0.0 };
            }
        }
    }
    let steps = crate::gpu::layout::job_steps(&warm[0]) as f64;
    let rows: Vec<GpuRow> = cases
        .iter()
        .enumerate()
        .map(|(i, (kernel, case, _, per))| GpuRow {
            kernel,
            case: case.clone(),
            runs,
            systems: if *per == 0 { 1 } else { runs.div_ceil(*per) },
            seconds: best[i],
            kernel_s: kernel_best[i],
            setup_s: setup[i],
            system_steps: runs as f64 * steps,
            flops_per_step: flops[i],
            accuracy: acc[i],
        })
        .collect();

    let mut s = String::new();
    let _ = writeln!(s, "## GPU kernels\n");
    let adapter = if info.is_software {
        format!("{info} — CPU speed, not GPU speed")
    } else {
        info.to_string()
    };
    let _ = writeln!(
        s,
        "Adapter: {adapter}. Runs: {runs} × {}-DOF with {}, {} m at {} km/h, dt = {:.6} s \
         ({steps} steps per run); fleet lanes per run: {}. Time from building the systems \
         (assembly, discretisation, in parallel) to the results read back (end to end), and \
         the device's time on the dispatches alone (kernel only: fences around them, the \
         upload done before), each the best of \
         {GPU_TRIALS} interleaved trials. Measured FP32 FMA peak: {}. {kahan}\n",
        sc.run.model.label(),
        inputs_label(inputs),
        sc.track.length_m,
        sc.run.speed_kmh,
        sc.run.dt_s,
        lanes.map_or(
            "— (no subgroup operations: the dense kernel runs everything)".into(),
            |l| l.to_string()
        ),
        peak.map_or("not measured".into(), |p| format!("{p:.1} GFLOP/s")),
    );
    let _ = writeln!(
        s,
        "| kernel | runs | systems | ms per run (end to end) | kernel-only ms per run | of which \
         assembly + discretisation | system-steps/s (end to end) | system-steps/s (kernel only) \
         | kernel flops per step | GFLOP/s (kernel only) | % of FMA peak | × shared-system \
         modal | worst rel. RMS diff vs CPU f64 |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    let modal_ms = 1e3 * rows[1].seconds / runs as f64;
    for r in &rows {
        let rate = r.system_steps / r.seconds;
        let kernel_rate = r.system_steps / r.kernel_s;
        let gf = kernel_rate * r.flops_per_step / 1e9;
        let pct = peak.map_or("—".into(), |p| format!("{:.1} %", 100.0 * gf / p));
        let ms = 1e3 * r.seconds / r.runs as f64;
        let _ = writeln!(
            s,
            "| {}, {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.3e} | {:.3e} | {:.0} | {:.2} | {} | \
             {:.2} | {:.1e} |",
            r.kernel,
            r.case,
            r.runs,
            r.systems,
            ms,
            1e3 * r.kernel_s / r.runs as f64,
            1e3 * r.setup_s / r.runs as f64,
            rate,
            kernel_rate,
            r.flops_per_step,
            gf,
            pct,
            ms / modal_ms,
            r.accuracy
        );
    }
    let _ = writeln!(s);
    let ms = |i: usize| rows[i].seconds;
    let _ = writeln!(
        s,
        "- modal / dense, shared system, per run: {:.2} (the modal kernel is {:.2}× faster).",
        ms(1) / ms(0),
        ms(0) / ms(1)
    );
    let _ = writeln!(
        s,
        "- fleet sweep (a system per run) / shared-system sweep, per run: {:.2} against the \
         modal kernel, {:.2} against the faster shared-system kernel (target ≤ 1.5); \
         {RUNS_PER_SYSTEM} runs per system: {:.2}.",
        ms(5) / ms(1),
        ms(5) / ms(0).min(ms(1)),
        ms(4) / ms(1)
    );
    let _ = writeln!(
        s,
        "- The window covariance (the pair sums of every two points, for the feature columns) \
         costs {:.0} % of the shared-system modal sweep's time (against the same sweep with mean \
         squares only).",
        100.0 * (ms(1) / ms(2) - 1.0)
    );
    let _ = writeln!(
        s,
        "- The track input (a track per run: the node kernel over both processes' lines, and \
         the interpolation under each wheelset) costs {:.0} % of the shared-system modal \
         sweep's time: the row with one track for all runs has the node kernel evaluate one \
         track input instead of {runs}, the interpolation unchanged.",
        100.0 * (1.0 - ms(3) / ms(1))
    );
    let _ = writeln!(
        s,
        "- Kernel flops count the step kernel's own arithmetic (the fleet kernel's padding lanes \
         included); the track input (node kernel, interpolation) is extra work, not counted."
    );
    Ok(s)
}

/// The bench's row of the GPU engine on `jobs` (any adapter `gpu` allows, labelled a software
/// one), its accuracy against the `reference` outputs of the first jobs; the inner error where
/// the engine does not open (the caller decides whether that is fatal), the outer one where it
/// fails while timed.
pub(super) fn engine_row(
    gpu: &GpuOptions,
    jobs: &[RunJob],
    reference: &[RunOutput],
    steps: f64,
    notes: &mut Vec<String>,
) -> anyhow::Result<Result<Row, crate::gpu::GpuError>> {
    let g = match crate::gpu::GpuBackend::new(gpu.clone()) {
        Ok(g) => g,
        Err(e) => return Ok(Err(e)),
    };
    let info = g.context().adapter_info().clone();
    let mut warm = jobs[0].clone();
    warm.grid = warm.grid.truncated(4 * warm.grid.eval_start.max(1));
    let _ = g.run(std::slice::from_ref(&warm));
    let (t, out) = time_backend(&g, jobs)?;
    let label = if info.is_software {
        format!(
            "railfault GPU f32 engine on a SOFTWARE adapter ({}) — CPU speed, not GPU speed",
            info.name
        )
    } else {
        format!("railfault GPU f32 engine on {}", info.name)
    };
    Ok(Ok(Row {
        kind: Kind::Gpu,
        engine: label,
        runs: jobs.len(),
        seconds: t,
        system_steps: jobs.len() as f64 * steps,
        ceiling: match crate::gpu::ceiling::fma_ceiling_gflops(g.context()) {
            Ok(c) => Some((c, "the adapter's measured FP32 FMA peak")),
            Err(e) => {
                notes.push(format!("GPU FP32 ceiling not measured: {e}"));
                None
            }
        },
        accuracy: Some(worst_rel(&out[..reference.len()], reference)),
        note: info.to_string(),
    }))
}
