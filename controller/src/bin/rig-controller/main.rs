//! `rig-controller`: the controller process. Answers every plant state with a command and the
//! law's diagnostics ([`controller::process`]); `[controller]` of the scenario picks the law.

use std::process::ExitCode;

use anyhow::bail;
use bus::Role;
use bus::wire::heartbeat;
use controller::Controller;
use controller::process::{self, BusPorts, Outcome};
use runtime::{MonotonicClock, ProcessArgs, Watch};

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
    let mut p = runtime::cli::parse::<Args>("rig-controller")
        .process
        .start(Role::Controller)?;
    if !p.wait_for_peers(|_| true)? {
        return Ok(());
    }
    let mut ports = BusPorts::open(&p.node, &p.scenario, p.stop.clone(), p.peer_timeout)?;
    p.peers.raise(heartbeat::READY);
    if !p.wait_for_peers(|_| ports.peers_ready())? {
        return Ok(());
    }
    p.use_realtime_scheduling(p.scenario.realtime.controller_cpu);
    let mut controller = Controller::new(&p.scenario);
    let stop = p.stop.clone();
    let outcome = process::run(
        &p.scenario,
        &mut controller,
        &mut ports,
        &mut p.peers,
        &mut MonotonicClock,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
    );
    let lost = p.peers.losses();
    let aborted = matches!(outcome, Ok(Outcome::Completed { aborted: true, .. }));
    p.leave(if outcome.is_err() || !lost.is_empty() || aborted {
        heartbeat::ABORTED
    } else {
        heartbeat::FINISHED
    });
    let lost: Vec<String> = lost.iter().map(|l| l.to_string()).collect();
    match outcome {
        // Name every peer lost, earliest first: the first is the cause.
        Err(process::ControllerError::PlantLost(_)) => {
            bail!("{}; no more states will come", lost.join("; "))
        }
        Err(e) if !lost.is_empty() => bail!("{}; {e}", lost.join("; ")),
        Err(e) => Err(e.into()),
        Ok(_) if !lost.is_empty() => bail!("{}", lost.join("; ")),
        Ok(Outcome::Interrupted { answered }) => {
            eprintln!("rig-controller: interrupted after tick {answered}");
            Ok(())
        }
        Ok(Outcome::Completed { aborted: true, .. }) => {
            bail!("rig-plant ended the run early: a peer was lost")
        }
        Ok(Outcome::Completed { .. }) => Ok(()),
    }
}
