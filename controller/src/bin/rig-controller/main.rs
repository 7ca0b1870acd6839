//! `rig-controller`: the controller process. Answers every plant state with a command and
//! the law's diagnostics, in tick order. All timing is the plant's: this loop only waits for
//! the next state and answers it as fast as it can.

use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus::clock::{Backoff, wall_ns};
use bus::ports;
use bus::process::{self, ProcessArgs};
use bus::scenario::Mode;
use bus::topics::Topic;
use bus::wire::{CommandV1, DiagnosticsV1, PlantStateV1};
use clap::Parser;
use controller::Controller;

/// The controller of the rig: runs one of the paper's control laws on the plant's states.
/// `[controller]` of the scenario picks the law and its parameters.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
}

fn main() -> ExitCode {
    process::exit("rig-controller", run())
}

/// How long the controller waits for a state after Ctrl-C, or after the plant went away,
/// before it concludes the run is over.
const LINGER: Duration = Duration::from_secs(1);

fn run() -> anyhow::Result<()> {
    let p = Args::parse().process.start("rig-controller")?;
    let (scenario, stop) = (&p.scenario, &p.stop);
    let states = p.node.topic::<PlantStateV1>(Topic::PlantState)?;
    let commands = p.node.topic::<CommandV1>(Topic::Command)?;
    let diagnostics = p.node.topic::<DiagnosticsV1>(Topic::Diagnostics)?;
    // A full buffer: a controller descheduled for a while catches up instead of losing states.
    let subscriber = states.subscriber(bus::ports::MAX_BUFFER)?;
    let command_publisher = commands.publisher(stop.clone())?;
    let diagnostics_publisher = diagnostics.publisher(stop.clone())?;
    if !p.wait_for_peers("rig-plant and rig-recorder", || {
        commands.subscribers() >= 2 && diagnostics.subscribers() >= 1
    })? {
        return Ok(());
    }
    p.use_realtime_scheduling();

    let mut controller = Controller::new(scenario);
    let mut backoff = match scenario.mode {
        Mode::Lockstep => Backoff::lockstep(),
        Mode::Realtime => Backoff::realtime(),
    };
    let period_ns = (scenario.period * 1e9) as u64;
    let spin_ns = (scenario.realtime.spin * 1e9) as u64;
    let mut expected = 0u64;
    let mut idle_since = Instant::now();
    let mut polls = 0u64;
    loop {
        if let Some(state) = ports::take(&subscriber)? {
            let received = wall_ns();
            if state.tick != expected && scenario.mode == Mode::Lockstep {
                bail!(
                    "expected state {expected}, received state {}: samples were lost",
                    state.tick
                );
            }
            let (mut command, diag) = controller.step(&state);
            command.state_received_ns = received;
            command.published_ns = wall_ns();
            ports::publish(&command_publisher, command)
                .with_context(|| format!("publishing command {}", state.tick))?;
            ports::publish(&diagnostics_publisher, diag)
                .with_context(|| format!("publishing diagnostics {}", state.tick))?;
            if state.is_final() {
                return Ok(());
            }
            expected = state.tick + 1;
            backoff.reset();
            idle_since = Instant::now();
            if scenario.mode == Mode::Realtime {
                // Time-triggered: the next state is due one period after this one was
                // scheduled. Sleep until shortly before, then poll.
                let due = state.scheduled_ns + period_ns;
                sleep_until_wall(due.saturating_sub(spin_ns));
            }
            continue;
        }
        polls += 1;
        if polls.is_multiple_of(256) && idle_since.elapsed() > LINGER {
            if stop.load(Ordering::Relaxed) {
                eprintln!("rig-controller: interrupted after tick {expected}");
                return Ok(());
            }
            if states.publishers() == 0 && expected > 0 {
                bail!(
                    "rig-plant went away after tick {} without a final state",
                    expected - 1
                );
            }
        }
        backoff.snooze();
    }
}

/// Sleeps until the wall clock reads `at_ns` (no-op if that has passed).
fn sleep_until_wall(at_ns: u64) {
    let now = wall_ns();
    if at_ns > now {
        std::thread::sleep(Duration::from_nanos(at_ns - now));
    }
}
