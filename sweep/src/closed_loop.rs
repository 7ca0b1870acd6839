//! The rig's closed loop in one thread: [`plant::Machine`] and [`controller::Controller`] called
//! in the order the three processes run them in lockstep, without the bus.
//!
//! `plant::emulator::run` publishes state k (FINAL when k is the last tick or the state is not
//! finite), the controller answers it with command k, and the plant applies command k over
//! `[t_k, t_(k+1))` to make state k+1. Here the same calls happen in the same order on the same
//! values, so every state and command is bit for bit what a lockstep recording holds (a test in
//! `tests/tests/sweep.rs` runs both). Only the wall-clock fields of the wire samples
//! (`published_ns`, `scheduled_ns`, ...) stay zero; they are never part of a deterministic
//! channel.
//!
//! Pure: no I/O, no clock, and no allocation per tick (the plant and controller allocate once,
//! when they are built).

use bus::wire::{CommandV3, DiagnosticsV2, PlantStateV2, status};
use controller::Controller;
use plant::Machine;
use scenario::Scenario;

/// Whether the loop goes on after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// End the run after this tick (the plant does not integrate command k).
    Stop,
}

/// Sees every tick of a closed-loop run.
pub trait Observer {
    /// State k as the plant publishes it, and the controller's answer to it.
    fn observe(
        &mut self,
        state: &PlantStateV2,
        command: &CommandV3,
        diagnostics: &DiagnosticsV2,
    ) -> Flow;
}

/// How a closed-loop run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The final state of the scenario's duration was answered.
    Completed { last_tick: u64 },
    /// The plant faulted (a non-finite state): it ends the run with that state, as the rig does.
    Fault { last_tick: u64 },
    /// The observer stopped the run after this tick.
    Stopped { last_tick: u64 },
}

impl End {
    /// The tick of the last state observed.
    pub fn last_tick(self) -> u64 {
        match self {
            End::Completed { last_tick }
            | End::Fault { last_tick }
            | End::Stopped { last_tick } => last_tick,
        }
    }
}

/// Runs a validated scenario's closed loop, calling `observer` once per tick.
pub fn run(scenario: &Scenario, observer: &mut impl Observer) -> End {
    let mut plant = Machine::new(scenario);
    let mut controller = Controller::new(scenario);
    let last_tick = scenario.ticks();
    let mut state = plant.initial_state();
    loop {
        let k = state.tick;
        // The emulator's rule for its final state (lockstep: no stop request).
        let fault = state.status & status::FAULT != 0;
        if k >= last_tick || fault {
            state.status |= status::FINAL;
        }
        let (command, diagnostics) = controller.step(&state);
        let flow = observer.observe(&state, &command, &diagnostics);
        if state.is_final() {
            return if fault {
                End::Fault { last_tick: k }
            } else {
                End::Completed { last_tick: k }
            };
        }
        if flow == Flow::Stop {
            return End::Stopped { last_tick: k };
        }
        state = plant.cycle(Some(&command), None);
    }
}

/// An observer that keeps every sample: for comparisons with a recording, never for sweeps.
#[derive(Debug, Default, Clone)]
pub struct Trace {
    pub states: Vec<PlantStateV2>,
    pub commands: Vec<CommandV3>,
    pub diagnostics: Vec<DiagnosticsV2>,
}

impl Observer for Trace {
    fn observe(&mut self, s: &PlantStateV2, c: &CommandV3, d: &DiagnosticsV2) -> Flow {
        self.states.push(*s);
        self.commands.push(*c);
        self.diagnostics.push(*d);
        Flow::Continue
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::{Disturbance, LawName};

    fn scenario(law: LawName, ticks: u64) -> Scenario {
        let mut s = Scenario::default();
        s.controller.law = law;
        s.duration = ticks as f64 * s.period;
        s
    }

    /// Every state is answered, the last one is final, and state k+1 is the plant's step under
    /// command k: the order of the lockstep rig.
    #[test]
    fn states_and_commands_alternate_as_in_lockstep() {
        let s = scenario(LawName::Rfpt, 50);
        let mut trace = Trace::default();
        assert_eq!(run(&s, &mut trace), End::Completed { last_tick: 50 });
        assert_eq!(trace.states.len(), 51);
        assert!(trace.states[..50].iter().all(|s| !s.is_final()));
        assert!(trace.states[50].is_final());
        let mut plant = Machine::new(&s);
        plant.initial_state();
        for k in 0..50 {
            assert_eq!(trace.states[k].tick, k as u64);
            assert_eq!(trace.commands[k].tick, k as u64);
            let next = plant.cycle(Some(&trace.commands[k]), None);
            assert_eq!(next.q, trace.states[k + 1].q, "tick {}", k + 1);
            assert_eq!(next.applied_command, k as u64);
        }
    }

    /// A plant that becomes non-finite ends the run with that state, final and faulted, and the
    /// controller still answers it (as rig-controller answers every state).
    #[test]
    fn a_non_finite_plant_ends_the_run_like_the_emulator() {
        let mut s = scenario(LawName::Pd, 100);
        s.disturbance = Disturbance::NONE;
        s.plant.initial.q = [0.0, 1e200];
        let mut trace = Trace::default();
        let end = run(&s, &mut trace);
        let End::Fault { last_tick } = end else {
            panic!("{end:?}")
        };
        let last = trace.states.last().unwrap();
        assert_eq!(last.tick, last_tick);
        assert_ne!(last.status & (status::FAULT | status::FINAL), 0);
        assert_eq!(trace.commands.len(), trace.states.len());
    }

    #[test]
    fn an_observer_can_stop_the_run() {
        struct StopAt(u64);
        impl Observer for StopAt {
            fn observe(&mut self, s: &PlantStateV2, _: &CommandV3, _: &DiagnosticsV2) -> Flow {
                if s.tick == self.0 {
                    Flow::Stop
                } else {
                    Flow::Continue
                }
            }
        }
        let s = scenario(LawName::SlidingMode, 100);
        assert_eq!(run(&s, &mut StopAt(7)), End::Stopped { last_tick: 7 });
    }
}
