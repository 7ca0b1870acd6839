//! Exit codes, classified here once for every rig binary (`rig-plant`, `rig-controller`,
//! `rig-recorder` and every `rig` command): 0 ok, 1 a failed run (or a difference), 2 bad
//! input (a file, flag or key that cannot be used), 128 + the signal's number when a stop
//! signal ended the command (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
//!
//! The precedence is decided in [`classify`] and nowhere else: bad input first, then a stop
//! signal, then the command's own code. Bad input is refused whatever else happened, and
//! would be refused again on every retry, so a signal that arrives meanwhile does not hide
//! it; a signal says why a command that could run ended early, however it then ended.

use std::process::ExitCode;

use bus::BusError;
use nix::sys::signal::Signal;
use scenario::ScenarioError;

use crate::RuntimeError;

/// The exit code of bad input.
pub const BAD_INPUT: u8 = 2;
/// The exit code of a failed run or a difference.
pub const FAILURE: u8 = 1;

/// The exit code of a command that ended with `otherwise` (its own code: 0, 1, or 2 for a
/// comparison that could not be made), `bad_input` when it refused what it was given, after
/// the stop signal `signal` if one arrived.
pub fn classify(signal: Option<Signal>, bad_input: bool, otherwise: u8) -> u8 {
    match signal {
        _ if bad_input => BAD_INPUT,
        Some(s) => of_signal(s),
        None => otherwise,
    }
}

/// The exit code of a command a stop signal ended: 128 + the signal's number, as a shell
/// reports a process the signal killed.
pub fn of_signal(signal: Signal) -> u8 {
    128 + signal as u8
}

/// Whether `e` is bad input of the rig's processes: a scenario, namespace, flag or file the
/// user gave that cannot be used.
pub fn is_bad_input(e: &anyhow::Error) -> bool {
    e.chain().any(|err| {
        err.downcast_ref::<RuntimeError>()
            .is_some_and(RuntimeError::is_bad_input)
            || err.is::<ScenarioError>()
            || err
                .downcast_ref::<BusError>()
                .is_some_and(BusError::is_bad_input)
    })
}

/// The exit code of a command that failed with `e`, where `also_bad_input` names the errors
/// of the command's own libraries that are bad input too (a damaged recording for `rig`);
/// `otherwise` is its code for any other error.
pub fn of_error(
    e: &anyhow::Error,
    also_bad_input: impl Fn(&anyhow::Error) -> bool,
    otherwise: u8,
) -> ExitCode {
    let bad = is_bad_input(e) || also_bad_input(e);
    ExitCode::from(classify(crate::signals::received(), bad, otherwise))
}

/// Ends a process: prints the error and its causes on one line and picks the exit code
/// ([`classify`]): a clean end after a stop signal is 128 + its number too.
pub fn exit(name: &str, result: anyhow::Result<()>) -> ExitCode {
    exit_with(name, result, |_| false)
}

/// As [`exit`], where `also_bad_input` names the errors of the process's own libraries that
/// are bad input too ([`of_error`]).
pub fn exit_with(
    name: &str,
    result: anyhow::Result<()>,
    also_bad_input: impl Fn(&anyhow::Error) -> bool,
) -> ExitCode {
    match result {
        Ok(()) => ExitCode::from(classify(crate::signals::received(), false, 0)),
        Err(e) => {
            eprintln!("{name}: {e:#}");
            of_error(&e, also_bad_input, FAILURE)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_comes_before_a_signal_and_a_signal_before_the_commands_code() {
        for otherwise in [0, FAILURE, BAD_INPUT] {
            assert_eq!(classify(None, false, otherwise), otherwise);
            assert_eq!(classify(None, true, otherwise), BAD_INPUT);
            assert_eq!(classify(Some(Signal::SIGINT), false, otherwise), 130);
            assert_eq!(classify(Some(Signal::SIGTERM), false, otherwise), 143);
            assert_eq!(classify(Some(Signal::SIGHUP), false, otherwise), 129);
            assert_eq!(classify(Some(Signal::SIGTERM), true, otherwise), BAD_INPUT);
        }
    }

    #[test]
    fn start_errors_in_what_the_user_gave_are_bad_input() {
        let timeout = anyhow::Error::new(RuntimeError::BadTimeout {
            flag: "peer-timeout",
            given: -1.0,
        });
        assert!(is_bad_input(&timeout.context("starting")));
        let interrupted = anyhow::Error::new(RuntimeError::Interrupted {
            waiting_for: "the plant".into(),
        });
        assert!(!is_bad_input(&interrupted));
        assert!(is_bad_input(&anyhow::Error::new(RuntimeError::BadInput(
            "x".into()
        ))));
        assert!(!is_bad_input(&anyhow::anyhow!("the plant exited with 1")));
    }
}
