//! Stopping a bake between steps: a process-wide request that the pipeline checks after each
//! step (load, each product, each level of a reference chain, staging, before the commit). A
//! stopped bake returns [`Error::Interrupted`](crate::error::Error::Interrupted), removes what it
//! staged, and leaves the output directory as it was.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal that asked to stop (0: none; -1: a request from code).
static REQUESTED: AtomicI32 = AtomicI32::new(0);

/// Asks every bake in this process to stop at its next step.
pub fn request() {
    let _ = REQUESTED.compare_exchange(0, -1, Ordering::SeqCst, Ordering::SeqCst);
}

/// Withdraws a stop request, so that later bakes run.
pub fn clear() {
    REQUESTED.store(0, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst) != 0
}

/// The signal number that asked to stop, if a signal did.
pub fn signal() -> Option<i32> {
    Some(REQUESTED.load(Ordering::SeqCst)).filter(|&s| s > 0)
}

/// `Err(Interrupted)` once a stop was requested.
pub(crate) fn check() -> crate::error::Result<()> {
    if requested() {
        Err(crate::error::Error::Interrupted)
    } else {
        Ok(())
    }
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // Only async-signal-safe calls: an atomic swap, and on a second signal the default
    // action restored and raised again.
    if REQUESTED.swap(sig, Ordering::SeqCst) != 0 {
        // SAFETY: signal and raise are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }
}

/// Makes SIGINT, SIGTERM and SIGHUP request a stop (a second one ends the process at once).
pub fn install_handlers() {
    #[cfg(unix)]
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: `on_signal` is an `extern "C" fn(c_int)` doing only async-signal-safe work.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as usize;
            libc::sigemptyset(&mut action.sa_mask);
            action.sa_flags = libc::SA_RESTART;
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}
