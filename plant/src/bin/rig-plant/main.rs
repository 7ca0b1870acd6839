//! `rig-plant`: the plant process. Emulates the mechanics and their drives and is the rig's
//! clock ([`plant::emulator`]).

use std::process::ExitCode;

use anyhow::bail;
use bus::Role;
use bus::wire::{heartbeat, status};
use plant::emulator::{self, BusPorts};
use runtime::{MonotonicClock, ProcessArgs, Watch};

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
    // Agree on the scenario first: the topics' quality of service depends on its mode.
    if !p.wait_for_peers(|_| true)? {
        return Ok(());
    }
    let mut ports = BusPorts::open(&p.node, &p.scenario, p.stop.clone(), p.peer_timeout)?;
    p.peers.raise(heartbeat::READY);
    if !p.wait_for_peers(|peers| ports.peers_ready(peers))? {
        return Ok(());
    }
    p.use_realtime_scheduling(p.scenario.realtime.plant_cpu);
    let stop = p.stop.clone();
    let last = emulator::run(
        &p.scenario,
        &mut ports,
        &mut p.peers,
        &mut MonotonicClock,
        &|| stop.load(std::sync::atomic::Ordering::Relaxed),
    );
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
