//! The control laws. Each is a pure state machine: [`ControlLaw::control`] is called once per
//! tick with the observed state and returns the generalised force; adaptive laws keep their
//! estimates in `self`.

mod pd;
mod rfpt;
mod sliding_mode;
mod slotine_li;

pub use pd::Pd;
pub use rfpt::{Rfpt, RfptNorm};
pub use sliding_mode::SlidingMode;
pub use slotine_li::SlotineLi;

use bus::scenario::LawName;
use bus::wire::DiagnosticsV1;
use nalgebra::Vector2;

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

/// A control law. Implementations must not allocate, read the clock or do I/O in `control`.
pub trait ControlLaw: Send + core::fmt::Debug {
    fn name(&self) -> LawName;
    /// Computes the force for this tick and fills the law's fields of `diagnostics`.
    fn control(&mut self, input: &LawInput, diagnostics: &mut DiagnosticsV1) -> Vector2<f64>;
}
