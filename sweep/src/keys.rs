//! The parameters a sweep can vary: one table ([`AXIS_KEYS`]) that the sweep file's parser,
//! the cells, the CSV header and the documentation all read.
//!
//! Most keys are scenario keys and set that number. Three are derived, because what a control
//! engineer varies is not a number of the file: `initial-error[i]` is the plant's initial
//! offset from the nominal trajectory, `disturbance.scale` multiplies the base scenario's
//! disturbance, and `controller.model.scale` multiplies the rough model's inertia, mass and
//! stiffness.

use scenario::{LawName, Scenario};

/// One parameter a sweep axis can vary.
#[derive(Debug)]
pub struct AxisKey {
    /// The key as a sweep file writes it.
    pub name: &'static str,
    /// Its unit, as the CSV and the figures print it.
    pub unit: &'static str,
    /// What the value sets.
    pub description: &'static str,
    /// The laws it affects; `None`: every law.
    pub laws: Option<&'static [LawName]>,
    /// Sets the value on a cell's scenario, a copy of the base scenario.
    pub apply: fn(&mut Scenario, f64),
    /// What the base scenario must have for the key to mean something, checked when the sweep
    /// loads; `None` when it does.
    pub requires: fn(&Scenario) -> Option<&'static str>,
}

const RFPT: &[LawName] = &[LawName::Rfpt, LawName::RfptNorm];

fn always(_: &Scenario) -> Option<&'static str> {
    None
}

/// Every key an axis may name, in the order the documentation lists them.
pub const AXIS_KEYS: &[AxisKey] = &[
    AxisKey {
        name: "initial-error[0]",
        unit: "rad",
        description: "Initial tracking error of the wheel, e1(0) = q1(0) - q1_nominal(0): sets `plant.initial.q[0]` to the nominal trajectory's value at t = 0 plus this.",
        laws: None,
        apply: |s, x| s.plant.initial.q[0] = s.trajectory.at(0.0).value[0] + x,
        requires: always,
    },
    AxisKey {
        name: "initial-error[1]",
        unit: "m",
        description: "Initial tracking error of the mass on the spoke, e2(0) = q2(0) - q2_nominal(0): sets `plant.initial.q[1]` to the nominal value at t = 0 plus this.",
        laws: None,
        apply: |s, x| s.plant.initial.q[1] = s.trajectory.at(0.0).value[1] + x,
        requires: always,
    },
    AxisKey {
        name: "plant.initial.q[0]",
        unit: "rad",
        description: "The plant's initial wheel angle q1(0).",
        laws: None,
        apply: |s, x| s.plant.initial.q[0] = x,
        requires: always,
    },
    AxisKey {
        name: "plant.initial.q[1]",
        unit: "m",
        description: "The plant's initial radial position q2(0).",
        laws: None,
        apply: |s, x| s.plant.initial.q[1] = x,
        requires: always,
    },
    AxisKey {
        name: "plant.initial.qd[0]",
        unit: "rad/s",
        description: "The plant's initial wheel rate q1'(0).",
        laws: None,
        apply: |s, x| s.plant.initial.qd[0] = x,
        requires: always,
    },
    AxisKey {
        name: "plant.initial.qd[1]",
        unit: "m/s",
        description: "The plant's initial radial rate q2'(0).",
        laws: None,
        apply: |s, x| s.plant.initial.qd[1] = x,
        requires: always,
    },
    AxisKey {
        name: "disturbance.scale",
        unit: "1",
        description: "Factor on the base scenario's disturbance: its `offset` and every sine's `amplitude` (0: undisturbed, 1: the base's disturbance).",
        laws: None,
        apply: |s, x| {
            let d = &mut s.disturbance;
            d.offset = d.offset.map(|a| a * x);
            for sine in &mut d.sines {
                sine.amplitude = sine.amplitude.map(|a| a * x);
            }
        },
        requires: |s| {
            s.disturbance.is_none().then_some(
                "the base scenario has no disturbance to scale (`disturbance.kind = \"none\"`)",
            )
        },
    },
    AxisKey {
        name: "controller.model.scale",
        unit: "1",
        description: "Factor on the rough model's inertia Θ^, mass m^ and spring stiffness k^ (its rest length and gravity are kept): f' = H⁻¹ H^ grows with it, and at 10 the paper's rough model has the exact Θ, m and k.",
        laws: None,
        apply: |s, x| {
            let m = &mut s.controller.model;
            m.inertia *= x;
            m.mass *= x;
            m.spring_stiffness *= x;
        },
        requires: always,
    },
    AxisKey {
        name: "controller.lambda",
        unit: "1/s",
        description: "Λ of the error relaxation, for every law.",
        laws: None,
        apply: |s, x| s.controller.lambda = x,
        requires: always,
    },
    AxisKey {
        name: "controller.sliding-mode.width",
        unit: "rad/s, m/s",
        description: "VS/SM: the width w of the smoothed sign tanh(S/w).",
        laws: Some(&[LawName::SlidingMode]),
        apply: |s, x| s.controller.sliding_mode.width = x,
        requires: always,
    },
    AxisKey {
        name: "controller.sliding-mode.gain",
        unit: "rad/s², m/s²",
        description: "VS/SM: the relaxation gain K of S' = -K tanh(S/w).",
        laws: Some(&[LawName::SlidingMode]),
        apply: |s, x| s.controller.sliding_mode.gain = x,
        requires: always,
    },
    AxisKey {
        name: "controller.slotine-li.gamma",
        unit: "1",
        description: "Slotine-Li: Γ of the Lyapunov function (Γ = gamma I; the adaptation gain is Γ⁻¹).",
        laws: Some(&[LawName::SlotineLi]),
        apply: |s, x| s.controller.slotine_li.gamma = x,
        requires: always,
    },
    AxisKey {
        name: "controller.slotine-li.kd",
        unit: "N m s, N s/m",
        description: "Slotine-Li: the damping gain K_D on the sliding surface.",
        laws: Some(&[LawName::SlotineLi]),
        apply: |s, x| s.controller.slotine_li.kd = x,
        requires: always,
    },
    AxisKey {
        name: "controller.rfpt.a",
        unit: "s²/rad, s²/m",
        description: "RFPT (both variants): A, which scales the response error inside tanh.",
        laws: Some(RFPT),
        apply: |s, x| s.controller.rfpt.a = x,
        requires: always,
    },
    AxisKey {
        name: "controller.rfpt.b",
        unit: "1",
        description: "RFPT (both variants): B, the size of the deformation.",
        laws: Some(RFPT),
        apply: |s, x| s.controller.rfpt.b = x,
        requires: always,
    },
    AxisKey {
        name: "controller.rfpt.k",
        unit: "rad/s², m/s²",
        description: "RFPT (both variants): K; the false fixed point sits at r = -K.",
        laws: Some(RFPT),
        apply: |s, x| s.controller.rfpt.k = x,
        requires: always,
    },
    AxisKey {
        name: "period",
        unit: "s",
        description: "The tick period; the cell keeps the sweep's duration, so it runs duration / period ticks.",
        laws: None,
        apply: |s, x| s.period = x,
        requires: always,
    },
];

/// The table entry of `name`.
pub fn axis_key(name: &str) -> Option<&'static AxisKey> {
    AXIS_KEYS.iter().find(|k| k.name == name)
}

impl AxisKey {
    /// Whether varying this key changes anything for `law`.
    pub fn affects(&self, law: LawName) -> bool {
        self.laws.is_none_or(|laws| laws.contains(&law))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each key changes the scenario, and only by what it says.
    #[test]
    fn every_key_changes_the_scenario() {
        for key in AXIS_KEYS {
            assert_eq!(axis_key(key.name).map(|k| k.name), Some(key.name));
            let base = Scenario::default();
            let mut s = base.clone();
            (key.apply)(&mut s, 0.123);
            assert_ne!(s, base, "{}", key.name);
            assert!(!key.description.is_empty());
        }
        let mut s = Scenario::default();
        (axis_key("initial-error[1]").unwrap().apply)(&mut s, 0.25);
        assert_eq!(s.plant.initial.q[1], 1.25, "the nominal q2(0) is 1 m");
        let mut s = Scenario::default();
        (axis_key("disturbance.scale").unwrap().apply)(&mut s, 2.0);
        assert_eq!(s.disturbance.sines[0].amplitude, [200.0, 60.0]);
        let mut s = Scenario::default();
        (axis_key("controller.model.scale").unwrap().apply)(&mut s, 10.0);
        let m = s.controller.model;
        assert_eq!((m.inertia, m.mass, m.spring_stiffness), (50.0, 5.0, 50.0));
        assert_eq!((m.spring_rest_length, m.gravity), (0.8, 1.0));
    }
}
