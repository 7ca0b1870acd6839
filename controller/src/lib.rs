//! The controller: nominal trajectory, the rough inverse model, the paper's four control laws
//! behind one trait with their registry ([`laws::LAWS`]), and the loop that answers the plant
//! ([`process`]).
//!
//! The laws and [`Controller::step`] are pure: no I/O, no clock, no allocation per tick; time
//! enters only as the tick number of the state being answered. Tests and replay call them
//! directly. The loop in [`process`] gets its clock and its transports from its caller.
//! This crate never links the plant emulator or the recorder: both sides take the model
//! equations from `model`.

pub mod laws;
pub mod process;

use bus::wire::{CommandV2, DiagnosticsV2, PlantStateV1};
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

/// One controller: trajectory, law, and the law's state across ticks.
#[derive(Debug)]
pub struct Controller {
    trajectory: Trajectory,
    lambda: f64,
    period: f64,
    spec: &'static LawSpec,
    law: Box<dyn ControlLaw>,
}

impl Controller {
    /// Builds the law the scenario names; the scenario has been validated.
    pub fn new(scenario: &Scenario) -> Self {
        let spec = laws::spec(scenario.controller.law);
        Self {
            trajectory: scenario.trajectory.clone(),
            lambda: scenario.controller.lambda,
            period: scenario.period,
            spec,
            law: (spec.build)(scenario),
        }
    }

    pub fn law(&self) -> LawName {
        self.spec.name
    }

    pub fn spec(&self) -> &'static LawSpec {
        self.spec
    }

    /// Answers state k with command k and the diagnostics of the computation.
    pub fn step(&mut self, state: &PlantStateV1) -> (CommandV2, DiagnosticsV2) {
        let t = state.tick as f64 * self.period;
        let nominal = self.trajectory.at(t);
        let q = Vector2::from(state.q);
        let qd = Vector2::from(state.qd);
        let q_nominal = Vector2::from(nominal.value);
        let qd_nominal = Vector2::from(nominal.rate);
        let qdd_nominal = Vector2::from(nominal.acceleration);
        let error = q - q_nominal;
        let error_rate = qd - qd_nominal;
        let input = LawInput {
            tick: state.tick,
            q,
            qd,
            qdd_realised: Vector2::from(state.qdd),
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
        let force = self
            .law
            .control(&input, &mut LawOutput::new(&mut diagnostics));
        (CommandV2::at(state.tick, force.into()), diagnostics)
    }
}
