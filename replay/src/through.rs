//! `rig replay` through the `rig-controller` process: the recorded states go out through the
//! plant's own handshake and loop ([`plant::emulator::serve`] on the recorded states), and the
//! answers come back through the recorder's own handshake and loop
//! ([`recorder::session::receive`]), each role in a thread of this process, in lockstep so
//! that nothing is lost.

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, heartbeat};
use bus::{Namespace, Qos, RigNode, Role};
use launch::{ConfigFile, LaunchError, binary};
use plant::emulator::{self, States};
use recorder::assemble::{Assembler, Sink};
use recorder::process::Outcome;
use recorder::session;
use recording::RecordingError;
use recording::channels::Sample;
use runtime::supervise::Children;
use runtime::{Process, ProcessArgs};
use scenario::{Mode, Scenario};

use crate::{ReplayError, Result};

/// The recorded states, one per cycle whatever the command: the plant's loop publishes them as
/// it would publish its machine's.
struct Recorded<'a> {
    states: std::slice::Iter<'a, PlantStateV2>,
}

impl States for Recorded<'_> {
    fn initial_state(&mut self) -> PlantStateV2 {
        self.states.next().copied().unwrap_or(PlantStateV2::ZERO)
    }

    fn cycle(&mut self, _: Option<&CommandV3>) -> PlantStateV2 {
        self.states.next().copied().unwrap_or(PlantStateV2::ZERO)
    }
}

/// The answers the recorder's loop receives.
#[derive(Default)]
struct Answers {
    commands: Vec<CommandV3>,
    diagnostics: Vec<DiagnosticsV2>,
}

impl Sink for Answers {
    fn sample(&mut self, sample: &Sample) -> std::result::Result<(), RecordingError> {
        match sample {
            Sample::Command(c) => self.commands.push(*c),
            Sample::Diagnostics(d) => self.diagnostics.push(*d),
            // The states are the replay's own; a topic it does not replay is named by its note.
            _ => {}
        }
        Ok(())
    }

    fn event(&mut self, _: u64, _: &str, _: String) -> std::result::Result<(), RecordingError> {
        Ok(())
    }
}

/// The answers of `rig-controller` to `states` (see the module's documentation).
pub(crate) fn through_process(
    scenario: &Scenario,
    namespace: &Namespace,
    states: &[PlantStateV2],
) -> Result<Vec<(CommandV3, DiagnosticsV2)>> {
    let Some(last) = states.last() else {
        return Ok(Vec::new());
    };
    let mut scenario = scenario.clone();
    scenario.mode = Mode::Lockstep;
    if RigNode::new(namespace, "rig-replay", Qos::Lockstep)?.namespace_in_use()? {
        return Err(LaunchError::NamespaceInUse {
            namespace: namespace.clone(),
        }
        .into());
    }
    let config = ConfigFile::write(&scenario, namespace)?;
    let args = ProcessArgs {
        config: config.path.clone(),
        namespace: namespace.to_string(),
        start_timeout: Some(30.0),
        peer_timeout: None,
    };
    // One stop flag for both roles: raised by Ctrl-C, or when rig-controller exits early.
    let stop = Arc::new(AtomicBool::new(false));
    let mut plant = args.start_with(Role::Plant, stop.clone())?;
    let mut recorder = args.start_with(Role::Recorder, stop.clone())?;
    let mut controller = start_controller(&config, namespace)?;
    let (published, received) = std::thread::scope(|scope| {
        let plant = scope.spawn(|| {
            let mut recorded = Recorded {
                states: states.iter(),
            };
            let result = emulator::serve(&mut plant, &mut recorded, last.tick);
            plant.leave(heartbeat::FINISHED);
            result
        });
        let recorder = scope.spawn(|| receive(&mut recorder));
        watch(&mut controller, &stop, || {
            plant.is_finished() && recorder.is_finished()
        });
        (
            plant
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p)),
            recorder
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p)),
        )
    });
    controller.finish(ENDING_LIMIT)?;
    let failed = controller
        .status(CONTROLLER)
        .filter(|status| !status.success());
    let ended = |what: &str| match failed {
        Some(status) => ReplayError::ControllerEnded {
            status,
            what: what.to_string(),
        },
        None => ReplayError::ControllerLeft {
            what: what.to_string(),
        },
    };
    if runtime::signals::stop_flag().load(Ordering::Relaxed) {
        return Err(ReplayError::Interrupted);
    }
    if published?.is_none() {
        return Err(ended("before it connected"));
    }
    let (outcome, answers) = received?;
    if outcome != Outcome::Completed {
        return Err(ended(&format!(
            "before answering every state ({})",
            outcome.reason()
        )));
    }
    if let Some(status) = failed {
        return Err(ReplayError::ControllerFailed { status });
    }
    let answered: Vec<_> = answers
        .commands
        .into_iter()
        .zip(answers.diagnostics)
        .collect();
    for (k, (command, diagnostics)) in answered.iter().enumerate() {
        if command.tick != k as u64 || diagnostics.tick != k as u64 {
            return Err(ReplayError::Misanswered {
                tick: k as u64,
                command: command.tick,
                diagnostics: diagnostics.tick,
            });
        }
    }
    Ok(answered)
}

/// The recorder's part: its handshake and loop, the answers kept.
fn receive(p: &mut Process) -> Result<(Outcome, Answers)> {
    let mut answers = Answers::default();
    let outcome = match session::wait_for_topics(p)? {
        Some(topics) => {
            session::receive(p, topics, &mut Assembler::new(), &mut answers, None, |_| {})?
        }
        None => Outcome::Interrupted,
    };
    p.leave(heartbeat::FINISHED);
    Ok((outcome, answers))
}

/// Until `done`: raises `stop` when rig-controller has exited or Ctrl-C was pressed, so that
/// the plant's and the recorder's waits end.
fn watch(controller: &mut Children, stop: &AtomicBool, done: impl Fn() -> bool) {
    let interrupted = runtime::signals::stop_flag();
    while !done() {
        let _ = controller.poll();
        if controller.status(CONTROLLER).is_some() || interrupted.load(Ordering::Relaxed) {
            stop.store(true, Ordering::Relaxed);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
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

/// How long the controller may take to end after its last answer: its linger after the
/// plant's goodbye is 1 s ([`controller::process::LINGER_NS`]).
const ENDING_LIMIT: Duration = Duration::from_secs(10);

const CONTROLLER: &str = "rig-controller";
