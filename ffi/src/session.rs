//! The safe core both foreign interfaces share: a controller session whose law is the
//! caller's, over [`controller::session::Session`] (the start handshake, the answering loop,
//! liveness and stop, as `rig-controller` runs them) and [`controller::ExternalLaw`] (the
//! reference, the enable sequence and the diagnostics' common part).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use bus::wire::{LAW_VALUES, PlantStateV2};
use controller::process::ControllerError;
use controller::process::{Next, Outcome};
use controller::session::{Finished, Session as BusSession};
use controller::{ExternalLaw, Reference};
use nalgebra::Vector2;
use runtime::{ProcessArgs, RuntimeError};

/// How to open a session.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// The scenario file, the same the plant and the recorder run.
    pub config: PathBuf,
    /// The rig's namespace (`rig/<namespace>/...`).
    pub namespace: String,
    /// Names of the diagnostic values [`Session::send`] takes, in order: the value fields the
    /// scenario's law declares (the recording names them so), or none.
    pub diagnostics: Vec<String>,
    /// Give up if the peers have not appeared after this long (default: wait until stopped).
    pub start_timeout: Option<f64>,
    /// A peer silent this long is lost (default 3 s).
    pub peer_timeout: Option<f64>,
    /// Stop on Ctrl-C, SIGTERM and SIGHUP, which the library then blocks in the calling thread
    /// and reads itself; otherwise the caller stops the session with [`Session::request_stop`].
    pub handle_signals: bool,
}

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum FfiError {
    /// The scenario, the namespace, a timeout or the diagnostic names are not usable.
    #[error("{0}")]
    Invalid(String),
    /// A peer was lost: no more states will come.
    #[error("{0}")]
    LostPeer(String),
    /// The run failed otherwise.
    #[error("{0}")]
    Run(String),
}

/// What [`Session::wait`] returned with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The next state: answer it with [`Session::send`].
    State(PlantStateV2),
    /// No state within the timeout.
    Timeout,
    /// The run is over: its final state was answered, or it was stopped.
    Stop,
}

/// A controller session whose law is the caller's.
#[derive(Debug)]
pub struct Session {
    bus: Option<BusSession>,
    law: ExternalLaw,
    /// The number of diagnostic values each command carries.
    values: usize,
    stop: Arc<AtomicBool>,
    /// The run is over (final state answered, stopped, or failed).
    over: bool,
}

/// The names of the value fields `spec` declares, in order.
fn value_fields(spec: &controller::LawSpec) -> Vec<&'static str> {
    spec.diagnostics
        .iter()
        .filter(|f| !f.kind.is_empty())
        .map(|f| f.name)
        .collect()
}

impl Session {
    /// Joins the rig on `options.namespace` as its controller. The start handshake happens
    /// in the first [`Session::wait`] calls.
    pub fn open(options: &Options) -> Result<Self, FfiError> {
        let args = ProcessArgs {
            config: options.config.clone(),
            namespace: options.namespace.clone(),
            start_timeout: options.start_timeout,
            peer_timeout: options.peer_timeout,
        };
        let stop = if options.handle_signals {
            runtime::signals::stop_flag()
        } else {
            Arc::new(AtomicBool::new(false))
        };
        let bus = BusSession::start(&args, stop.clone()).map_err(|e| match e {
            RuntimeError::Bus(ref b) if !b.is_bad_input() => FfiError::Run(e.to_string()),
            e => FfiError::Invalid(e.to_string()),
        })?;
        let law = ExternalLaw::new(bus.scenario());
        let spec = controller::laws::spec(law.law());
        let declared = value_fields(spec);
        if !options.diagnostics.is_empty() && options.diagnostics != declared {
            return Err(FfiError::Invalid(format!(
                "diagnostic names {:?}: the scenario's law `{}` declares {:?}; the recording names the values by the law's declaration, so give those or none",
                options.diagnostics,
                spec.name.as_str(),
                declared
            )));
        }
        let values = if options.diagnostics.is_empty() {
            0
        } else {
            spec.values()
        };
        debug_assert!(values <= LAW_VALUES);
        Ok(Self {
            bus: Some(bus),
            law,
            values,
            stop,
            over: false,
        })
    }

    fn bus(&mut self) -> &mut BusSession {
        self.bus
            .as_mut()
            .unwrap_or_else(|| unreachable!("the bus session lives until close"))
    }

    /// The number of diagnostic values [`Session::send`] takes.
    pub fn diagnostic_values(&self) -> usize {
        self.values
    }

    /// Waits for the next state, at most `timeout` (`None`: until one comes or the run ends).
    pub fn wait(&mut self, timeout: Option<Duration>) -> Result<Event, FfiError> {
        if self.over {
            return Ok(Event::Stop);
        }
        if let Some(state) = self.bus().pending() {
            return Err(FfiError::Run(format!(
                "state {} has not been answered: send its command before waiting for the next",
                state.tick
            )));
        }
        let bus = self.bus();
        let until = timeout.map(|t| bus.now_ns().saturating_add(t.as_nanos() as u64));
        match bus.next(until) {
            Ok(Next::State(state)) => Ok(Event::State(state)),
            Ok(Next::Timeout) => Ok(Event::Timeout),
            Ok(Next::Done(_)) => {
                self.over = true;
                Ok(Event::Stop)
            }
            Err(e) => {
                self.over = true;
                Err(match e {
                    ControllerError::Start(e) => FfiError::Invalid(e.to_string()),
                    e @ (ControllerError::PlantLost(_)
                    | ControllerError::PlantGone { .. }
                    | ControllerError::RecorderStalled { .. }) => FfiError::LostPeer(e.to_string()),
                    e => FfiError::Run(e.to_string()),
                })
            }
        }
    }

    /// Answers the state [`Session::wait`] returned last: the force per axis (sent as zero
    /// until both drives are operation-enabled) and the declared diagnostic values.
    pub fn send(&mut self, force: [f64; 2], diagnostics: &[f64]) -> Result<(), FfiError> {
        if diagnostics.len() != self.values {
            return Err(FfiError::Invalid(format!(
                "{} diagnostic values given; the session was opened for {}",
                diagnostics.len(),
                self.values
            )));
        }
        let Some(state) = self.bus().pending().copied() else {
            return Err(FfiError::Run(
                "no state to answer: wait for the next state first".into(),
            ));
        };
        let (command, diagnostics) = self.law.answer(&state, force, diagnostics);
        match self.bus().answer(command, diagnostics) {
            Ok(None) => Ok(()),
            Ok(Some(_)) => {
                self.over = true;
                Ok(())
            }
            Err(e) => {
                self.over = true;
                Err(FfiError::LostPeer(e.to_string()))
            }
        }
    }

    /// The reference of `state`: the nominal trajectory at its tick, the tracking errors and
    /// the PD-type prescription `a_des`.
    pub fn reference(&self, state: &PlantStateV2) -> Reference {
        self.law.reference(state)
    }

    /// The scenario's `lambda` [1/s].
    pub fn lambda(&self) -> f64 {
        self.law.lambda()
    }

    /// The scenario's period [s].
    pub fn period(&self) -> f64 {
        self.bus.as_ref().map_or(0.0, |b| b.scenario().period)
    }

    /// The rough model's inverse dynamics `H^(q) q'' + C^(q, q') q' + g^(q)`, as the built-in
    /// laws compute it.
    pub fn inverse_dynamics(&self, q: [f64; 2], qd: [f64; 2], qdd: [f64; 2]) -> [f64; 2] {
        self.law
            .model()
            .inverse_dynamics(&Vector2::from(q), &Vector2::from(qd), &Vector2::from(qdd))
            .into()
    }

    /// The scenario's rough model.
    pub fn model(&self) -> model::WheelModel {
        *self.law.model()
    }

    /// Asks the run to stop, as Ctrl-C does: the plant ends it at its next tick, and
    /// [`Session::wait`] returns [`Event::Stop`] once it has.
    pub fn request_stop(&self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Ends the run as Ctrl-C does, for a caller whose law will not run again (Python's
    /// KeyboardInterrupt): asks the run to stop and answers every state that still comes,
    /// the final one included, with zero force, until the run is over.
    pub fn stop_and_drain(&mut self) -> Result<(), FfiError> {
        self.request_stop();
        let zeros = [0.0; LAW_VALUES];
        if self.bus().pending().is_some() {
            self.send([0.0; 2], &zeros[..self.values])?;
        }
        loop {
            match self.wait(None)? {
                Event::State(_) => self.send([0.0; 2], &zeros[..self.values])?,
                Event::Timeout => {}
                Event::Stop => return Ok(()),
            }
        }
    }

    /// Leaves the rig. Closed with a state unanswered, the session leaves without a goodbye,
    /// as a controller that crashed: the drives' watchdog faults them, as on a real bus.
    /// Closed while the run goes on otherwise, it asks the run to stop. The error names what
    /// ended the run early.
    pub fn close(mut self) -> Result<(), FfiError> {
        let Some(bus) = self.bus.take() else {
            return Ok(());
        };
        if bus.pending().is_some() {
            drop(bus);
            return Ok(());
        }
        match bus.finish() {
            Ok(Finished::Run(Outcome::Completed { .. } | Outcome::Interrupted { .. }))
            | Ok(Finished::BeforeStart) => Ok(()),
            Err(e) => Err(FfiError::Run(e)),
        }
    }
}
