//! Exit codes, the same for every command and documented in the README: 0 ok (identical), 1 a
//! difference or a failed run, 2 bad input (a file, flag or key that cannot be used, including
//! a damaged recording), 130 SIGINT, 143 SIGTERM (128 + the signal's number).

use std::process::ExitCode;

use recording::recover::RecoverError;
use recording::{CompareError, ReadError, StreamError};

pub use runtime::BadInput;

/// Whether the error is in what the user gave rather than in the run.
fn is_bad_input(e: &anyhow::Error) -> bool {
    runtime::is_bad_input(e)
        || e.chain().any(|err| {
            err.is::<ReadError>()
                || err.is::<StreamError>()
                || err.is::<CompareError>()
                || matches!(
                    err.downcast_ref::<RecoverError>(),
                    Some(
                        RecoverError::Open { .. }
                            | RecoverError::Create { .. }
                            | RecoverError::Nothing { .. }
                    )
                )
        })
}

/// The exit code of a command that failed with `e`: 128 + the signal's number if a stop
/// signal ended it, 2 for bad input, 1 otherwise.
pub fn code(e: &anyhow::Error) -> ExitCode {
    if let Some(signal) = runtime::signals::received() {
        return runtime::signals::exit_code(signal);
    }
    if is_bad_input(e) {
        ExitCode::from(2)
    } else {
        ExitCode::FAILURE
    }
}

/// The exit code of a comparison that could not be made (`rig replay`, `rig compare`): 2,
/// like `cmp` and `diff`, so that trouble never looks like "differs"; 128 + the signal's
/// number if a stop signal ended it.
pub fn cannot_compare() -> ExitCode {
    runtime::signals::received().map_or(ExitCode::from(2), runtime::signals::exit_code)
}
