//! The control laws and their registry.
//!
//! Each law is a pure state machine: [`ControlLaw::control`] is called once per tick with the
//! observed state and returns the generalised force; adaptive laws keep their estimates in
//! `self`. Each law also declares what it reports ([`LawSpec::diagnostics`]): the recorder
//! builds the law's diagnostics records and their schema from that declaration, and the report
//! its figures.
//!
//! How to add a law (the registry test below fails until all of it is done):
//! * **without gains of its own** (it reads Λ and the rough model only), 3 files:
//!   1. its file here: the law (`impl ControlLaw`) and its `SPEC` (name, build, diagnostics);
//!   2. this file: its `mod` line and one line in [`LAWS`];
//!   3. `scenario/src/controller.rs`, the law table of the scenario: a [`LawName`] variant
//!      (with its doc comment: the documentation of `controller.law`), its line in
//!      `LawName::ALL` and its key in `LawName::as_str`.
//! * **with gains**, a 4th file and more in the 3rd: in `scenario/src/controller.rs` its gains
//!   table (a struct whose doc comments document its keys), a field of `ControllerConfig` and
//!   its default; in `scenario/src/validate.rs` the gains' checks (`check_controller`).
//!
//! Then generate the rest: the documentation (`HILRIG_BLESS=1 cargo test -p hilrig-tests
//! --test configs`: `configs/README.md`, `configs/sweeps/README.md`) and the new law's two
//! goldens (`tests/golden/regenerate.sh --new-law NAME` writes its undisturbed and disturbed
//! scenarios from the `pd` pair and records them; `goldens_are_complete_current_and_small` in
//! `tests/tests/replay.rs` fails until they exist). Every test then passes.

mod pd;
mod rfpt;
mod sliding_mode;
mod slotine_li;

pub use pd::Pd;
pub use rfpt::{Rfpt, RfptNorm, contraction_factor, deformed_acceleration};
pub use sliding_mode::{SlidingMode, sliding_surface};
pub use slotine_li::SlotineLi;

/// The flag bits of both RFPT variants.
pub mod rfpt_flags {
    pub use super::rfpt::{BASIN_LEFT, STARTUP};
}

use bus::wire::{DiagnosticsV2, LAW_VALUES};
use nalgebra::Vector2;
use scenario::{LawName, Scenario};

/// Every law the controller can run: one line each.
pub const LAWS: &[&LawSpec] = &[
    &pd::SPEC,
    &sliding_mode::SPEC,
    &slotine_li::SPEC,
    &rfpt::SPEC,
    &rfpt::NORM_SPEC,
];

/// The registry entry of the law called `name`.
pub fn spec(name: LawName) -> &'static LawSpec {
    LAWS.iter()
        .copied()
        .find(|s| s.name == name)
        .unwrap_or_else(|| unreachable!("every law name has a registry entry (tested)"))
}

/// The registry entry of the law whose id is on the wire.
pub fn spec_by_id(id: u32) -> Option<&'static LawSpec> {
    LAWS.iter().copied().find(|s| s.name as u32 == id)
}

/// A law: its name, how to build it, and what it reports.
#[derive(Debug)]
pub struct LawSpec {
    pub name: LawName,
    /// Builds the law for a validated scenario.
    pub build: fn(&Scenario) -> Box<dyn ControlLaw>,
    /// The law's own diagnostic values, in the order it writes them.
    pub diagnostics: &'static [Field],
}

impl LawSpec {
    /// Slots of `law_values` each value field occupies, in order: `(field, first slot)`.
    pub fn slots(&self) -> impl Iterator<Item = (&'static Field, usize)> {
        let mut next = 0;
        self.diagnostics.iter().map(move |f| {
            let at = next;
            next += f.kind.len();
            (f, at)
        })
    }

    /// Slots used by all value fields.
    pub fn values(&self) -> usize {
        self.diagnostics.iter().map(|f| f.kind.len()).sum()
    }
}

/// One diagnostic a law reports.
#[derive(Debug)]
pub struct Field {
    /// The record's field name, in the paper's words (`sliding_surface`, `parameter_estimate`).
    pub name: &'static str,
    pub kind: FieldKind,
    /// What it is, with its unit in brackets.
    pub description: &'static str,
    /// Names of its components for a legend, with units (empty: `axis 1`, `axis 2` or `[i]`).
    pub components: &'static [&'static str],
    /// How the report draws it.
    pub plot: Plot,
}

/// The shape of a diagnostic value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// One value per axis, `[axis 1, axis 2]`.
    PerAxis,
    /// A vector of this many values.
    Vector(usize),
    /// One number.
    Scalar,
    /// A yes/no fact: this bit of `flags`.
    Flag(u32),
}

impl FieldKind {
    /// Slots of `law_values` it takes (flags take none).
    pub const fn len(self) -> usize {
        match self {
            FieldKind::PerAxis => 2,
            FieldKind::Vector(n) => n,
            FieldKind::Scalar => 1,
            FieldKind::Flag(_) => 0,
        }
    }

    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }
}

/// How the report draws a diagnostic.
#[derive(Debug, Clone, Copy)]
pub struct Plot {
    /// A panel of the values over time.
    pub series: bool,
    /// Fit the panel to the bulk of the values, clipping start-up peaks.
    pub clip_peaks: bool,
    /// Values to draw dashed beside the series (e.g. the exact parameters an estimate seeks).
    pub reference: Option<fn(&Scenario) -> Vec<f64>>,
    /// Per axis, the phase space `(x, x')` against this prescribed relaxation `x' = f(x)`.
    pub relaxation: Option<fn(&Scenario, f64) -> f64>,
    /// The two axes against each other.
    pub axes_phase: bool,
}

impl Plot {
    /// Not drawn.
    pub const NONE: Plot = Plot {
        series: false,
        clip_peaks: false,
        reference: None,
        relaxation: None,
        axes_phase: false,
    };
    /// A panel over time.
    pub const SERIES: Plot = Plot {
        series: true,
        ..Plot::NONE
    };
    /// A panel over time, clipped to the bulk of the values.
    pub const CLIPPED_SERIES: Plot = Plot {
        clip_peaks: true,
        ..Plot::SERIES
    };
}

/// What a law sees at tick k. Errors follow the paper: `e = q - q_nom`.
#[derive(Debug, Clone, Copy)]
pub struct LawInput {
    pub tick: u64,
    pub q: Vector2<f64>,
    pub qd: Vector2<f64>,
    /// Acceleration the plant realised over `[t_(k-1), t_k)` in response to the previous command.
    pub qdd_realised: Vector2<f64>,
    pub q_nominal: Vector2<f64>,
    pub qd_nominal: Vector2<f64>,
    pub qdd_nominal: Vector2<f64>,
    pub error: Vector2<f64>,
    pub error_rate: Vector2<f64>,
    pub lambda: f64,
    /// The PD-type prescription [`crate::desired_acceleration`].
    pub qdd_desired: Vector2<f64>,
}

/// Where a law writes its diagnostics: values in the order of its declaration, and flags.
#[derive(Debug)]
pub struct LawOutput<'a> {
    values: &'a mut [f64; LAW_VALUES],
    flags: &'a mut u32,
    written: usize,
}

impl<'a> LawOutput<'a> {
    pub fn new(diagnostics: &'a mut DiagnosticsV2) -> Self {
        Self {
            values: &mut diagnostics.law_values,
            flags: &mut diagnostics.flags,
            written: 0,
        }
    }

    /// Appends the next declared field's values.
    pub fn push(&mut self, values: &[f64]) {
        let end = self.written + values.len();
        // A law writing more than the wire holds is a programming error the registry test finds.
        if let Some(slots) = self.values.get_mut(self.written..end) {
            slots.copy_from_slice(values);
        }
        self.written = end;
    }

    /// Sets or clears a declared flag bit.
    pub fn flag(&mut self, bit: u32, on: bool) {
        if on {
            *self.flags |= bit;
        } else {
            *self.flags &= !bit;
        }
    }

    /// Values written so far.
    pub fn written(&self) -> usize {
        self.written
    }
}

/// A control law. Implementations must not allocate, read the clock or do I/O in `control`.
pub trait ControlLaw: Send + core::fmt::Debug {
    /// Computes the force for this tick and writes the law's diagnostics, in the order its
    /// [`LawSpec::diagnostics`] lists them.
    fn control(&mut self, input: &LawInput, out: &mut LawOutput) -> Vector2<f64>;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every law name has exactly one registry entry, each entry fits the wire, and each law
    /// writes exactly the values it declares.
    #[test]
    fn the_registry_covers_every_law_and_each_writes_what_it_declares() {
        for name in LawName::ALL {
            assert_eq!(
                LAWS.iter().filter(|s| s.name == name).count(),
                1,
                "{}",
                name.as_str()
            );
        }
        assert_eq!(LAWS.len(), LawName::ALL.len());
        for spec in LAWS {
            assert!(spec.values() <= LAW_VALUES, "{}", spec.name.as_str());
            let mut names: Vec<&str> = spec.diagnostics.iter().map(|f| f.name).collect();
            names.sort();
            names.dedup();
            assert_eq!(names.len(), spec.diagnostics.len(), "duplicate field name");
            let mut s = Scenario::default();
            s.controller.law = spec.name;
            let mut law = (spec.build)(&s);
            let input = LawInput {
                tick: 0,
                q: Vector2::new(0.1, 1.0),
                qd: Vector2::new(0.2, 0.0),
                qdd_realised: Vector2::zeros(),
                q_nominal: Vector2::new(0.0, 1.0),
                qd_nominal: Vector2::new(0.5, 0.2),
                qdd_nominal: Vector2::zeros(),
                error: Vector2::new(0.1, 0.0),
                error_rate: Vector2::new(-0.3, -0.2),
                lambda: 30.0,
                qdd_desired: Vector2::new(1.0, 2.0),
            };
            let mut d = DiagnosticsV2::ZERO;
            let mut out = LawOutput::new(&mut d);
            law.control(&input, &mut out);
            assert_eq!(out.written(), spec.values(), "{}", spec.name.as_str());
        }
    }
}
