//! hilrig-replay: `rig replay` and [`regress`] (`rig regress`). `rig replay` feeds a recording back through the controller, or through the plant, and
//! compares every message that comes out with the recorded one.
//!
//! Controller replay takes the scenario embedded in the recording and answers the recorded
//! `/plant/state` stream tick by tick: by default through the real `rig-controller` process
//! over iceoryx2 (this process stands in for the plant and the recorder, in lockstep so nothing
//! is lost), with `--in-process` by calling [`controller::Controller`] directly. The answers
//! become records exactly as the recorder makes them and are compared as JSON.
//!
//! Plant replay (`--plant`) runs the machine (drives, mechanics, sensors) on the recorded
//! commands and disturbances and compares the states. Each cycle gets the command the recorded
//! state names (`applied_command`), or none where the state says it was held (a missed
//! deadline), so the drives apply, limit and fault again and `force`, the drive words, the
//! saturation bit and the measurements are checked, not copied. Only what the bus alone knows
//! is carried over: `late_commands` and the FINAL, STOPPED and ABORTED bits.

mod error;
pub mod regress;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::ports::{self, RigSubscriber, STALL_LIMIT};
use bus::wire::heartbeat;
use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use bus::{Namespace, Qos, RigNode, Role};
use controller::Controller;
use plant::Machine;
use recording::RecordingError;
use recording::compare::{self, ChannelComparison, Tolerance};
use recording::records::DiagnosticsJson;
use recording::{CommandRecord, Recording, StateRecord, channels};
use runtime::clock::monotonic_ns;
use runtime::supervise::Children;
use runtime::{Backoff, MonotonicClock, PeerEvent, PeerThread, RuntimeError, Watch};
use scenario::{Mode, Scenario};

use launch::{ConfigFile, LaunchError, binary, say};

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
    // The states to feed and the recorded answers to compare with; nothing else is kept.
    let recording = Recording::open_only(
        path,
        &[channels::STATE, channels::COMMAND, channels::DIAGNOSTICS],
    )?;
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
    let period = input.scenario.period;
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

    // Records exactly as the recorder makes them; a value it would refuse is not recorded.
    let (mut commands, mut diagnostics, refused) = encode_answers(&answers, period)?;
    // Each channel over the replayed ticks it has: a file cut by `rig recover` may end a
    // channel a tick early, or hold answers to states cut off.
    commands.truncate(recorded[0]);
    diagnostics.truncate(recorded[1]);
    let results = [
        compare_channel(
            &input.recording,
            channels::COMMAND,
            &commands,
            wire.len(),
            tolerance,
        )?,
        compare_channel(
            &input.recording,
            channels::DIAGNOSTICS,
            &diagnostics,
            wire.len(),
            tolerance,
        )?,
    ];
    for e in refused.iter().take(3) {
        say(&format!(
            "note: the replay produced a value the recorder refuses, not compared: {e}"
        ));
    }
    if args.in_process {
        speed.end_to_end(wire.len(), started.elapsed());
    }
    Ok(report(&results, &speed))
}

/// The states the controller answered in the recording, as it received them: those with a
/// recorded command or diagnostics (each channel's ticks run 0, 1, 2, ... without a gap). A
/// recording whose plant, controller or recorder was lost, or that `rig recover` saved, ends
/// with states nobody answered; replaying them would compare answers that were never recorded.
/// The ABORTED bit is the plant's news of a lost peer, which the replay's stand-in is not: it
/// is cleared, so that the controller answers the final state as any other (the law never
/// reads it).
fn answered_states(states: &[StateRecord], recorded: [usize; 2]) -> Vec<PlantStateV2> {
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

/// Encoded commands, encoded diagnostics and the values the recorder would refuse.
pub(crate) type Encoded = (Vec<Vec<u8>>, Vec<Vec<u8>>, Vec<RecordingError>);

/// The answers as the recorder writes them, in tick order: one contiguous share of the ticks
/// per core.
pub(crate) fn encode_answers(
    answers: &[(CommandV3, DiagnosticsV2)],
    period: f64,
) -> Result<Encoded> {
    let encode =
        |share: &[(CommandV3, DiagnosticsV2)]| -> std::result::Result<Encoded, serde_json::Error> {
            let mut out: Encoded = (
                Vec::with_capacity(share.len()),
                Vec::with_capacity(share.len()),
                Vec::new(),
            );
            for (command, diag) in share {
                match CommandRecord::from_wire(command, period) {
                    Ok(r) => out.0.push(serde_json::to_vec(&r)?),
                    Err(e) => out.2.push(e),
                }
                match DiagnosticsJson::new(diag, period) {
                    Ok(r) => out.1.push(serde_json::to_vec(&r)?),
                    Err(e) => out.2.push(e),
                }
            }
            Ok(out)
        };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    if threads < 2 || answers.len() < 4096 {
        return Ok(encode(answers)?);
    }
    let parts: Vec<std::result::Result<Encoded, serde_json::Error>> = std::thread::scope(|scope| {
        let handles: Vec<_> = answers
            .chunks(answers.len().div_ceil(threads))
            .map(|share| scope.spawn(move || encode(share)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    let mut all: Encoded = (
        Vec::with_capacity(answers.len()),
        Vec::with_capacity(answers.len()),
        Vec::new(),
    );
    for part in parts {
        let (c, d, r) = part?;
        all.0.extend(c);
        all.1.extend(d);
        all.2.extend(r);
    }
    Ok(all)
}

/// Compares the first `ticks` recorded messages of `channel` with the replayed ones.
fn compare_channel(
    recording: &Recording,
    channel: &str,
    replayed: &[Vec<u8>],
    ticks: usize,
    tolerance: Tolerance,
) -> Result<ChannelComparison> {
    Ok(compare::compare_messages(
        channel,
        ("recorded", "replayed"),
        recording
            .messages(channel)
            .iter()
            .take(ticks)
            .map(|m| m.data.as_slice()),
        replayed.iter().map(Vec::as_slice),
        tolerance,
    )?)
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
    let period = input.scenario.period;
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
    let mut json = Vec::with_capacity(produced.len());
    for s in &produced {
        match StateRecord::from_wire(s, period) {
            Ok(r) => json.push(serde_json::to_vec(&r)?),
            // The recorder stops recording states here too (a fault event instead).
            Err(e) => {
                say(&format!("note: the replayed plant became non-finite: {e}"));
                break;
            }
        }
    }
    let result = compare_channel(
        &input.recording,
        channels::STATE,
        &json,
        input.states.len(),
        tolerance,
    )?;
    Ok(report(
        &[result],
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
                    "speed: decoding {n} states in {:.3} ms = {} (file read, zstd, MCAP records, JSON)",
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

/// Stands in for the plant and the recorder: publishes each recorded state, and publishes the
/// next only after command and diagnostics for this one came back.
pub(crate) fn through_process(
    scenario: &Scenario,
    namespace: &Namespace,
    states: &[PlantStateV2],
) -> Result<Vec<(CommandV3, DiagnosticsV2)>> {
    let mut scenario = scenario.clone();
    scenario.mode = Mode::Lockstep;
    let stop = runtime::signals::stop_flag();
    let node = RigNode::new(namespace, "rig-replay", Qos::Lockstep)?;
    if node.namespace_in_use()? {
        return Err(LaunchError::NamespaceInUse {
            namespace: namespace.clone(),
        }
        .into());
    }
    let state_topic = node.topic(bus::PLANT_STATE)?;
    let command_topic = node.topic(bus::COMMAND)?;
    let diagnostics_topic = node.topic(bus::DIAGNOSTICS)?;
    let publisher = state_topic.publisher(stop.clone())?;
    // This process is the plant and the recorder to the controller: it beats as both.
    let timeout = (runtime::peers::DEFAULT_PEER_TIMEOUT * 1e9) as u64;
    let mut stand = Stand {
        plant: PeerThread::join(namespace, Role::Plant, &scenario, timeout)?,
        recorder: PeerThread::join(namespace, Role::Recorder, &scenario, timeout)?,
    };
    let config = ConfigFile::write(&scenario, namespace)?;
    let mut process = start_controller(&config, namespace)?;
    let mut waiting = Waiting {
        process: &mut process,
        stand: &mut stand,
        stop: &stop,
    };
    // Subscribe once the controller's publishers exist, as the recorder does: a subscriber made
    // after its publisher is connected from the start.
    waiting.until(&|| command_topic.publishers() >= 1 && diagnostics_topic.publishers() >= 1)?;
    // The controller waits for two command subscribers (plant and recorder) and one for
    // diagnostics: this process is both, and drains the second command port as the plant would.
    let answers = Answers {
        commands: command_topic.subscriber(64)?,
        commands_as_plant: command_topic.subscriber(64)?,
        diagnostics: diagnostics_topic.subscriber(64)?,
    };
    waiting.stand.plant.raise(heartbeat::READY);
    waiting.stand.recorder.raise(heartbeat::READY);
    waiting.until(&|| state_topic.subscribers() >= 1)?;
    let mut out = Vec::with_capacity(states.len());
    for state in states {
        ports::publish(&publisher, *state).map_err(|cause| ReplayError::Publish {
            tick: state.tick,
            cause,
        })?;
        out.push(answers.wait_for(state.tick, &mut waiting)?);
    }
    // A recording that ends without a final state (the plant was lost, or the file was cut)
    // ends here as a plant ends a run it was asked to stop and has left.
    if !states.last().is_some_and(PlantStateV2::is_final) {
        waiting
            .stand
            .plant
            .raise(heartbeat::STOP | heartbeat::FINISHED);
    }
    waiting.until_the_controller_ends()?;
    Ok(out)
}

/// `rig-controller` on the resolved scenario `config`.
fn start_controller(config: &ConfigFile, namespace: &Namespace) -> Result<Children> {
    let mut process = Children::new();
    process
        .spawn(
            CONTROLLER,
            Command::new(binary(CONTROLLER)?)
                .arg("--config")
                .arg(&config.path)
                .arg("--namespace")
                .arg(namespace.as_str())
                .arg("--start-timeout")
                .arg("30")
                .stdin(Stdio::null()),
        )
        .map_err(|cause| ReplayError::file("starting rig-controller".into(), cause))?;
    Ok(process)
}

/// What every wait for the controller watches: the controller's process, the heartbeats of the
/// roles this process plays, and the stop flag.
struct Waiting<'a> {
    process: &'a mut Children,
    stand: &'a mut Stand,
    stop: &'a AtomicBool,
}

impl Waiting<'_> {
    /// An error if the controller was lost or has exited (`before` what was awaited), or a
    /// stop was asked for (while waiting for `awaited`).
    fn check(&mut self, before: &str, awaited: &str) -> Result<()> {
        self.stand.beat()?;
        self.process.poll()?;
        if let Some(status) = self.process.status(CONTROLLER) {
            return Err(ReplayError::ControllerExited {
                status,
                before: before.to_string(),
            });
        }
        if self.stop.load(Ordering::Relaxed) {
            return Err(RuntimeError::Interrupted {
                waiting_for: awaited.to_string(),
            }
            .into());
        }
        Ok(())
    }

    /// Waits until `ready` (the controller connected), for up to 30 s.
    fn until(&mut self, ready: &dyn Fn() -> bool) -> Result<()> {
        let started = Instant::now();
        loop {
            self.check("it connected", "rig-controller")?;
            if ready() {
                return Ok(());
            }
            if started.elapsed() > Duration::from_secs(30) {
                return Err(ReplayError::NotConnected);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Beats until the controller has ended (the peers are alive to it until then), for up
    /// to [`ENDING_LIMIT`]; an error if it failed.
    fn until_the_controller_ends(&mut self) -> Result<()> {
        let started = Instant::now();
        while self.process.status(CONTROLLER).is_none() && started.elapsed() < ENDING_LIMIT {
            self.stand.beat()?;
            self.process.poll()?;
            std::thread::sleep(Duration::from_millis(5));
        }
        self.process.finish(Duration::ZERO)?;
        match self.process.status(CONTROLLER) {
            Some(status) if !status.success() => Err(ReplayError::ControllerFailed { status }),
            _ => Ok(()),
        }
    }
}

/// How long the controller may take to end after its last answer: its linger after a stop
/// request is 1 s ([`controller::process::LINGER_NS`]).
const ENDING_LIMIT: Duration = Duration::from_secs(10);

const CONTROLLER: &str = "rig-controller";

/// The heartbeats of the two roles this process plays for the controller, beating from their
/// own threads whatever this one waits for.
struct Stand {
    plant: PeerThread,
    recorder: PeerThread,
}

impl Stand {
    /// Drains what the two roles heard; a lost controller is an error.
    fn beat(&mut self) -> Result<()> {
        let now = monotonic_ns();
        for peers in [&mut self.plant, &mut self.recorder] {
            while let Some(event) = peers.poll(now, 0)? {
                if let PeerEvent::Lost(l) = event
                    && l.role == Role::Controller
                {
                    return Err(ReplayError::ControllerLost(l));
                }
            }
        }
        Ok(())
    }
}

impl Drop for Stand {
    fn drop(&mut self) {
        for peers in [&mut self.plant, &mut self.recorder] {
            peers.leave(heartbeat::FINISHED);
        }
    }
}

struct Answers {
    commands: RigSubscriber<CommandV3>,
    commands_as_plant: RigSubscriber<CommandV3>,
    diagnostics: RigSubscriber<DiagnosticsV2>,
}

impl Answers {
    fn wait_for(&self, k: u64, waiting: &mut Waiting<'_>) -> Result<(CommandV3, DiagnosticsV2)> {
        let mut backoff = Backoff::lockstep();
        let mut clock = MonotonicClock;
        let started = Instant::now();
        let (mut command, mut diagnostics) = (None, None);
        let mut polls = 0u64;
        loop {
            while ports::take(&self.commands_as_plant)?.is_some() {}
            if command.is_none() {
                command = answer(&self.commands, k, "command")?;
            }
            if diagnostics.is_none() {
                diagnostics = answer(&self.diagnostics, k, "diagnostics")?;
            }
            if let (Some(c), Some(d)) = (command, diagnostics) {
                return Ok((c, d));
            }
            polls += 1;
            if polls.is_multiple_of(256) {
                waiting.check(
                    &format!("answering state {k}"),
                    &format!("the answer to state {k}"),
                )?;
                if started.elapsed() > STALL_LIMIT {
                    return Err(ReplayError::NoAnswer {
                        tick: k,
                        seconds: STALL_LIMIT.as_secs(),
                    });
                }
            }
            backoff.snooze(&mut clock);
        }
    }
}

/// The answer to state `k` on `port` if it has come; an answer to another state is an error.
fn answer<T: bus::wire::Sample>(port: &RigSubscriber<T>, k: u64, what: &str) -> Result<Option<T>> {
    match ports::take(port)? {
        Some(t) if t.tick() != k => Err(ReplayError::WrongAnswer {
            tick: k,
            what: what.to_string(),
            answered: t.tick(),
        }),
        taken => Ok(taken),
    }
}
