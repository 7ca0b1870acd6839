//! Basins of attraction: where each control law converges, mapped over a grid of scenarios.
//!
//! A sweep file ([`spec`]) names a base scenario, one or two parameters to vary ([`keys`]), the
//! laws to compare and what counts as converged. Each cell is a closed-loop run of the rig's
//! own plant and controller libraries in one thread ([`closed_loop`]), bit for bit what the
//! three processes compute in lockstep; [`cell`] judges it, [`execute`] runs the cells on all
//! cores (or a shard of them), and [`results`] writes and merges what they found.
//!
//! A library of its own because the closed loop needs both `plant` and `controller`, which
//! never link each other, and because the tests and the `rig` binary both call it. The loops
//! are pure: no I/O, no clock, no allocation per tick; only [`results`] touches files, and no
//! wall-clock time enters a result.

pub mod cell;
pub mod closed_loop;
pub mod csv;
pub mod docs;
mod error;
pub mod execute;
pub mod keys;
pub mod merge;
pub mod request;
pub mod results;
pub mod spec;

pub use cell::{Outcome, Row};
pub use error::SweepError;
pub use execute::{Grid, Progress, Shard};
pub use results::{Manifest, Results};
pub use spec::{Sweep, SweepFile};
