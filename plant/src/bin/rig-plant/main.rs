//! `rig-plant`: the plant process. Emulates the mechanics and is the rig's clock
//! ([`plant::emulator`]).

use std::process::ExitCode;

use anyhow::bail;
use bus::wire::status;
use plant::emulator::{self, BusPorts};
use runtime::{MonotonicClock, ProcessArgs};

/// The plant emulator of the rig: a wheel with a spring-held mass on a spoke.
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
    let p = runtime::cli::parse::<Args>("rig-plant")
        .process
        .start("rig-plant")?;
    let mut ports = BusPorts::open(&p.node, p.stop.clone())?;
    if !p.wait_for_peers("rig-controller and rig-recorder", || ports.peers_ready())? {
        return Ok(());
    }
    let mut clock = MonotonicClock;
    ports.connect(&mut clock)?;
    p.use_realtime_scheduling();
    let last = emulator::run(&p.scenario, &mut ports, &mut clock, &|| p.stopping())?;
    if last.status & status::FAULT != 0 {
        bail!(
            "the plant's state became non-finite at tick {}: the run was ended",
            last.tick
        );
    }
    Ok(())
}
