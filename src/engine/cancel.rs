//! Cooperative cancellation: a signal handler (in the command layer) records the signal, and
//! every engine checks between chunks of steps, so a run stops within a fraction of a second
//! and every finished result is kept by its caller.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that asked to stop (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);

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

/// Clears the request (for tests that cancel one run and go on).
pub fn reset() {
    SIGNAL.store(0, Ordering::SeqCst);
}
