//! Stop requests: Ctrl-C (SIGINT), SIGTERM and SIGHUP each end a run cleanly, and the process
//! then exits with 128 + the signal's number (130, 143, 129), as a shell reports a process the
//! signal killed.
//!
//! The three signals are blocked and read from a `signalfd` by one thread, which raises the
//! process's stop flag and remembers the first signal. No signal handler runs, so none of this
//! needs unsafe code. The mask is inherited by the threads started later, so [`install`] must
//! run before the process starts any thread; child processes start with no signal blocked (the
//! standard library resets the mask before `exec`).
//!
//! With the signals blocked, a thread that waits on something outside the process and never
//! looks at the stop flag would ignore Ctrl-C and SIGTERM for as long as it waits. So every wait
//! of the rig's processes on their peers polls the flag, and inputs are only ever regular files
//! (`scenario::files::open_input`), never a FIFO whose `open` would wait for a writer.

use std::process::{ExitCode, ExitStatus};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};

use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::SignalFd;

/// The signals that ask a process to stop.
pub const STOP_SIGNALS: [Signal; 3] = [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP];

static FIRST: AtomicI32 = AtomicI32::new(0);

/// Starts listening for stop signals (once per process; later calls do nothing). Call it
/// before the process starts any thread.
pub fn install() {
    let _ = stop_flag();
}

/// The process's stop flag, raised by the first stop signal. One flag per process: every call
/// returns the same one, so a tool that runs several rigs in turn sees every signal.
pub fn stop_flag() -> Arc<AtomicBool> {
    static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    STOP.get_or_init(|| {
        let stop = Arc::new(AtomicBool::new(false));
        let mut mask = SigSet::empty();
        for s in STOP_SIGNALS {
            mask.add(s);
        }
        let listening = mask.thread_block().ok().and_then(|()| {
            let fd = SignalFd::new(&mask).ok()?;
            let raised = stop.clone();
            std::thread::Builder::new()
                .name("stop-signals".into())
                .spawn(move || {
                    while let Ok(info) = fd.read_signal() {
                        let Some(info) = info else { continue };
                        let _ = FIRST.compare_exchange(
                            0,
                            info.ssi_signo as i32,
                            Ordering::SeqCst,
                            Ordering::SeqCst,
                        );
                        raised.store(true, Ordering::SeqCst);
                    }
                })
                .ok()
        });
        if listening.is_none() {
            // Without the listener a signal keeps its default action: it ends the process.
            let _ = mask.thread_unblock();
        }
        stop
    })
    .clone()
}

/// The first stop signal the process received, if any.
pub fn received() -> Option<Signal> {
    Signal::try_from(FIRST.load(Ordering::SeqCst)).ok()
}

/// The exit code of a process that stopped because of `signal`: 128 + its number
/// ([`crate::exit::of_signal`]).
pub fn exit_code(signal: Signal) -> ExitCode {
    ExitCode::from(crate::exit::of_signal(signal))
}

/// Whether a child's `status` says it stopped because of a stop signal: by the exit code
/// [`exit_code`] gives, or killed by the signal itself.
pub fn is_stop_status(status: ExitStatus) -> bool {
    use std::os::unix::process::ExitStatusExt;
    let by_code = status.code().is_some_and(|c| {
        STOP_SIGNALS
            .iter()
            .any(|s| c == i32::from(crate::exit::of_signal(*s)))
    });
    let by_signal = status
        .signal()
        .is_some_and(|n| STOP_SIGNALS.iter().any(|s| n == *s as i32));
    by_code || by_signal
}
