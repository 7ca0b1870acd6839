//! hilrig-replay: `rig replay` and [`regress`] (`rig regress`). `rig replay` feeds a recording
//! back through the controller, or through the plant, and compares every message that comes
//! out with the recorded one.
//!
//! Controller replay takes the scenario embedded in the recording and answers the recorded
//! `/plant/state` stream tick by tick: by default through the real `rig-controller` process
//! over iceoryx2 (this process stands in for the plant and the recorder, in lockstep so nothing
//! is lost), with `--in-process` by calling [`controller::Controller`] directly.
//!
//! Plant replay (`--plant`) runs the machine (drives, mechanics, sensors) on the recorded
//! commands and disturbances and compares the states. Each cycle gets the command the recorded
//! state names (`applied_command`), or none where the state says it was held (a missed
//! deadline), so the drives apply, limit and fault again and `force`, the drive words, the
//! saturation bit and the measurements are checked, not copied. Only what the bus alone knows
//! is carried over: `late_commands` and the FINAL, STOPPED and ABORTED bits.
//!
//! Either way, what comes out is recorded by the recorder's own code ([`rerecord`]) and every
//! channel of logical time it feeds is compared, with the recorder's events and log.

mod error;
pub mod migrate;
pub mod regress;
pub mod rerecord;
mod through;

pub(crate) use through::through_process;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::Namespace;
use bus::wire::{CommandV3, PlantStateV2, status};
use controller::Controller;
use plant::Machine;
use recording::channels::{self, Context, Sample, Source};
use recording::compare::{self, ChannelComparison, Tolerance};
use recording::{Messages, Recording, StateRecord};
use runtime::clock::monotonic_ns;
use scenario::Scenario;

use launch::say;
use rerecord::Rerecording;

pub use error::ReplayError;

/// The result of the replay's functions.
pub type Result<T> = std::result::Result<T, ReplayError>;

/// What `rig replay` was asked for.
#[derive(Debug, Clone, Default)]
pub struct Request {
    /// The recording to replay.
    pub recording: PathBuf,
    /// The controller library in this process instead of the `rig-controller` process.
    pub in_process: bool,
    /// The plant instead of the controller.
    pub plant: bool,
    /// Relative tolerance; none: bit-identical.
    pub tolerance: Option<f64>,
    /// Namespace of the replay through `rig-controller`; none: one of its own.
    pub namespace: Option<String>,
}

/// `--tolerance`: absent means bit-identical.
pub fn tolerance(given: Option<f64>) -> Result<Tolerance> {
    Ok(match given {
        None => Tolerance::EXACT,
        Some(t) => Tolerance::relative(t)?,
    })
}

/// The recording, its scenario and its states, decoded and checked.
pub(crate) struct Input {
    pub(crate) recording: Recording,
    pub(crate) scenario: Scenario,
    pub(crate) states: Vec<StateRecord>,
    /// Reading the file, decompressing and parsing `/plant/state`.
    decode: Duration,
}

pub(crate) fn load(path: &Path, answers_needed: &[&str]) -> Result<Input> {
    let started = Instant::now();
    // Raw samples stay raw: decoding a state is a copy, and answers compare byte for byte.
    let recording = Recording::open_raw(path)?;
    let scenario = recording.scenario()?;
    let states = recording.states()?;
    let decode = started.elapsed();
    if states.is_empty() {
        return Err(ReplayError::NoStates {
            path: path.to_path_buf(),
            channel: channels::STATE,
        });
    }
    recording.check_contiguous(channels::STATE, states.iter().map(|s| s.tick))?;
    let names: Vec<String> = answers_needed.iter().map(|s| s.to_string()).collect();
    compare::check_ticks(&recording, &names)?;
    Ok(Input {
        recording,
        scenario,
        states,
        decode,
    })
}

/// `rig replay`: whether every compared channel passes; the results are printed.
pub fn replay(args: &Request) -> Result<bool> {
    let tolerance = tolerance(args.tolerance)?;
    if args.plant {
        return replay_plant(args, tolerance);
    }
    let started = Instant::now();
    let input = load(&args.recording, &[channels::COMMAND, channels::DIAGNOSTICS])?;
    let recorded =
        [channels::COMMAND, channels::DIAGNOSTICS].map(|c| input.recording.messages(c).len());
    let wire = answered_states(&input.states, recorded);
    if wire.len() < input.states.len() {
        say(&format!(
            "note: states {} to {} have no recorded answer (the run ended without the controller's, or the file was cut there): not replayed",
            wire.len(),
            input.states.len() - 1
        ));
    }
    if recorded.iter().any(|n| *n > wire.len()) {
        say(&format!(
            "note: answers after state {} have no recorded state (the file was cut there): not compared",
            wire.len().saturating_sub(1)
        ));
    }
    eprintln!(
        "rig replay: {}: {} states, {} law, through {}",
        args.recording.display(),
        wire.len(),
        input.scenario.controller.law.as_str(),
        if args.in_process {
            "the controller library"
        } else {
            "the rig-controller process"
        }
    );
    let (answers, mut speed) = if args.in_process {
        let mut controller = Controller::new(&input.scenario);
        let mut answers = Vec::with_capacity(wire.len());
        let started = Instant::now();
        for state in &wire {
            answers.push(controller.step(state));
        }
        (
            answers,
            Speed::law(wire.len(), started.elapsed(), input.decode),
        )
    } else {
        let namespace = match &args.namespace {
            Some(ns) => Namespace::new(ns)?,
            None => Namespace::new(&format!(
                "replay-{}-{}",
                std::process::id(),
                monotonic_ns() % 1_000_000
            ))?,
        };
        let started = Instant::now();
        let answers = through_process(&input.scenario, &namespace, &wire)?;
        (answers, Speed::process(wire.len(), started.elapsed()))
    };

    note_not_replayed(bus::Role::Controller, &CONTROLLER_TOPICS);
    let (_, results) = rerecord_answers(&input, &answers, recorded, wire.len(), tolerance)?;
    if args.in_process {
        speed.end_to_end(wire.len(), started.elapsed());
    }
    Ok(report(&results, &speed))
}

/// The topics a controller replay makes.
pub(crate) const CONTROLLER_TOPICS: [bus::TopicName; 2] =
    [bus::COMMAND.name(), bus::DIAGNOSTICS.name()];

/// The controller's `answers` to the first `answered` states of `input`, recorded exactly as
/// the recorder records them, each channel over the replayed ticks it has (a file cut by `rig
/// recover` may end a channel a tick early, or hold answers to states cut off; `recorded`: the
/// commands and diagnostics it holds), and compared with the recording.
pub(crate) fn rerecord_answers(
    input: &Input,
    answers: &[(CommandV3, bus::wire::DiagnosticsV2)],
    recorded: [usize; 2],
    answered: usize,
    tolerance: Tolerance,
) -> Result<(Messages, Vec<ChannelComparison>)> {
    let states: Vec<PlantStateV2> = input.states.iter().map(StateRecord::to_wire).collect();
    let ours = rerecord::run(
        &input.scenario,
        &states,
        answers,
        recorded,
        &input.recording,
    )?;
    let results = compare_replayed(
        &input.recording,
        &ours,
        &CONTROLLER_TOPICS,
        Some(Context::new(&input.scenario).log_time(answered as u64)),
        tolerance,
        &Context::new(&input.scenario),
    )?;
    Ok((ours, results))
}

/// The states the controller answered in the recording, as it received them: those with a
/// recorded command or diagnostics (each channel's ticks run 0, 1, 2, ... without a gap). A
/// recording whose plant, controller or recorder was lost, or that `rig recover` saved, ends
/// with states nobody answered; replaying them would compare answers that were never recorded.
/// The ABORTED bit is the plant's news of a lost peer, which the replay's stand-in is not: it
/// is cleared, so that the controller answers the final state as any other (the law never
/// reads it).
pub(crate) fn answered_states(states: &[StateRecord], recorded: [usize; 2]) -> Vec<PlantStateV2> {
    let answered = recorded[0].max(recorded[1]).min(states.len());
    states[..answered]
        .iter()
        .map(|s| {
            let mut wire = s.to_wire();
            wire.status &= !status::ABORTED;
            wire
        })
        .collect()
}

/// Compares every channel a replay of the `replayed` topics makes ([`rerecord::compared`])
/// with the recording's; of a replayed topic's channels only the recorded messages logged before
/// `until_ns` (those of the states that were replayed).
fn compare_replayed(
    recording: &Recording,
    ours: &Messages,
    replayed: &[bus::TopicName],
    until_ns: Option<u64>,
    tolerance: Tolerance,
    cx: &Context,
) -> Result<Vec<ChannelComparison>> {
    let mut results = Vec::new();
    for name in rerecord::compared(replayed) {
        let of_topic = matches!(
            channels::channel(name).map(|c| c.source),
            Some(Source::Topic(_))
        );
        let recorded: Vec<&[u8]> = recording
            .messages(name)
            .iter()
            .filter(|m| !of_topic || until_ns.is_none_or(|u| m.log_time < u))
            .map(|m| m.data.as_slice())
            .collect();
        let replayed: Vec<&[u8]> = ours.of(name).iter().map(Vec::as_slice).collect();
        results.push(compare::compare_as_recorded(
            recording,
            name,
            ("recorded", "replayed"),
            &recorded,
            &replayed,
            tolerance,
            &[],
            cx,
        )?);
    }
    Ok(results)
}

/// Names the channels of `role`'s topics the replay did not make (see
/// [`rerecord::not_replayed`]).
fn note_not_replayed(role: bus::Role, replayed: &[bus::TopicName]) {
    for channel in rerecord::not_replayed(role, replayed) {
        say(&format!(
            "note: {channel}: not replayed (this replay does not make it; `rig regress` reruns the loop and compares it)"
        ));
    }
}

fn report(results: &[ChannelComparison], speed: &Speed) -> bool {
    for r in results {
        say(&r.summary("recorded", "replayed"));
    }
    speed.print();
    results.iter().all(ChannelComparison::passes)
}

fn replay_plant(args: &Request, tolerance: Tolerance) -> Result<bool> {
    // Commands may have gaps (a realtime controller that lost states never answered them);
    // only the ones the plant applied are needed.
    let input = load(&args.recording, &[])?;
    let commands: HashMap<u64, CommandV3> = input
        .recording
        .commands()?
        .into_iter()
        .map(|c| (c.tick, c.to_wire()))
        .collect();
    eprintln!(
        "rig replay: {}: {} states through the plant model ({:?} integrator)",
        args.recording.display(),
        input.states.len(),
        input.scenario.plant.integrator
    );
    let started = Instant::now();
    let mut machine = Machine::new(&input.scenario);
    let mut produced = Vec::with_capacity(input.states.len());
    let mut state = machine.initial_state();
    carry_bus_facts(&mut state, &input.states[0]);
    produced.push(state);
    for next in &input.states[1..] {
        let command = match next.applied() {
            _ if next.status & status::HELD != 0 => None,
            None => None,
            Some(j) => match commands.get(&j) {
                Some(c) => Some(c),
                None => {
                    return Err(ReplayError::MissingCommand {
                        path: args.recording.clone(),
                        tick: next.tick,
                        applied: j,
                        channel: channels::COMMAND,
                    });
                }
            },
        };
        let mut state = machine.cycle(command, Some(next.disturbance));
        carry_bus_facts(&mut state, next);
        produced.push(state);
    }
    let elapsed = started.elapsed();
    // The plant's states with the recorded commands (their gaps are the recorder's events).
    let mut rerecording = Rerecording::new(&input.scenario, &input.recording);
    let mut recorded_commands: Vec<_> = commands.values().collect();
    recorded_commands.sort_by_key(|c| c.tick);
    let mut recorded_commands = recorded_commands.into_iter().peekable();
    for state in &produced {
        rerecording.sample(&Sample::State(*state))?;
        while let Some(c) = recorded_commands.next_if(|c| c.tick <= state.tick) {
            rerecording.sample(&Sample::Command(*c))?;
        }
    }
    let results = compare_replayed(
        &input.recording,
        &rerecording.finish(&input.recording)?,
        &[bus::PLANT_STATE.name()],
        None,
        tolerance,
        &Context::new(&input.scenario),
    )?;
    note_not_replayed(bus::Role::Plant, &[bus::PLANT_STATE.name()]);
    Ok(report(
        &results,
        &Speed::plant(produced.len(), elapsed, input.decode),
    ))
}

/// Copies what only the bus knew (not the machine) from the recorded state.
fn carry_bus_facts(state: &mut PlantStateV2, recorded: &StateRecord) {
    const BUS_BITS: u32 = status::FINAL | status::STOPPED | status::ABORTED;
    state.late_commands = recorded.late_commands;
    state.status = (state.status & !BUS_BITS) | (recorded.status & BUS_BITS);
}

/// How fast the replay ran, printed after the comparison.
struct Speed {
    lines: Vec<String>,
}

fn rate(n: usize, d: Duration) -> String {
    let s = d.as_secs_f64();
    if s > 0.0 {
        format!("{:.3e} ticks/s", n as f64 / s)
    } else {
        "too fast to time".into()
    }
}

impl Speed {
    fn law(n: usize, law: Duration, decode: Duration) -> Self {
        Self {
            lines: vec![
                format!(
                    "speed: control law {n} ticks in {:.3} ms = {} (Controller::step only)",
                    law.as_secs_f64() * 1e3,
                    rate(n, law)
                ),
                format!(
                    "speed: decoding {n} states in {:.3} ms = {} (file read, zstd, MCAP records, JSON or raw samples)",
                    decode.as_secs_f64() * 1e3,
                    rate(n, decode)
                ),
            ],
        }
    }

    fn plant(n: usize, step: Duration, decode: Duration) -> Self {
        let mut s = Self::law(n, step, decode);
        s.lines[0] = format!(
            "speed: plant {n} ticks in {:.3} ms = {} (Machine::cycle only)",
            step.as_secs_f64() * 1e3,
            rate(n, step)
        );
        s
    }

    fn process(n: usize, wall: Duration) -> Self {
        Self {
            lines: vec![format!(
                "speed: {n} ticks through rig-controller in {:.3} s = {} (lockstep round trips, process start and stop included)",
                wall.as_secs_f64(),
                rate(n, wall)
            )],
        }
    }

    /// The whole replay in this process: read, decode, law, encode, compare (`rig bench`
    /// reads this line).
    fn end_to_end(&mut self, n: usize, all: Duration) {
        self.lines.push(format!(
            "speed: end to end {n} ticks in {:.3} ms = {} (read, decode, law, encode, compare)",
            all.as_secs_f64() * 1e3,
            rate(n, all)
        ));
    }

    fn print(&self) {
        for l in &self.lines {
            say(l);
        }
    }
}
