//! Exit codes, the same for every command and documented in the README: 0 ok (identical), 1 a
//! difference or a failed run, 2 bad input (a file, flag or key that cannot be used, including
//! a damaged recording), 130 SIGINT, 143 SIGTERM (128 + the signal's number), classified by
//! [`runtime::exit`]; this module adds the errors of the libraries that are bad input.

use std::process::ExitCode;

use launch::LaunchError;
use recording::RecordingError;
use replay::ReplayError;
use report::ReportError;

/// Whether the error is a bad-input error of the libraries the commands run (a damaged
/// recording, a file that cannot be opened or created, a refused scenario, flag or output:
/// each type's `is_bad_input`); the processes' own are [`runtime::is_bad_input`].
fn is_bad_input_of_a_library(e: &anyhow::Error) -> bool {
    e.chain().any(|err| {
        err.downcast_ref::<RecordingError>()
            .is_some_and(RecordingError::is_bad_input)
            || err
                .downcast_ref::<ReportError>()
                .is_some_and(ReportError::is_bad_input)
            || err
                .downcast_ref::<LaunchError>()
                .is_some_and(LaunchError::is_bad_input)
            || err
                .downcast_ref::<ReplayError>()
                .is_some_and(ReplayError::is_bad_input)
    })
}

/// The exit code of a command that failed with `e` ([`runtime::exit::classify`]).
pub fn code(e: &anyhow::Error) -> ExitCode {
    runtime::exit::of_error(e, is_bad_input_of_a_library, runtime::exit::FAILURE)
}

/// The exit code of a comparison that could not be made (`rig replay`, `rig compare`): 2,
/// like `cmp` and `diff`, so that trouble never looks like "differs"
/// ([`runtime::exit::classify`]).
pub fn cannot_compare(e: &anyhow::Error) -> ExitCode {
    runtime::exit::of_error(e, is_bad_input_of_a_library, runtime::exit::BAD_INPUT)
}
