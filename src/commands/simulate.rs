//! `railfault simulate`: one run's track input and accelerations, streamed to CSV (optionally
//! drawn to SVG): the scenario's `[run]`, or with `--realization` one run of its sweep (the same
//! track, vehicle, payload and system as a sweep of the scenario integrates), each sample marked
//! with the RMS window it counts in.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::Context;

use crate::engine::reference::{self, History};
use crate::engine::RunJob;
use crate::files::{self, is_within};
use crate::jobs;
use crate::scenario::Scenario;

/// Samples kept per point for the SVG (min and max of each bucket of the whole run).
const SVG_BUCKETS: usize = 2000;

/// Which run `simulate` integrates: the `[run]` section, or configuration `config` ×
/// realization `realization` of the sweep's plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    Run,
    Sweep { config: usize, realization: u64 },
}

/// Integrates the chosen run and writes every sample to `out` (and a chart to `svg`); `inputs`
/// are files the command read (the scenario), which no output may replace.
pub fn run(
    sc: &Scenario,
    which: Which,
    out: &Path,
    svg: Option<&Path>,
    inputs: &[&Path],
) -> anyhow::Result<()> {
    for (flag, p) in std::iter::once(("--out", out)).chain(svg.map(|s| ("--svg", s))) {
        for input in inputs {
            if is_within(p, input) {
                anyhow::bail!(
                    "{flag} {}: is the input {}; choose another file",
                    p.display(),
                    input.display()
                );
            }
        }
    }
    if let Some(s) = svg {
        if is_within(s, out) {
            anyhow::bail!(
                "--svg {} names the same file as --out; give the chart its own file",
                s.display()
            );
        }
    }
    let (job, names, windows) = match which {
        Which::Run => {
            let ss = jobs::run_state_space(sc)?;
            let mut s = sc.clone();
            s.run.window_s = 0.0;
            (
                jobs::single_job(&s, &ss)?,
                sc.run.model.point_names(),
                false,
            )
        }
        Which::Sweep {
            config,
            realization,
        } => (
            sweep_job(sc, config, realization)?,
            sc.sweep.model.point_names(),
            true,
        ),
    };
    let grid = job.grid;
    let eval_end = grid.eval_start + grid.n_windows * grid.window_steps;
    // The window a sample counts in (−1: before the evaluation, or after the last whole window).
    let window_of = |step: usize| -> i64 {
        if step >= grid.eval_start && step < eval_end {
            ((step - grid.eval_start) / grid.window_steps) as i64
        } else {
            -1
        }
    };
    let dt_s = job.system.dt_s;

    if out.is_dir() {
        anyhow::bail!(
            "--out {}: is a folder; simulate writes one CSV file: name a file",
            out.display()
        );
    }
    let tmp = files::temporary_sibling(out);
    let _on_stop = crate::engine::cancel::remove_on_stop(tmp.clone());
    let written = (|| -> anyhow::Result<(crate::engine::RunOutput, History)> {
        let file = fs::File::create(&tmp).with_context(|| format!("--out {}", out.display()))?;
        let mut w = BufWriter::new(file);
        let mut head = String::from(if windows {
            "t_s,window,eta1_m,eta2_m,eta3_m,eta4_m"
        } else {
            "t_s,eta1_m,eta2_m,eta3_m,eta4_m"
        });
        if job.system.n_inputs() > 4 {
            // The cross-level h under wheelsets 1 and 2: rail k carries eta_j ∓ h_j.
            head += ",h1_m,h2_m";
        }
        for n in names {
            head += &format!(",{n}_m_s2");
        }
        writeln!(w, "{head}")?;
        let per_bucket = job.grid.n_steps.div_ceil(SVG_BUCKETS).max(1);
        let mut chart = Decimator::new(per_bucket, names.len());
        let mut err: Option<std::io::Error> = None;
        let res = reference::simulate_observed(&job, 0, &mut |t, e, y| {
            if err.is_some() {
                return;
            }
            let mut line = format!("{t}");
            if windows {
                let step = (t / dt_s).round() as usize;
                line += &format!(",{}", window_of(step));
            }
            for v in e {
                line += &format!(",{v}");
            }
            for v in y {
                line += &format!(",{v}");
            }
            line.push('\n');
            if let Err(e) = w.write_all(line.as_bytes()) {
                err = Some(e);
            }
            chart.push(t, y);
        })?;
        if let Some(e) = err {
            return Err(e).with_context(|| format!("writing {}", tmp.display()));
        }
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        Ok((res, chart.finish()))
    })();
    let (res, hist) = match written {
        Ok(v) => v,
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            return Err(e.context(format!("--out {}: nothing was written", out.display())));
        }
    };
    if let Some(p) = svg {
        let chart = crate::report::figures::time_history(sc, &hist.t_s, &hist.y, names);
        if let Err(e) = files::write_atomic(p, chart.as_bytes()) {
            let _ = fs::remove_file(&tmp);
            return Err(e.into());
        }
    }
    if let Err(e) = fs::rename(&tmp, out) {
        let _ = fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("--out {}: nothing was written", out.display()));
    }
    let rms = res.rms()[0].clone();
    let summary: Vec<String> = names
        .iter()
        .zip(&rms)
        .map(|(n, v)| format!("{n} {v:.4}"))
        .collect();
    let what = if windows {
        "true (no sensor gain or noise: see vehicles.csv) RMS of window 0"
    } else {
        "RMS after the ramp"
    };
    eprintln!(
        "wrote {} ({} samples); {what} [m/s²]: {}",
        out.display(),
        job.grid.n_steps,
        summary.join(", ")
    );
    Ok(())
}

/// The run of the sweep's plan at (`config`, `realization`), built as the sweep builds it
/// ([`jobs::SweepJobs`]): refused, naming the range, outside the plan.
fn sweep_job(sc: &Scenario, config: usize, realization: u64) -> anyhow::Result<RunJob> {
    jobs::check_sweep(sc)?;
    let mut plan = jobs::SweepJobs::new(sc);
    let configs = plan.configs().len();
    if config >= configs {
        anyhow::bail!(
            "--config {config}: the sweep has configurations 0 ..= {} (0 is the healthy one)",
            configs - 1
        );
    }
    let nr = sc.sweep.realizations as u64;
    if realization >= nr {
        anyhow::bail!(
            "--realization {realization}: the sweep has realizations 0 ..= {} (sweep.realizations \
             = {nr})",
            nr - 1
        );
    }
    Ok(plan.run(jobs::run_index(config, realization, configs))?.job)
}

/// Keeps, per bucket of samples and point, the samples where the minimum and the maximum
/// occur, so a chart of a run of any length shows its envelope in bounded memory.
struct Decimator {
    per_bucket: usize,
    in_bucket: usize,
    lo: Vec<(f64, f64)>,
    hi: Vec<(f64, f64)>,
    hist: History,
}

impl Decimator {
    fn new(per_bucket: usize, points: usize) -> Self {
        Self {
            per_bucket,
            in_bucket: 0,
            lo: vec![(0.0, f64::INFINITY); points],
            hi: vec![(0.0, f64::NEG_INFINITY); points],
            hist: History::default(),
        }
    }

    fn push(&mut self, t: f64, y: &[f64]) {
        for (p, &v) in y.iter().enumerate() {
            if v < self.lo[p].1 {
                self.lo[p] = (t, v);
            }
            if v > self.hi[p].1 {
                self.hi[p] = (t, v);
            }
        }
        self.in_bucket += 1;
        if self.in_bucket == self.per_bucket {
            self.flush();
        }
    }

    /// Emits the bucket as two samples (earlier extreme first); each point keeps its own
    /// extremes, placed at the bucket's two sample times.
    fn flush(&mut self) {
        if self.in_bucket == 0 {
            return;
        }
        let n = self.lo.len();
        let (t0, t1) = (
            self.lo[0].0.min(self.hi[0].0),
            self.lo[0].0.max(self.hi[0].0),
        );
        let mut first = vec![0.0; n];
        let mut second = vec![0.0; n];
        for p in 0..n {
            let (a, b) = if self.lo[p].0 <= self.hi[p].0 {
                (self.lo[p].1, self.hi[p].1)
            } else {
                (self.hi[p].1, self.lo[p].1)
            };
            first[p] = a;
            second[p] = b;
        }
        self.hist.t_s.extend([t0, t1]);
        self.hist.y.extend([first, second]);
        self.hist.eta.extend([[0.0; 4]; 2]);
        self.in_bucket = 0;
        self.lo.iter_mut().for_each(|v| *v = (0.0, f64::INFINITY));
        self.hi
            .iter_mut()
            .for_each(|v| *v = (0.0, f64::NEG_INFINITY));
    }

    fn finish(mut self) -> History {
        self.flush();
        self.hist
    }
}
