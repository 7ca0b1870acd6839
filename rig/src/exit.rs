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

#[cfg(test)]
mod tests {
    use super::*;

    fn damaged() -> RecordingError {
        RecordingError::NotMcap {
            path: "damaged.mcap".into(),
        }
    }

    fn full() -> RecordingError {
        RecordingError::Full {
            path: "out.mcap".into(),
            tick: 3,
            what: "no space left on the device",
        }
    }

    /// The libraries wrap the errors of the crates they call transparently, which hides them
    /// from an error's chain: each wrapper's `is_bad_input` must still find them.
    #[test]
    fn bad_input_is_found_however_a_library_wraps_it() {
        let report = || ReportError::from(damaged());
        for e in [
            anyhow::Error::new(damaged()),
            anyhow::Error::new(report()),
            anyhow::Error::new(ReplayError::from(damaged())),
            anyhow::Error::new(LaunchError::from(report())),
            anyhow::Error::new(ReplayError::from(LaunchError::from(report()))).context("replaying"),
            anyhow::Error::new(LaunchError::from(bus::Namespace::new("-x").unwrap_err())),
            anyhow::Error::new(ReplayError::from(runtime::RuntimeError::BadInput(
                "x".into(),
            ))),
        ] {
            assert!(is_bad_input_of_a_library(&e), "{e:#}");
        }
        for e in [
            anyhow::Error::new(full()),
            anyhow::Error::new(ReplayError::from(full())),
            anyhow::Error::new(LaunchError::Failed("rig-plant failed".into())),
        ] {
            assert!(!is_bad_input_of_a_library(&e), "{e:#}");
        }
    }
}
