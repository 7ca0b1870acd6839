//! `rig-plant`: the plant process. Emulates the mechanics and is the rig's clock.
//!
//! Lockstep: publishes state k, waits for command k, integrates. Realtime: ticks on absolute
//! deadlines (sleep, then spin), waits for command k until its deadline, else holds the last
//! command and counts a miss. Physics never waits for the controller in realtime.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use bus::Scenario;
use bus::clock::{Backoff, TickSchedule, wall_ns};
use bus::ports::{self, RigPublisher, RigSubscriber, RigTopic, STALL_LIMIT};
use bus::process::{self, ProcessArgs};
use bus::scenario::Mode;
use bus::topics::Topic;
use bus::wire::{CommandV1, NO_COMMAND, PlantStateV1, status};
use clap::Parser;
use plant::Plant;

/// The plant emulator of the rig: a wheel with a spring-held mass on a spoke.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
}

fn main() -> ExitCode {
    process::exit("rig-plant", run())
}

struct Ports {
    publisher: RigPublisher<PlantStateV1>,
    subscriber: RigSubscriber<CommandV1>,
    commands: RigTopic<CommandV1>,
}

fn run() -> anyhow::Result<()> {
    let p = Args::parse().process.start("rig-plant")?;
    let states = p.node.topic::<PlantStateV1>(Topic::PlantState)?;
    let commands = p.node.topic::<CommandV1>(Topic::Command)?;
    let ports = Ports {
        publisher: states.publisher(p.stop.clone())?,
        subscriber: commands.subscriber(64)?,
        commands,
    };
    if !p.wait_for_peers("rig-controller and rig-recorder", || {
        states.subscribers() >= 2 && ports.commands.publishers() >= 1
    })? {
        return Ok(());
    }
    ports::connect(&ports.publisher)?;
    p.use_realtime_scheduling();
    let last = run_loop(&p.scenario, &ports, &p.stop)?;
    if last.status & status::FAULT != 0 {
        bail!(
            "the plant's state became non-finite at tick {}: the run was ended",
            last.tick
        );
    }
    Ok(())
}

/// Runs ticks 0..=N and returns the last state published.
fn run_loop(
    scenario: &Scenario,
    ports: &Ports,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<PlantStateV1> {
    let mut plant = Plant::new(scenario);
    let last_tick = scenario.ticks();
    let period = Duration::from_secs_f64(scenario.period);
    let spin = Duration::from_secs_f64(scenario.realtime.spin);
    let command_window = period.mul_f64(scenario.realtime.command_deadline);
    let schedule = TickSchedule::starting_now(period);
    let mut state = plant.initial_state();
    let mut held = Held {
        force: [0.0; 2],
        tick: NO_COMMAND,
    };
    let (mut missed, mut late) = (0u64, 0u64);
    loop {
        let k = state.tick;
        let stopping = stop.load(Ordering::Relaxed);
        if k >= last_tick || stopping || state.status & status::FAULT != 0 {
            state.status |= status::FINAL;
            if stopping && k < last_tick {
                state.status |= status::STOPPED;
            }
        }
        state.missed_commands = missed;
        state.late_commands = late;
        match scenario.mode {
            Mode::Lockstep => {
                state.published_ns = wall_ns();
                state.scheduled_ns = state.published_ns;
            }
            Mode::Realtime => {
                TickSchedule::wait_until(schedule.deadline(k), spin);
                state.published_ns = wall_ns();
                state.scheduled_ns = schedule.deadline_wall_ns(k);
            }
        }
        ports::publish(&ports.publisher, state).with_context(|| format!("publishing state {k}"))?;
        if state.is_final() {
            return Ok(state);
        }
        let command = match scenario.mode {
            Mode::Lockstep => Some(wait_for_command(ports, k, stop)?),
            Mode::Realtime => {
                command_by_deadline(ports, k, schedule.deadline(k) + command_window, &mut late)?
            }
        };
        let mut flags = 0;
        if let Some(c) = command {
            held = Held {
                force: c.force,
                tick: c.tick,
            };
        } else {
            missed += 1;
            flags |= status::HELD;
        }
        let step = plant.step(held.force);
        state = plant.state_after(&step, held.tick);
        state.status |= flags;
    }
}

/// The command currently applied, kept when a new one misses its deadline.
struct Held {
    force: [f64; 2],
    tick: u64,
}

fn wait_for_command(ports: &Ports, k: u64, stop: &AtomicBool) -> anyhow::Result<CommandV1> {
    let mut backoff = Backoff::lockstep();
    let started = Instant::now();
    let mut polls = 0u64;
    loop {
        while let Some(c) = ports::take(&ports.subscriber)? {
            if c.tick == k {
                return Ok(c);
            }
            if c.tick > k {
                bail!(
                    "received command {} while waiting for command {k}: is a second controller running?",
                    c.tick
                );
            }
        }
        polls += 1;
        if polls.is_multiple_of(256) {
            if ports.commands.publishers() == 0 {
                bail!("rig-controller went away before answering state {k}");
            }
            let waited = started.elapsed();
            if waited > STALL_LIMIT
                || (stop.load(Ordering::Relaxed) && waited > Duration::from_secs(2))
            {
                bail!(
                    "no command for tick {k} after {:.1} s: is rig-controller running?",
                    waited.as_secs_f64()
                );
            }
        }
        backoff.snooze();
    }
}

/// Takes command k if it arrives before `deadline`; older commands are late and discarded.
fn command_by_deadline(
    ports: &Ports,
    k: u64,
    deadline: Instant,
    late: &mut u64,
) -> anyhow::Result<Option<CommandV1>> {
    let mut backoff = Backoff::with_max_sleep(Duration::from_micros(20));
    loop {
        while let Some(c) = ports::take(&ports.subscriber)? {
            if c.tick == k {
                return Ok(Some(c));
            }
            if c.tick < k {
                *late += 1;
            }
        }
        if Instant::now() >= deadline {
            return Ok(None);
        }
        backoff.snooze();
    }
}
