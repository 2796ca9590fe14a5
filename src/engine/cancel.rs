//! Cooperative cancellation with a deadline: a signal handler (in the command layer) records the
//! signal, and every engine checks between chunks of steps ([`requested`], [`check`]), so a
//! sweep stops within a fraction of a second and every finished result is kept by its caller.
//!
//! Work that does not check (an analysis loop, planning a huge sweep) is stopped by the
//! watcher [`stop_after_grace`] starts: [`GRACE`] after the first signal it waits for the
//! [`critical`] sections in progress (a batch being appended, a set being swapped in), removes
//! every path registered with [`remove_on_stop`] (staging folders, lock files) and exits with
//! 128 + the signal. So every command stops within [`GRACE`] + [`CRITICAL_WAIT`] of the first
//! signal and leaves no half-written output. A long loop can stop sooner by calling [`check`].

use std::path::PathBuf;
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The signal that asked to stop (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// How long after the first signal the process may take to stop on its own.
pub const GRACE: Duration = Duration::from_millis(1500);
/// The longest the watcher then waits for critical sections to end.
pub const CRITICAL_WAIT: Duration = Duration::from_millis(2500);

/// Critical sections in progress.
static CRITICAL: AtomicUsize = AtomicUsize::new(0);

/// Paths to remove if the process is stopped by the watcher, by registration id.
static ON_STOP: Mutex<Vec<(u64, PathBuf)>> = Mutex::new(Vec::new());
static NEXT_ID: AtomicUsize = AtomicUsize::new(1);

/// Records that signal `sig` asked the process to stop; returns the signal recorded before
/// (0 if this is the first).
pub fn request(sig: i32) -> i32 {
    SIGNAL.swap(sig, Ordering::SeqCst)
}

/// The signal that asked to stop, if any.
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

/// `Err(Cancelled)` once a signal asked to stop: the one call a long loop makes to stop early.
pub fn check() -> Result<(), super::EngineError> {
    match requested() {
        None => Ok(()),
        Some(signal) => Err(super::EngineError::Cancelled { signal }),
    }
}

/// Clears the request (for tests that cancel one run and go on).
pub fn reset() {
    SIGNAL.store(0, Ordering::SeqCst);
}

/// A section the watcher does not cut (it waits up to [`CRITICAL_WAIT`] for it to end).
#[must_use]
pub struct Critical(());

/// Enters a critical section, left when the guard drops.
pub fn critical() -> Critical {
    CRITICAL.fetch_add(1, Ordering::SeqCst);
    Critical(())
}

impl Drop for Critical {
    fn drop(&mut self) {
        CRITICAL.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A path the watcher removes before it stops the process; unregistered when dropped.
#[must_use]
#[derive(Debug)]
pub struct RemoveOnStop(u64);

/// Registers `path` (a file or a folder) to be removed if the watcher stops the process.
pub fn remove_on_stop(path: PathBuf) -> RemoveOnStop {
    let id = NEXT_ID.fetch_add(1, Ordering::SeqCst) as u64;
    ON_STOP
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push((id, path));
    RemoveOnStop(id)
}

impl Drop for RemoveOnStop {
    fn drop(&mut self) {
        ON_STOP
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|(id, _)| *id != self.0);
    }
}

/// Waits up to `wait` for the critical sections to end, removes the registered paths (the
/// latest first: a staging folder before the lock that guards it) and exits with 128 + `sig`.
pub fn stop_now(sig: i32, wait: Duration) -> ! {
    let t0 = Instant::now();
    while CRITICAL.load(Ordering::SeqCst) > 0 && t0.elapsed() < wait {
        std::thread::sleep(Duration::from_millis(10));
    }
    let paths = std::mem::take(&mut *ON_STOP.lock().unwrap_or_else(|e| e.into_inner()));
    for (_, p) in paths.iter().rev() {
        match std::fs::symlink_metadata(p) {
            Ok(m) if m.is_dir() => {
                let _ = std::fs::remove_dir_all(p);
            }
            Ok(_) => {
                let _ = std::fs::remove_file(p);
            }
            Err(_) => {}
        }
    }
    std::process::exit(128 + sig)
}

/// Starts the watcher of the first signal `sig`: if the process has not stopped on its own
/// after [`GRACE`], it is stopped by [`stop_now`].
pub fn stop_after_grace(sig: i32) {
    std::thread::spawn(move || {
        std::thread::sleep(GRACE);
        eprintln!("stopping now (the work in progress does not check for signals)");
        stop_now(sig, CRITICAL_WAIT)
    });
}
