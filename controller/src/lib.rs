//! The controller: nominal trajectory, the rough inverse model, the paper's four control laws
//! behind one trait with their registry ([`laws::LAWS`]), the CiA 402 enable sequence of the
//! two drives, and the loop that answers the plant ([`process`]).
//!
//! The laws and [`Controller::step`] are pure: no I/O, no clock, no allocation per tick; time
//! enters only as the tick number of the state being answered. Tests and replay call them
//! directly. The loop in [`process`] gets its clock and its transports from its caller.
//! This crate never links the plant emulator or the recorder: both sides take the model
//! equations from `model`.

pub mod laws;
pub mod process;
pub mod session;

use bus::cia402::{DriveState, controlword as cw};
use bus::wire::{CommandV3, DiagnosticsV2, LAW_VALUES, PlantStateV2, status};
use nalgebra::Vector2;
use scenario::{LawName, Scenario, Trajectory};

pub use laws::{ControlLaw, LawInput, LawOutput, LawSpec};

/// The PD-type kinematic prescription (paper section 4):
/// `a_des = q_nom'' - 2Λ (q' - q_nom') - Λ² (q - q_nom)`.
pub fn desired_acceleration(
    lambda: f64,
    error: &Vector2<f64>,
    error_rate: &Vector2<f64>,
    qdd_nominal: &Vector2<f64>,
) -> Vector2<f64> {
    qdd_nominal - 2.0 * lambda * error_rate - lambda * lambda * error
}

/// The controlword that moves a drive in `state` one step towards operation-enabled (the
/// enable sequence of CiA 402), given the controlword sent to it last.
///
/// Fault: a fault reset (rising edge of bit 7, so 0 in between); fault reaction: disable
/// voltage while it runs; switch-on-disabled: shutdown; ready-to-switch-on: switch on;
/// switched-on and operation-enabled: enable operation; quick stop: disable voltage.
pub fn enable_step(state: Option<DriveState>, last_sent: u16) -> u16 {
    match state {
        Some(DriveState::Fault) if last_sent & cw::FAULT_RESET == 0 => cw::FAULT_RESET_CMD,
        Some(DriveState::SwitchOnDisabled) => cw::SHUTDOWN,
        Some(DriveState::ReadyToSwitchOn) => cw::SWITCH_ON_CMD,
        Some(DriveState::SwitchedOn | DriveState::OperationEnabled) => cw::ENABLE_OPERATION_CMD,
        Some(DriveState::Fault | DriveState::FaultReactionActive | DriveState::QuickStopActive)
        | None => cw::DISABLE_VOLTAGE,
    }
}

/// The enable sequence of both drives, across ticks: the controlwords sent last.
#[derive(Debug, Clone, Copy, Default)]
pub struct Drives {
    sent: [u16; 2],
}

impl Drives {
    /// The controlwords that answer `state` ([`enable_step`] per axis), and whether both
    /// drives report operation-enabled, so that a force is applied.
    pub fn step(&mut self, state: &PlantStateV2) -> ([u16; 2], bool) {
        let mut controlword = [0u16; 2];
        for (axis, word) in controlword.iter_mut().enumerate() {
            *word = enable_step(state.drive(axis), self.sent[axis]);
        }
        self.sent = controlword;
        let enabled = (0..2).all(|a| state.drive(a) == Some(DriveState::OperationEnabled));
        (controlword, enabled)
    }
}

/// What every law starts from at state k: the nominal trajectory at `t_k`, the tracking errors
/// of the reported state and the PD-type prescription [`desired_acceleration`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub q_nominal: Vector2<f64>,
    pub qd_nominal: Vector2<f64>,
    pub qdd_nominal: Vector2<f64>,
    pub error: Vector2<f64>,
    pub error_rate: Vector2<f64>,
    pub qdd_desired: Vector2<f64>,
}

impl Reference {
    /// The reference for `state` (`t_k = tick * period`), from the reported position and velocity.
    pub fn at(trajectory: &Trajectory, lambda: f64, period: f64, state: &PlantStateV2) -> Self {
        let t = state.tick as f64 * period;
        let nominal = trajectory.at(t);
        let q_nominal = Vector2::from(nominal.value);
        let qd_nominal = Vector2::from(nominal.rate);
        let qdd_nominal = Vector2::from(nominal.acceleration);
        let error = Vector2::from(state.q_measured) - q_nominal;
        let error_rate = Vector2::from(state.qd_measured) - qd_nominal;
        Self {
            q_nominal,
            qd_nominal,
            qdd_nominal,
            error,
            error_rate,
            qdd_desired: desired_acceleration(lambda, &error, &error_rate, &qdd_nominal),
        }
    }

    /// The common part of the diagnostics of `tick`, written by `law`.
    pub fn diagnostics(&self, tick: u64, law: LawName) -> DiagnosticsV2 {
        DiagnosticsV2 {
            tick,
            q_nominal: self.q_nominal.into(),
            qd_nominal: self.qd_nominal.into(),
            qdd_nominal: self.qdd_nominal.into(),
            qdd_desired: self.qdd_desired.into(),
            error: self.error.into(),
            law: law as u32,
            ..DiagnosticsV2::ZERO
        }
    }
}

/// A controller whose law runs outside the rig (a C or Python program through `hilrig-ffi`):
/// the reference, the enable sequence and the diagnostics' common part are the rig's, only the
/// force and the law's own values are the caller's. Until both drives are operation-enabled the
/// force sent is zero, as [`Controller`] sends.
#[derive(Debug, Clone)]
pub struct ExternalLaw {
    trajectory: Trajectory,
    lambda: f64,
    period: f64,
    law: LawName,
    model: model::WheelModel,
    drives: Drives,
}

impl ExternalLaw {
    /// For a validated scenario; the diagnostics say they come from the scenario's law, so a
    /// recording names the values as that law declares them.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            trajectory: scenario.trajectory.clone(),
            lambda: scenario.controller.lambda,
            period: scenario.period,
            law: scenario.controller.law,
            model: model::WheelModel::new(scenario.controller.model),
            drives: Drives::default(),
        }
    }

    /// The reference of `state`.
    pub fn reference(&self, state: &PlantStateV2) -> Reference {
        Reference::at(&self.trajectory, self.lambda, self.period, state)
    }

    /// The scenario's rough model, as the built-in laws use it.
    pub fn model(&self) -> &model::WheelModel {
        &self.model
    }

    /// The scenario's `lambda` of the prescription [1/s].
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The law of the scenario, whose declaration names the law values.
    pub fn law(&self) -> LawName {
        self.law
    }

    /// Answers `state` with the caller's force and law values (at most [`LAW_VALUES`];
    /// the rest stay zero).
    pub fn answer(
        &mut self,
        state: &PlantStateV2,
        force: [f64; 2],
        values: &[f64],
    ) -> (CommandV3, DiagnosticsV2) {
        let mut diagnostics = self.reference(state).diagnostics(state.tick, self.law);
        let n = values.len().min(LAW_VALUES);
        diagnostics.law_values[..n].copy_from_slice(&values[..n]);
        let (controlword, enabled) = self.drives.step(state);
        let mut command = CommandV3::at(state.tick, if enabled { force } else { [0.0; 2] });
        command.controlword = controlword;
        (command, diagnostics)
    }
}

/// One controller: trajectory, law, and the law's state across ticks.
///
/// The law runs only while both drives report operation-enabled. Until then (the enable
/// sequence at start, or after a fault) the controller sends the enable sequence's
/// controlwords with zero force, and its diagnostics carry no law values. Each time the drives
/// become enabled again after a fault the law starts afresh from its initial estimates, so a
/// NaN a law produced does not stay in its state.
#[derive(Debug)]
pub struct Controller {
    scenario: Scenario,
    trajectory: Trajectory,
    lambda: f64,
    period: f64,
    spec: &'static LawSpec,
    law: Box<dyn ControlLaw>,
    /// The law has run since it was built.
    law_used: bool,
    /// The law ran at the previous tick.
    running: bool,
    drives: Drives,
    /// The previous reported velocity, for the acceleration estimate.
    previous_qd: Option<[f64; 2]>,
}

impl Controller {
    /// Builds the law the scenario names; the scenario has been validated.
    pub fn new(scenario: &Scenario) -> Self {
        let spec = laws::spec(scenario.controller.law);
        Self {
            scenario: scenario.clone(),
            trajectory: scenario.trajectory.clone(),
            lambda: scenario.controller.lambda,
            period: scenario.period,
            spec,
            law: (spec.build)(scenario),
            law_used: false,
            running: false,
            drives: Drives::default(),
            previous_qd: None,
        }
    }

    /// Whether the law ran at the last tick answered.
    pub fn running(&self) -> bool {
        self.running
    }

    pub fn law(&self) -> LawName {
        self.spec.name
    }

    pub fn spec(&self) -> &'static LawSpec {
        self.spec
    }

    /// Answers state k with command k and the diagnostics of the computation. The law sees
    /// what the drives report (`*_measured`); without a reported acceleration it gets the
    /// difference of two reported velocities over one period (0 at the first state).
    pub fn step(&mut self, state: &PlantStateV2) -> (CommandV3, DiagnosticsV2) {
        let reference = Reference::at(&self.trajectory, self.lambda, self.period, state);
        let qdd_realised = if state.status & status::NO_ACCELERATION != 0 {
            let previous = self.previous_qd.unwrap_or(state.qd_measured);
            Vector2::from(state.qd_measured)
                .zip_map(&Vector2::from(previous), |a, b| (a - b) / self.period)
        } else {
            Vector2::from(state.qdd_measured)
        };
        self.previous_qd = Some(state.qd_measured);
        let input = LawInput {
            tick: state.tick,
            q: Vector2::from(state.q_measured),
            qd: Vector2::from(state.qd_measured),
            qdd_realised,
            q_nominal: reference.q_nominal,
            qd_nominal: reference.qd_nominal,
            qdd_nominal: reference.qdd_nominal,
            error: reference.error,
            error_rate: reference.error_rate,
            lambda: self.lambda,
            qdd_desired: reference.qdd_desired,
        };
        let mut diagnostics = reference.diagnostics(state.tick, self.spec.name);
        let (controlword, enabled) = self.drives.step(state);
        let force = if enabled {
            if !self.running && self.law_used {
                // Enabled again after a fault: the law starts afresh (allocates, once).
                self.law = (self.spec.build)(&self.scenario);
            }
            self.law_used = true;
            self.law
                .control(&input, &mut LawOutput::new(&mut diagnostics))
                .into()
        } else {
            [0.0; 2]
        };
        self.running = enabled;
        let mut command = CommandV3::at(state.tick, force);
        command.controlword = controlword;
        (command, diagnostics)
    }
}
