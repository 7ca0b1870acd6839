//! Ctrl-C (SIGINT), SIGTERM and SIGHUP: a stop request, raised once per process, and which
//! signal it was (for the exit code 128 + signal).
//!
//! The signals are blocked in every thread and taken by one thread that waits for them
//! (`sigwait`), so no signal handler (and no `unsafe`) is needed. Child processes start with
//! an empty signal mask (the standard library resets it when it spawns).

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};

use nix::sys::signal::{SigSet, Signal};

static RECEIVED: AtomicI32 = AtomicI32::new(0);

/// The process's stop flag, raised by Ctrl-C (SIGINT), SIGTERM or SIGHUP. One flag per
/// process: every call returns the same one, so a tool that runs several rigs in turn sees
/// every signal. Call it before any other thread is started.
pub fn stop_flag() -> Arc<AtomicBool> {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let stop = Arc::new(AtomicBool::new(false));
        let mut set = SigSet::empty();
        for s in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP] {
            set.add(s);
        }
        // If the mask cannot be set the process keeps the default actions: a signal ends it.
        if set.thread_block().is_ok() {
            let s = stop.clone();
            let _ = std::thread::Builder::new()
                .name("signals".into())
                .spawn(move || {
                    while let Ok(signal) = set.wait() {
                        let _ = RECEIVED.compare_exchange(
                            0,
                            signal as i32,
                            Ordering::SeqCst,
                            Ordering::SeqCst,
                        );
                        s.store(true, Ordering::SeqCst);
                    }
                });
        }
        stop
    })
    .clone()
}

/// The first stop signal this process received, if any.
pub fn received() -> Option<Signal> {
    Signal::try_from(RECEIVED.load(Ordering::SeqCst)).ok()
}

/// The exit code of a process that ended because of `signal`: 128 + its number (130 for
/// SIGINT, 143 for SIGTERM), as shells report it.
pub fn exit_code(signal: Signal) -> u8 {
    128u8.saturating_add(signal as i32 as u8)
}
