//! The plant emulator: a wheel with a mass on a spoke held by a spring, in a vertical plane,
//! integrated from the model equations of `model` with the exact parameters, driven by one
//! emulated CiA 402 drive per axis ([`drive`]) and observed through the drive's sensors
//! ([`sensors`]); and the tick loop that makes it the rig's clock ([`emulator`]).
//!
//! [`Plant`] (the mechanics) and [`Machine`] (mechanics, drives and sensors, one bus cycle at a
//! time) are pure: no I/O, no clock, no allocation per tick; tests and replay call them
//! directly. The loop in [`emulator`] gets its clock and its transports from its caller.
//! This crate never links the controller or the recorder.

pub mod drive;
pub mod emulator;
pub mod sensors;

use bus::wire::{CommandV3, NO_COMMAND, PlantStateV2, status};
use nalgebra::Vector2;
use scenario::{Disturbance, Integrator, Scenario};

pub use model::WheelModel;

/// The plant: model, integrator, disturbance and the current state.
#[derive(Debug, Clone)]
pub struct Plant {
    model: WheelModel,
    integrator: Integrator,
    force_limit: Option<[f64; 2]>,
    disturbance: Disturbance,
    period: f64,
    tick: u64,
    q: Vector2<f64>,
    qd: Vector2<f64>,
}

/// What one tick of integration did, for the next published state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Acceleration realised over the tick (the increment of `qd` divided by the period).
    pub qdd: [f64; 2],
    /// Force applied after saturation.
    pub force: [f64; 2],
    pub disturbance: [f64; 2],
    pub saturated: bool,
}

impl Plant {
    pub fn new(scenario: &Scenario) -> Self {
        let init = scenario.plant.initial;
        Self {
            model: WheelModel::new(scenario.plant.parameters),
            integrator: scenario.plant.integrator,
            force_limit: scenario.plant.force_limit,
            disturbance: scenario.disturbance.clone(),
            period: scenario.period,
            tick: 0,
            q: Vector2::from(init.q),
            qd: Vector2::from(init.qd),
        }
    }

    pub fn model(&self) -> &WheelModel {
        &self.model
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn q(&self) -> [f64; 2] {
        self.q.into()
    }

    pub fn qd(&self) -> [f64; 2] {
        self.qd.into()
    }

    /// Total mechanical energy of the current state [J].
    pub fn energy(&self) -> f64 {
        self.model.energy(&self.q, &self.qd)
    }

    /// The disturbance the plant will apply over the tick starting now.
    pub fn disturbance_now(&self) -> [f64; 2] {
        self.disturbance.at(self.tick as f64 * self.period)
    }

    /// Applies `force` over `[t_k, t_(k+1))` with the disturbance of `t_k` and advances to
    /// tick k+1. Force and disturbance are held constant over the tick (zero-order hold).
    pub fn step(&mut self, force: [f64; 2]) -> Step {
        let disturbance = self.disturbance_now();
        self.step_with(force, disturbance)
    }

    /// Like [`Plant::step`] but with a given disturbance (replay of a recording).
    pub fn step_with(&mut self, force: [f64; 2], disturbance: [f64; 2]) -> Step {
        let (force, saturated) = self.saturate(force);
        let total = Vector2::from(force) + Vector2::from(disturbance);
        let h = self.period;
        let acc = |q: &Vector2<f64>, qd: &Vector2<f64>| self.model.acceleration(q, qd, &total);
        let qdd = match self.integrator {
            Integrator::Euler => {
                // Both updates use the state at the start of the step, as in the paper.
                let a = acc(&self.q, &self.qd);
                self.q += h * self.qd;
                self.qd += h * a;
                a
            }
            Integrator::Rk4 => {
                let (q0, v0) = (self.q, self.qd);
                let a1 = acc(&q0, &v0);
                let (q2, v2) = (q0 + 0.5 * h * v0, v0 + 0.5 * h * a1);
                let a2 = acc(&q2, &v2);
                let (q3, v3) = (q0 + 0.5 * h * v2, v0 + 0.5 * h * a2);
                let a3 = acc(&q3, &v3);
                let (q4, v4) = (q0 + h * v3, v0 + h * a3);
                let a4 = acc(&q4, &v4);
                let a = (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0;
                self.q = q0 + h / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4);
                self.qd = v0 + h * a;
                a
            }
        };
        self.tick += 1;
        Step {
            qdd: qdd.into(),
            force,
            disturbance,
            saturated,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.qd.iter()).all(|x| x.is_finite())
    }

    /// Applies a force the drives already limited (no saturation here) and advances a tick.
    pub fn step_applied(&mut self, force: [f64; 2], disturbance: [f64; 2]) -> Step {
        let limit = self.force_limit.take();
        let step = self.step_with(force, disturbance);
        self.force_limit = limit;
        step
    }

    fn saturate(&self, force: [f64; 2]) -> ([f64; 2], bool) {
        let Some(limit) = self.force_limit else {
            return (force, false);
        };
        let mut out = force;
        let mut saturated = false;
        for i in 0..2 {
            out[i] = force[i].clamp(-limit[i], limit[i]);
            saturated |= out[i] != force[i];
        }
        (out, saturated)
    }
}

/// The machine on the bus: the mechanics, their two drives and the drives' sensors, one bus
/// cycle at a time. This is what the plant process runs and what plant replay re-runs.
#[derive(Debug, Clone)]
pub struct Machine {
    plant: Plant,
    drives: drive::Drives,
    sensors: sensors::Sensors,
    /// Tick of the last command received (held while commands miss).
    held: u64,
    /// Cycles without a command so far.
    missed: u64,
}

impl Machine {
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            plant: Plant::new(scenario),
            drives: drive::Drives::new(scenario),
            sensors: sensors::Sensors::new(&scenario.sensors, scenario.period),
            held: NO_COMMAND,
            missed: 0,
        }
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    pub fn drives(&self) -> &drive::Drives {
        &self.drives
    }

    /// The state at tick 0: nothing has been applied yet. Call once, before the first cycle.
    pub fn initial_state(&mut self) -> PlantStateV2 {
        let mut state = PlantStateV2 {
            tick: self.plant.tick(),
            q: self.plant.q(),
            qd: self.plant.qd(),
            ..PlantStateV2::ZERO
        };
        self.observe(&mut state);
        state
    }

    /// One cycle over `[t_k, t_(k+1))`: `command` is the command received for it (`None`: it
    /// missed its deadline, the drives hold the last one); the disturbance is the scenario's,
    /// or `disturbance` (replay). Returns state k+1 without the bus's timestamps and late count.
    pub fn cycle(
        &mut self,
        command: Option<&CommandV3>,
        disturbance: Option<[f64; 2]>,
    ) -> PlantStateV2 {
        let mut flags = 0;
        match command {
            Some(c) => self.held = c.tick,
            None => {
                self.missed += 1;
                flags |= status::HELD;
            }
        }
        let applied = self
            .drives
            .cycle(command.map(|c| (c.controlword, c.force)), self.plant.qd());
        let disturbance = disturbance.unwrap_or_else(|| self.plant.disturbance_now());
        let step = self.plant.step_applied(applied.force, disturbance);
        if applied.saturated {
            flags |= status::SATURATED;
        }
        if !self.plant.is_finite() {
            flags |= status::FAULT;
        }
        let mut state = PlantStateV2 {
            tick: self.plant.tick(),
            q: self.plant.q(),
            qd: self.plant.qd(),
            qdd: step.qdd,
            force: step.force,
            disturbance: step.disturbance,
            applied_command: self.held,
            missed_commands: self.missed,
            status: flags,
            ..PlantStateV2::ZERO
        };
        self.observe(&mut state);
        state
    }

    /// The drive words and what the sensors report, into `state`.
    fn observe(&mut self, state: &mut PlantStateV2) {
        let m = self.sensors.measure(state.q, state.qd, state.qdd);
        state.q_measured = m.q;
        state.qd_measured = m.qd;
        state.qdd_measured = m.qdd;
        if !self.sensors.reports_acceleration() {
            state.status |= status::NO_ACCELERATION;
        }
        state.watchdog = self.drives.missed();
        state.statusword = self.drives.statuswords();
        state.error_code = self.drives.error_codes();
        let s = self.drives.states();
        state.drive_state = [s[0] as u8, s[1] as u8];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::InitialState;

    fn scenario(integrator: Integrator) -> Scenario {
        let mut s = Scenario::default();
        s.plant.integrator = integrator;
        s.disturbance = Disturbance::NONE;
        s.plant.initial = InitialState {
            q: [0.3, 1.2],
            qd: [0.5, 0.1],
        };
        s
    }

    /// Unforced, undisturbed, the system is conservative: RK4 at 1 ms keeps the energy to
    /// 1e-6 of its scale over 10 s (the local error is O(h⁵)).
    #[test]
    fn rk4_conserves_energy() {
        let mut p = Plant::new(&scenario(Integrator::Rk4));
        let e0 = p.energy();
        let mut scale = e0.abs();
        let mut worst = 0.0f64;
        for _ in 0..10_000 {
            p.step([0.0, 0.0]);
            let (t, v) = p.model().energy_parts(&p.q.clone(), &p.qd.clone());
            scale = scale.max(t.abs() + v.abs());
            worst = worst.max((p.energy() - e0).abs());
        }
        assert!(scale > 1.0, "the test must move the plant: scale {scale}");
        assert!(worst / scale < 1e-6, "energy drift {worst} J of {scale} J");
    }

    /// Explicit Euler is not conservative: it must visibly drift, or the test above proves nothing
    /// about the integrator choice.
    #[test]
    fn euler_drifts_more_than_rk4() {
        let drift = |i| {
            let mut p = Plant::new(&scenario(i));
            let e0 = p.energy();
            for _ in 0..10_000 {
                p.step([0.0, 0.0]);
            }
            (p.energy() - e0).abs()
        };
        assert!(drift(Integrator::Euler) > 100.0 * drift(Integrator::Rk4));
    }

    #[test]
    fn euler_step_is_the_papers() {
        let mut p = Plant::new(&scenario(Integrator::Euler));
        let (q0, qd0) = (p.q, p.qd);
        let a = p.model().acceleration(&q0, &qd0, &Vector2::new(3.0, -2.0));
        let s = p.step([3.0, -2.0]);
        assert_eq!(p.q, q0 + 1e-3 * qd0);
        assert_eq!(p.qd, qd0 + 1e-3 * a);
        assert_eq!(s.qdd, <[f64; 2]>::from(a));
    }

    #[test]
    fn force_limit_saturates_and_flags() {
        let mut s = scenario(Integrator::Euler);
        s.plant.force_limit = Some([10.0, 5.0]);
        let mut p = Plant::new(&s);
        let step = p.step([100.0, -1.0]);
        assert_eq!(step.force, [10.0, -1.0]);
        assert!(step.saturated);
        let mut m = Machine::new(&s);
        m.initial_state();
        let state = m.cycle(Some(&CommandV3::enabled(0, [100.0, -1.0])), None);
        assert_eq!(state.force, [10.0, -1.0]);
        assert_ne!(state.status & status::SATURATED, 0);
    }

    /// The machine with ideal sensors and enabled drives is the bare plant, bit for bit, and
    /// reports what it measured as the true state.
    #[test]
    fn the_machine_with_defaults_is_the_plant() {
        let s = scenario(Integrator::Rk4);
        let (mut m, mut p) = (Machine::new(&s), Plant::new(&s));
        let s0 = m.initial_state();
        assert_eq!((s0.q_measured, s0.qd_measured), (s0.q, s0.qd));
        for k in 0..100u64 {
            let f = [k as f64, -(k as f64) / 3.0];
            let state = m.cycle(Some(&CommandV3::enabled(k, f)), None);
            let step = p.step(f);
            assert_eq!((state.q, state.qd, state.qdd), (p.q(), p.qd(), step.qdd));
            assert_eq!((state.q_measured, state.qd_measured), (state.q, state.qd));
            assert_eq!(state.qdd_measured, state.qdd);
            assert_eq!(state.applied_command, k);
            assert_eq!(
                state.drive(0),
                Some(bus::cia402::DriveState::OperationEnabled)
            );
        }
    }

    #[test]
    fn disturbance_is_the_configured_one() {
        let mut s = Scenario::default();
        s.plant.integrator = Integrator::Euler;
        let mut p = Plant::new(&s);
        for _ in 0..500 {
            p.step([0.0; 2]);
        }
        let d = p.step([0.0; 2]).disturbance;
        let t: f64 = 0.5;
        assert!((d[0] - 100.0 * (2.0 * t).sin()).abs() < 1e-9);
        assert!((d[1] - 30.0 * (3.0 * t).cos()).abs() < 1e-9);
    }
}
