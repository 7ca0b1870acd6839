//! `rig-plant`: the plant process. Emulates the mechanics and their drives and is the rig's
//! clock ([`plant::emulator`]).

use std::process::ExitCode;

use anyhow::bail;
use bus::Role;
use bus::wire::{heartbeat, status};
use plant::Machine;
use plant::emulator::{self, PlantError};
use runtime::{ProcessArgs, Watch};

/// The plant emulator of the rig: a wheel with a spring-held mass on a spoke, driven by one
/// CiA 402 drive per axis.
#[derive(Debug, clap::Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
}

fn main() -> ExitCode {
    runtime::exit("rig-plant", run())
}

fn run() -> anyhow::Result<()> {
    let mut p = runtime::cli::parse::<Args>("rig-plant")
        .process
        .start(Role::Plant)?;
    let mut machine = Machine::new(&p.scenario);
    let ticks = p.scenario.ticks();
    let last = match emulator::serve(&mut p, &mut machine, ticks) {
        Ok(None) => return Ok(()),
        // Refused or interrupted before the run: the handshake has said goodbye.
        Err(PlantError::Start(e)) => return Err(e.into()),
        Ok(Some(last)) => Ok(last),
        Err(e) => Err(e),
    };
    let aborted = matches!(&last, Ok(s) if s.status & status::ABORTED != 0) || last.is_err();
    p.leave(if aborted {
        heartbeat::ABORTED
    } else {
        heartbeat::FINISHED
    });
    let last = last?;
    if aborted {
        let lost: Vec<String> = p.peers.losses().iter().map(|l| l.to_string()).collect();
        bail!("{}; the run ended at tick {}", lost.join("; "), last.tick);
    }
    if last.status & status::FAULT != 0 {
        bail!(
            "the plant's state became non-finite at tick {}: the run was ended",
            last.tick
        );
    }
    Ok(())
}
