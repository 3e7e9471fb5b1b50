//! A stop request from outside (SIGINT, SIGTERM): set by the command line's signal handler, read
//! by the long loops (every landing of a transient), which stop as if the run had failed there
//! and keep what they computed. The library never installs a handler itself.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Asks every running analysis to stop at its next landing.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}
