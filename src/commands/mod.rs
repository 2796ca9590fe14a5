//! The commands: one module per subcommand, each taking the validated values the `cli` layer
//! hands it and calling the services. This is the only layer that prints: results on stdout,
//! progress and messages on stderr.

pub mod bench;
pub mod detect;
pub mod explore;
pub mod export;
pub mod merge;
pub mod modes;
pub mod reproduce;
pub mod rms;
pub mod roc;
pub mod simulate;
pub mod study;
pub mod sweep;

use std::io::{IsTerminal, Write};

use anyhow::Context;

use crate::backend::{self, BackendChoice};
use crate::engine::{self, EngineError};
use crate::remedy::{Refusal, Remedy};
use crate::sweep::SweepError;

/// Output format of `rms` and `modes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Table,
    Csv,
    Json,
}

/// How a command that sweeps starts and reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunMode {
    /// Complete an interrupted sweep in the folder instead of starting afresh.
    pub resume: bool,
    /// No progress bar or messages.
    pub quiet: bool,
}

/// Exit code for an error: 128 + the signal for a command stopped by SIGINT (130), SIGTERM
/// (143) or SIGHUP (129); 1 for a device failure mid-run or a machine's resource running out
/// (a full disk, the file-size limit, a quota, an I/O error of the disk); 2 for everything the
/// user can fix (bad input, conflicting folders, a missing device).
pub fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        match cause.downcast_ref::<SweepError>() {
            Some(SweepError::Interrupted { signal, .. })
            | Some(SweepError::Engine(EngineError::Cancelled { signal }))
            | Some(SweepError::File(crate::files::FileError::Cancelled { signal, .. })) => {
                return 128 + *signal as u8
            }
            _ => {}
        }
        if let Some(EngineError::Cancelled { signal }) = cause.downcast_ref::<EngineError>() {
            return 128 + *signal as u8;
        }
        if let Some(crate::files::FileError::Cancelled { signal, .. }) =
            cause.downcast_ref::<crate::files::FileError>()
        {
            return 128 + *signal as u8;
        }
    }
    if e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(crate::files::is_resource_error)
    }) {
        return 1;
    }
    match backend::is_user_error(e) {
        Some(false) => 1,
        _ => 2,
    }
}

/// The first remedy in `e`'s chain ([`Remedy`]) as the command line applies it: the flag.
pub fn hint(e: &anyhow::Error) -> Option<String> {
    let gpu = |c: &(dyn std::error::Error + 'static)| {
        backend::gpu_error_of(c).and_then(crate::gpu::GpuError::remedy)
    };
    let remedy = e.chain().find_map(|c| {
        if let Some(r) = c.downcast_ref::<Refusal>() {
            return Some(r.remedy);
        }
        match c.downcast_ref::<SweepError>() {
            // Transparent: the engine's error is not a cause of its own in the chain.
            Some(SweepError::Engine(engine)) => gpu(engine),
            Some(s) => s.remedy(),
            None => gpu(c),
        }
    })?;
    Some(match remedy {
        Remedy::Resume => "rerun the same command with --resume".into(),
        Remedy::ResumeShard => {
            "finish the shard with `railfault sweep … --shard K/N --resume` into its folder".into()
        }
        Remedy::ResumeOrElsewhere => {
            "rerun with --resume to complete it, or choose another --out folder".into()
        }
        Remedy::Elsewhere => "choose another --out folder".into(),
        Remedy::CpuEngine => {
            "use --backend cpu (or auto, which takes the CPU engine for it)".into()
        }
        Remedy::FinishOrPartial { sharded: false } => {
            "finish it with `railfault sweep --resume`, or pass --allow-partial".into()
        }
        Remedy::FinishOrPartial { sharded: true } => {
            "merge its shards with `railfault merge`, or pass --allow-partial".into()
        }
        Remedy::Model(n) => format!("use --model {n} (run.model = {n} in a scenario file)"),
    })
}

/// SIGINT, SIGTERM and SIGHUP: the first asks every engine to stop at its next chunk (a sweep
/// keeps every finished row and exits 128 + the signal) and starts the watcher that stops the
/// process within seconds if the work in progress does not check (`engine::cancel`); a second
/// stops it at once (after the write in progress). SIGXFSZ (the file-size limit) is ignored:
/// the write then fails with EFBIG, which the writers treat like a full disk.
pub fn install_signal_handlers() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGXFSZ};
    let _ = signal_hook::flag::register(
        SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    );
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
        return;
    };
    std::thread::spawn(move || {
        for sig in signals.forever() {
            if engine::cancel::request(sig) != 0 {
                engine::cancel::stop_now(sig, std::time::Duration::from_secs(1));
            }
            let name = match sig {
                SIGINT => "interrupt",
                SIGTERM => "SIGTERM",
                _ => "SIGHUP",
            };
            eprintln!("\n{name}: stopping at the next chunk (a second signal exits at once)");
            engine::cancel::stop_after_grace(sig);
        }
    });
}

/// Writes `s` to stdout; a closed pipe (`| head`) is not an error.
pub(crate) fn print_stdout(s: &str) -> anyhow::Result<()> {
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|_| o.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("writing to stdout"),
    }
}

/// Prints the backend selection's notes (unless `quiet`) and returns the backend for runs of
/// `model` ([`backend::select_for`]).
pub(crate) fn backend(
    choice: BackendChoice,
    quiet: bool,
    model: crate::model::ModelKind,
    inputs: crate::model::Inputs,
) -> anyhow::Result<Box<dyn engine::Backend>> {
    let s = backend::select_for(choice, model, inputs)?;
    if !quiet {
        for n in &s.notes {
            eprintln!("{n}");
        }
    }
    Ok(s.backend)
}

/// A progress bar on a terminal (nothing when `quiet` or stderr is not a terminal).
pub(crate) fn progress_fn(quiet: bool) -> Box<dyn Fn(u64, u64) + Sync> {
    if quiet || !std::io::stderr().is_terminal() {
        return Box::new(|_, _| {});
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {per_sec}  ETA {eta}  {elapsed}",
        )
        .expect("template"),
    );
    Box::new(move |done, total| {
        bar.set_length(total);
        bar.set_position(done);
        if done == total {
            bar.finish();
        }
    })
}

/// This process's peak resident set size in MiB (Linux: VmHWM), if known.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
