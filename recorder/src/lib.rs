//! The recorder process: it subscribes to every topic of a rig, assembles the samples into a
//! recording of the `hilrig-recording` format, serves them live and says how the run went.
//!
//! [`sources`] opens each topic with its wire type; [`assemble`] turns samples into channel
//! messages and events (misses, gaps, drive faults, peers); [`process`] is the loop, which gets
//! its clock and its sources from its caller; [`session`] is the process around it (output,
//! peers, summary); [`live`] serves the same messages over the Foxglove WebSocket protocol while
//! the rig runs. This crate never publishes on the bus and never links the plant.

pub mod assemble;
mod error;
pub mod live;
pub mod process;
pub mod session;
pub mod sources;
pub mod summary;

pub use error::RecorderError;
