//! `rig-controller`: the controller process. Answers every plant state with a command and the
//! law's diagnostics ([`controller::process`]); `[controller]` of the scenario picks the law.

use std::process::ExitCode;

use controller::Controller;
use controller::process::{self, BusPorts, Outcome};
use runtime::{MonotonicClock, ProcessArgs};

/// The controller of the rig: runs one of the paper's control laws on the plant's states.
/// `[controller]` of the scenario picks the law and its parameters.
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
    let args: Args = runtime::cli::parse("rig-controller");
    let p = args.process.start("rig-controller")?;
    let mut ports = BusPorts::open(&p.node, p.stop.clone())?;
    if !p.wait_for_peers("rig-plant and rig-recorder", || ports.peers_ready())? {
        return Ok(());
    }
    p.use_realtime_scheduling();
    let mut controller = Controller::new(&p.scenario);
    let outcome = process::run(
        &p.scenario,
        &mut controller,
        &mut ports,
        &mut MonotonicClock,
        &|| p.stopping(),
    )?;
    if let Outcome::Interrupted { answered } = outcome {
        eprintln!("rig-controller: interrupted after tick {answered}");
    }
    Ok(())
}
