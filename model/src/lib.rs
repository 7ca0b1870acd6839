//! The model equations of the wheel with a spring-held mass on a spoke (control.md; paper
//! eqs. 15-16 with the signs of the centrifugal terms corrected), and the signals (sums of
//! sines) that drive it.
//!
//! The plant emulator integrates these equations with the exact parameters; the controller's
//! laws use the same equations with the rough ones. Neither links the other: both link this.
//!
//! Pure maths: no I/O, no clock, no allocation, and no dependency on the bus, the scenario
//! files or any process. Transcendental functions come from `libm`, so every machine computes
//! the same bits.

pub mod signal;
pub mod wheel;

pub use signal::{Derivatives, Sine, axes, sum_of_sines};
pub use wheel::{ModelParameters, Parameters, WheelModel, parameter_vector, regressor};
