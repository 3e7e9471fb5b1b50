//! A stop request from outside (SIGINT, SIGTERM): set by the command line's signal handler, read
//! by the long loops (every landing of a transient), which stop as if the run had failed there
//! and keep what they computed. The library never installs a handler itself.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static DEFERRED: AtomicBool = AtomicBool::new(false);

/// Says that this process's work reads [`requested`] at every landing, so that a signal can
/// wait for the next one; work that does not (checking a file, a dense analysis) quits at once.
pub fn defer() {
    DEFERRED.store(true, Ordering::SeqCst);
}

pub fn deferred() -> bool {
    DEFERRED.load(Ordering::SeqCst)
}

/// Asks every running analysis to stop at its next landing.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Withdraws the request once the work it stopped has returned: a process that goes on after an
/// interruption (the Python package, after a KeyboardInterrupt) runs its next analyses in full.
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}
