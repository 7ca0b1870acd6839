//! Ctrl-C (SIGINT) and SIGTERM: a stop request, raised once per process.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// The process's stop flag, raised by Ctrl-C (SIGINT) or SIGTERM. One flag per process: every
/// call returns the same one, so a tool that runs several rigs in turn sees every signal.
pub fn stop_flag() -> Arc<AtomicBool> {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        // If another library owns the signal already, the flag only loses the hook.
        let _ = ctrlc::set_handler(move || s.store(true, Ordering::SeqCst));
        stop
    })
    .clone()
}
