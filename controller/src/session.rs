//! A controller's whole time on the bus, one call at a time: the start handshake with the
//! plant and the recorder, the answering loop ([`crate::process::Answering`]) and the goodbye.
//!
//! `rig-controller` runs it with its built-in law between [`Session::next`] and
//! [`Session::answer`]; the C API (`hilrig-ffi`) and the Python package run it with the user's
//! law there. Every wait takes an optional deadline, so that a caller can look at its own
//! signals (Python's Ctrl-C) between calls.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use bus::Role;
use bus::wire::{CommandV3, DiagnosticsV2, heartbeat};
use runtime::{Clock, MonotonicClock, Process, ProcessArgs, RuntimeError, Watch};
use scenario::Scenario;

use crate::process::{Answering, BusPorts, ControllerError, Next, Outcome};

// One per process, changed three times in its life: the size of the ports in it costs nothing,
// and boxing them would only add an indirection to every tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Phase {
    /// Waiting for both peers to beat with this scenario.
    Joining,
    /// Topics open and READY raised: waiting for the peers to subscribe.
    Connecting(BusPorts),
    Answering(BusPorts, Answering),
    /// Over: no more states.
    Over,
}

/// A controller on the bus (see the module's documentation).
#[derive(Debug)]
pub struct Session {
    process: Process,
    phase: Phase,
    clock: MonotonicClock,
    /// How the run ended, once it has.
    ended: Option<Ended>,
}

/// How a session ended, kept for [`Session::finish`].
#[derive(Debug)]
enum Ended {
    /// The loop ended with this outcome.
    Run(Outcome),
    /// Interrupted during the start handshake, which said goodbye already.
    BeforeStart,
    /// The start handshake failed: nothing to say goodbye to.
    Start(String),
    /// The loop failed.
    Failed { message: String, plant_lost: bool },
}

/// How a session ended, as [`Session::finish`] tells it.
#[derive(Debug, Clone, PartialEq)]
pub enum Finished {
    /// The run completed, or was stopped (`Interrupted`).
    Run(Outcome),
    /// Stopped before the run started.
    BeforeStart,
}

impl Session {
    /// Joins the bus as the controller of `args`' scenario and namespace: claims the role and
    /// starts beating. `stop` ends the session cleanly when raised.
    pub fn start(args: &ProcessArgs, stop: Arc<AtomicBool>) -> Result<Self, RuntimeError> {
        Ok(Self {
            process: args.start_with(Role::Controller, stop)?,
            phase: Phase::Joining,
            clock: MonotonicClock,
            ended: None,
        })
    }

    /// [`Session::start`] with the stop flag that Ctrl-C, SIGTERM and SIGHUP raise.
    pub fn start_with_signals(args: &ProcessArgs) -> Result<Self, RuntimeError> {
        Self::start(args, runtime::signals::stop_flag())
    }

    pub fn scenario(&self) -> &Scenario {
        &self.process.scenario
    }

    pub fn process(&self) -> &Process {
        &self.process
    }

    /// Asks the run to stop, as Ctrl-C does: the plant ends it at its next tick.
    pub fn request_stop(&self) {
        self.process.stop.store(true, Ordering::Relaxed);
    }

    /// The next state to answer, after the start handshake if it is not done; `Timeout` once
    /// the monotonic clock reaches `until_ns`. After `Done` or an error the session is over
    /// and [`Session::finish`] says how it ended.
    pub fn next(&mut self, until_ns: Option<u64>) -> Result<Next, ControllerError> {
        if let Phase::Over = self.phase {
            return Ok(Next::Done(Outcome::Interrupted { answered: 0 }));
        }
        let before_start = !matches!(self.phase, Phase::Answering(..));
        let result = self.advance(until_ns);
        match &result {
            Ok(Next::Done(_)) if before_start => self.ended = Some(Ended::BeforeStart),
            Ok(Next::Done(outcome)) => self.ended = Some(Ended::Run(*outcome)),
            Err(ControllerError::Start(e)) => self.ended = Some(Ended::Start(e.to_string())),
            Err(e) => self.ended = Some(Ended::failed(e)),
            _ => {}
        }
        if self.ended.is_some() {
            self.phase = Phase::Over;
        }
        result
    }

    fn advance(&mut self, until_ns: Option<u64>) -> Result<Next, ControllerError> {
        let p = &mut self.process;
        loop {
            match &mut self.phase {
                Phase::Joining => match p.wait_for_peers_until(|_| true, until_ns)? {
                    None => return Ok(Next::Timeout),
                    Some(false) => return Ok(Next::Done(Outcome::Interrupted { answered: 0 })),
                    Some(true) => {
                        let ports =
                            BusPorts::open(&p.node, &p.scenario, p.stop.clone(), p.peer_timeout)
                                .map_err(RuntimeError::from)?;
                        p.peers.raise(heartbeat::READY);
                        self.phase = Phase::Connecting(ports);
                    }
                },
                Phase::Connecting(ports) => {
                    match p.wait_for_peers_until(|_| ports.peers_ready(), until_ns)? {
                        None => return Ok(Next::Timeout),
                        Some(false) => {
                            return Ok(Next::Done(Outcome::Interrupted { answered: 0 }));
                        }
                        Some(true) => {
                            p.use_realtime_scheduling(p.scenario.realtime.controller_cpu);
                            let answering = Answering::new(&p.scenario, &p.peers, &self.clock);
                            let Phase::Connecting(ports) =
                                std::mem::replace(&mut self.phase, Phase::Over)
                            else {
                                unreachable!("matched above")
                            };
                            self.phase = Phase::Answering(ports, answering);
                        }
                    }
                }
                Phase::Answering(ports, answering) => {
                    let stop = p.stop.clone();
                    return answering.next(
                        ports,
                        &mut p.peers,
                        &mut self.clock,
                        &|| stop.load(Ordering::Relaxed),
                        until_ns,
                    );
                }
                Phase::Over => return Ok(Next::Done(Outcome::Interrupted { answered: 0 })),
            }
        }
    }

    /// Publishes the answer to the state [`Session::next`] returned last. `Some` once that
    /// was the final state: the session is over.
    pub fn answer(
        &mut self,
        command: CommandV3,
        diagnostics: DiagnosticsV2,
    ) -> Result<Option<Outcome>, ControllerError> {
        let Phase::Answering(ports, answering) = &mut self.phase else {
            return Err(ControllerError::NoState);
        };
        let stop = self.process.stop.clone();
        let result = answering.answer(
            command,
            diagnostics,
            ports,
            &mut self.process.peers,
            &mut self.clock,
            &|| stop.load(Ordering::Relaxed),
        );
        match &result {
            Ok(Some(outcome)) => self.ended = Some(Ended::Run(*outcome)),
            Err(e) => self.ended = Some(Ended::failed(e)),
            Ok(None) => {}
        }
        if self.ended.is_some() {
            self.phase = Phase::Over;
        }
        result
    }

    /// The state awaiting its answer, if any.
    pub fn pending(&self) -> Option<&bus::PlantStateV2> {
        match &self.phase {
            Phase::Answering(_, answering) => answering.pending(),
            _ => None,
        }
    }

    /// Leaves the bus: the last heartbeat says FINISHED after a clean end and ABORTED
    /// otherwise; a session closed while its run goes on asks the run to stop. The error
    /// names every peer lost, earliest first: the first is the cause.
    pub fn finish(mut self) -> Result<Finished, String> {
        let p = &mut self.process;
        let ended = match self.ended.take() {
            Some(Ended::BeforeStart) => return Ok(Finished::BeforeStart),
            Some(Ended::Start(e)) => return Err(e),
            Some(ended) => ended,
            None => {
                p.leave(heartbeat::STOP | heartbeat::FINISHED);
                return Ok(Finished::BeforeStart);
            }
        };
        let lost = p.peers.losses();
        let clean = matches!(
            ended,
            Ended::Run(Outcome::Completed { aborted: false, .. })
                | Ended::Run(Outcome::Interrupted { .. })
        );
        p.leave(if !clean || !lost.is_empty() {
            heartbeat::ABORTED
        } else {
            heartbeat::FINISHED
        });
        let lost: Vec<String> = lost.iter().map(|l| l.to_string()).collect();
        let lost = lost.join("; ");
        match ended {
            Ended::Failed {
                plant_lost: true, ..
            } if !lost.is_empty() => Err(format!("{lost}; no more states will come")),
            Ended::Failed { message, .. } if !lost.is_empty() => Err(format!("{lost}; {message}")),
            Ended::Failed { message, .. } => Err(message),
            _ if !lost.is_empty() => Err(lost),
            Ended::Run(Outcome::Completed { aborted: true, .. }) => {
                Err("rig-plant ended the run early: a peer was lost".into())
            }
            Ended::Run(outcome) => Ok(Finished::Run(outcome)),
            Ended::BeforeStart | Ended::Start(_) => unreachable!("returned above"),
        }
    }

    /// The monotonic clock the session runs on [ns].
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// Whether a peer is known lost.
    pub fn lost(&self, role: Role) -> bool {
        self.process.peers.is_lost(role)
    }
}

impl Ended {
    fn failed(e: &ControllerError) -> Self {
        Ended::Failed {
            message: e.to_string(),
            plant_lost: matches!(e, ControllerError::PlantLost(_)),
        }
    }
}
