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

use bus::NamespaceError;
use nix::sys::signal::Signal;
use scenario::ConfigError;

use crate::peers::Loss;
use crate::process::StartError;

/// The exit code of bad input.
pub const BAD_INPUT: u8 = 2;
/// The exit code of a failed run or a difference.
pub const FAILURE: u8 = 1;

/// An error in what the user gave (a file, a flag, a key), not in the run: exit code 2. Tools
/// wrap their own refusals in it; scenario and namespace errors count as bad input already.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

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
        matches!(
            err.downcast_ref::<StartError>(),
            Some(
                StartError::Config(_)
                    | StartError::Namespace(_)
                    | StartError::BadTimeout { .. }
                    | StartError::Mismatch { .. }
            )
        ) || matches!(
            err.downcast_ref::<StartError>(),
            Some(StartError::PeerLost(l)) if l.loss == Loss::Refused
        ) || err.is::<ConfigError>()
            || err.is::<NamespaceError>()
            || err.is::<BadInput>()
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
    match result {
        Ok(()) => ExitCode::from(classify(crate::signals::received(), false, 0)),
        Err(e) => {
            eprintln!("{name}: {e:#}");
            of_error(&e, |_| false, FAILURE)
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
        let timeout = anyhow::Error::new(StartError::BadTimeout {
            flag: "peer-timeout",
            given: -1.0,
        });
        assert!(is_bad_input(&timeout.context("starting")));
        let interrupted = anyhow::Error::new(StartError::Interrupted {
            waiting_for: "the plant".into(),
        });
        assert!(!is_bad_input(&interrupted));
        assert!(is_bad_input(&anyhow::Error::new(BadInput("x".into()))));
        assert!(!is_bad_input(&anyhow::anyhow!("the plant exited with 1")));
    }
}
