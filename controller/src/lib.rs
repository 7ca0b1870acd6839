//! The controller: nominal trajectory, the rough inverse model, and the paper's four control
//! laws behind one trait.
//!
//! Pure: no I/O, no wall clock, no allocation per tick. Time enters only as the tick number of
//! the state being answered. The `rig-controller` process owns the bus; tests and replay call
//! [`Controller::step`] directly.

pub mod laws;

use bus::scenario::{LawName, Scenario, Trajectory};
use bus::wire::{CommandV1, DiagnosticsV1, PlantStateV1};
use nalgebra::Vector2;
use plant::WheelModel;

pub use laws::{ControlLaw, LawInput};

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

/// One controller: trajectory, rough model, law, and the law's state across ticks.
#[derive(Debug)]
pub struct Controller {
    trajectory: Trajectory,
    lambda: f64,
    period: f64,
    law: Box<dyn ControlLaw>,
}

impl Controller {
    /// Builds the law the scenario names; the scenario has been validated.
    pub fn new(scenario: &Scenario) -> Self {
        let c = &scenario.controller;
        let rough = WheelModel::new(c.model);
        let exact = WheelModel::new(scenario.plant.parameters);
        let law: Box<dyn ControlLaw> = match c.law {
            LawName::Pd => Box::new(laws::Pd::new(rough)),
            LawName::SlidingMode => Box::new(laws::SlidingMode::new(rough, c.sliding_mode)),
            LawName::SlotineLi => Box::new(laws::SlotineLi::new(
                &c.model,
                exact,
                c.slotine_li,
                scenario.period,
            )),
            LawName::Rfpt => Box::new(laws::Rfpt::new(rough, c.rfpt)),
            LawName::RfptNorm => Box::new(laws::RfptNorm::new(rough, c.rfpt)),
        };
        Self {
            trajectory: scenario.trajectory.clone(),
            lambda: c.lambda,
            period: scenario.period,
            law,
        }
    }

    pub fn law(&self) -> LawName {
        self.law.name()
    }

    /// Answers state k with command k and the diagnostics of the computation.
    pub fn step(&mut self, state: &PlantStateV1) -> (CommandV1, DiagnosticsV1) {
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
        let mut diagnostics = DiagnosticsV1 {
            tick: state.tick,
            q_nominal: nominal.value,
            qd_nominal: nominal.rate,
            qdd_nominal: nominal.acceleration,
            qdd_desired: input.qdd_desired.into(),
            law: self.law.name() as u32,
            ..DiagnosticsV1::ZERO
        };
        let force = self.law.control(&input, &mut diagnostics);
        let command = CommandV1 {
            tick: state.tick,
            force: force.into(),
            state_received_ns: 0,
            published_ns: 0,
            controlword: 0,
            reserved: [0; 3],
        };
        (command, diagnostics)
    }
}
