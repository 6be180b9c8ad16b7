//! Interruption by a signal: SIGTERM (what Slurm sends at a job's time limit, and `kill`'s default) and SIGINT
//! (Ctrl-C) set a flag that long computations poll: the integrator stops at its next step
//! ([`crate::integrate::IntegrationError::Interrupted`]), and a run keeps what it computed so far, as for any
//! other failure. A second signal of the same kind ends the process at once (exit code 130 for SIGINT, 143 for
//! SIGTERM, as a shell reports a process killed by them), for a computation that does not poll the flag.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

static REQUESTED: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Installs the handlers (SIGTERM, SIGINT); call once, at the start of the program. Idempotent.
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    static INSTALLED: AtomicBool = AtomicBool::new(false);
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return Ok(());
    }
    for sig in [SIGINT, SIGTERM] {
        let seen = Arc::new(AtomicBool::new(false));
        // the second signal ends the process (registered first, so it sees the flag before the first sets it)
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&seen))?;
        signal_hook::flag::register(sig, seen)?;
        // SAFETY: the action only stores into two atomics, which is async-signal-safe
        unsafe {
            signal_hook::low_level::register(sig, move || {
                SIGNAL.store(sig, Ordering::SeqCst);
                REQUESTED.store(true, Ordering::SeqCst);
            })?;
        }
    }
    Ok(())
}

/// Whether an interruption was asked for: a signal arrived, or the computation running on this thread was
/// cancelled ([`run_cancellable`]).
#[inline]
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed) || cancelled()
}

/// Whether the computation running on this thread was cancelled ([`run_cancellable`]).
#[inline]
pub fn cancelled() -> bool {
    CANCEL.with(|c| {
        c.borrow()
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    })
}

thread_local! {
    /// the cancellation flag of the computation running on this thread, if it has one
    static CANCEL: std::cell::RefCell<Option<Arc<AtomicBool>>> = const { std::cell::RefCell::new(None) };
}

/// Runs `f` on this thread so that setting `flag` stops it as a signal would (the integrator returns
/// [`crate::integrate::IntegrationError::Interrupted`] at its next step), for one computation among several
/// running in parallel whose result is no longer needed (a speed above the first hunting one of a search).
///
/// The flag belongs to the thread: `f` must not hand its work to other threads (the integrator does not). The
/// flag before is restored afterwards, also when `f` panics.
pub fn run_cancellable<R>(flag: &Arc<AtomicBool>, f: impl FnOnce() -> R) -> R {
    /// puts the thread's flag back when dropped
    struct Restore(Option<Arc<AtomicBool>>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let before = self.0.take();
            CANCEL.with(|c| *c.borrow_mut() = before);
        }
    }
    let _restore = Restore(CANCEL.with(|c| c.replace(Some(Arc::clone(flag)))));
    f()
}

/// The name of the signal that asked for the interruption, if a signal did.
pub fn signal_name() -> Option<&'static str> {
    match SIGNAL.load(Ordering::SeqCst) {
        signal_hook::consts::SIGINT => Some("SIGINT"),
        signal_hook::consts::SIGTERM => Some("SIGTERM"),
        _ => None,
    }
}
