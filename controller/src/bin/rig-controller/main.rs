//! `rig-controller`: the controller process. Answers every plant state with a command and the
//! law's diagnostics ([`controller::process`]); `[controller]` of the scenario picks the law.

use std::process::ExitCode;

use controller::Controller;
use controller::process::{ControllerError, Next, Outcome};
use controller::session::{Finished, Session};
use runtime::ProcessArgs;

/// The controller of the rig: runs one of the paper's control laws on the plant's states and
/// the CiA 402 enable sequence of its drives. `[controller]` of the scenario picks the law.
#[derive(Debug, clap::Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
}

fn main() -> ExitCode {
    runtime::exit("rig-controller", run())
}

fn run() -> anyhow::Result<()> {
    let args = runtime::cli::parse::<Args>("rig-controller").process;
    let mut session = Session::start_with_signals(&args)?;
    let mut controller = Controller::new(session.scenario());
    loop {
        let next = match session.next(None) {
            Ok(next) => next,
            // A scenario refused or peers missing: as the user gave them (exit code 2 or 1).
            Err(ControllerError::Start(e)) => return Err(e.into()),
            Err(_) => break,
        };
        match next {
            Next::State(state) => {
                let (command, diagnostics) = controller.step(&state);
                match session.answer(command, diagnostics) {
                    Ok(None) => {}
                    Ok(Some(_)) | Err(_) => break,
                }
            }
            Next::Done(_) => break,
            Next::Timeout => {}
        }
    }
    match session.finish().map_err(anyhow::Error::msg)? {
        Finished::Run(Outcome::Interrupted { answered }) => {
            eprintln!("rig-controller: interrupted after tick {answered}");
        }
        Finished::Run(Outcome::Completed { .. }) | Finished::BeforeStart => {}
    }
    Ok(())
}
