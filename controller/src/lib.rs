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

use bus::cia402::{DriveState, controlword as cw};
use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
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
    /// Controlwords sent last, per axis.
    sent: [u16; 2],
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
            sent: [0; 2],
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
        let t = state.tick as f64 * self.period;
        let nominal = self.trajectory.at(t);
        let q = Vector2::from(state.q_measured);
        let qd = Vector2::from(state.qd_measured);
        let qdd_realised = if state.status & status::NO_ACCELERATION != 0 {
            let previous = self.previous_qd.unwrap_or(state.qd_measured);
            Vector2::from(state.qd_measured)
                .zip_map(&Vector2::from(previous), |a, b| (a - b) / self.period)
        } else {
            Vector2::from(state.qdd_measured)
        };
        self.previous_qd = Some(state.qd_measured);
        let q_nominal = Vector2::from(nominal.value);
        let qd_nominal = Vector2::from(nominal.rate);
        let qdd_nominal = Vector2::from(nominal.acceleration);
        let error = q - q_nominal;
        let error_rate = qd - qd_nominal;
        let input = LawInput {
            tick: state.tick,
            q,
            qd,
            qdd_realised,
            q_nominal,
            qd_nominal,
            qdd_nominal,
            error,
            error_rate,
            lambda: self.lambda,
            qdd_desired: desired_acceleration(self.lambda, &error, &error_rate, &qdd_nominal),
        };
        let mut diagnostics = DiagnosticsV2 {
            tick: state.tick,
            q_nominal: nominal.value,
            qd_nominal: nominal.rate,
            qdd_nominal: nominal.acceleration,
            qdd_desired: input.qdd_desired.into(),
            error: error.into(),
            law: self.spec.name as u32,
            ..DiagnosticsV2::ZERO
        };
        let mut controlword = [0u16; 2];
        for (axis, word) in controlword.iter_mut().enumerate() {
            *word = enable_step(state.drive(axis), self.sent[axis]);
        }
        self.sent = controlword;
        let enabled = (0..2).all(|a| state.drive(a) == Some(DriveState::OperationEnabled));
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
