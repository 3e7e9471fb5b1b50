//! A stop request from outside: for the whole process (SIGINT, SIGTERM: set by the command
//! line's signal handler), or for the work of one thread ([`with_cancel`]: a run of `bondsim
//! serve` that its page cancels). The long loops read [`requested`] (every landing of a
//! transient) and stop as if the run had failed there, keeping what they computed. The library
//! never installs a handler itself.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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

/// Whether the process, or the work of this thread ([`with_cancel`]), was asked to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
        || CANCEL.with(|c| {
            c.borrow()
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
        })
}

/// Withdraws the request once the work it stopped has returned: a process that goes on after an
/// interruption (the Python package, after a KeyboardInterrupt) runs its next analyses in full.
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

thread_local! {
    static CANCEL: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Runs `work` on this thread with `flag` as a stop request of its own: setting it (from any
/// thread) stops that work at its next landing, as a signal stops the process's. Work that
/// this thread hands to others (a sweep's points on rayon's threads) does not see it.
pub fn with_cancel<T>(flag: Arc<AtomicBool>, work: impl FnOnce() -> T) -> T {
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let previous = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = previous);
        }
    }
    let _restore = Restore(CANCEL.with(|c| c.borrow_mut().replace(flag)));
    work()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_threads_own_request_stops_only_its_work() {
        let flag = Arc::new(AtomicBool::new(false));
        let other = std::thread::spawn({
            let flag = Arc::clone(&flag);
            move || {
                with_cancel(flag, || {
                    while !requested() {
                        std::thread::yield_now();
                    }
                })
            }
        });
        assert!(!requested());
        flag.store(true, Ordering::SeqCst);
        other.join().unwrap();
        // Set, but for the other thread's work only; and gone once that work ended.
        assert!(!requested());
        with_cancel(Arc::clone(&flag), || assert!(requested()));
        assert!(!requested());
    }
}
