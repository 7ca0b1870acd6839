//! Process plumbing the rig's binaries share: the command line every process takes, start-up
//! on the bus, signals, realtime scheduling, the clock and the one poll/backoff loop, the
//! transports the process loops run over, child-process supervision and exit codes (classified
//! once, in [`exit`]).
//!
//! The process loops themselves live with what they run (`plant::emulator`,
//! `controller::process`, `recorder::process`); they take a [`Clock`] and transports
//! ([`Publish`], [`Subscribe`]) from here, so tests drive them with a [`SimulatedClock`] and
//! [`memory`] channels instead of iceoryx2 and the system clock.
//!
//! This crate never computes physics or control and never writes recordings; it depends on
//! `bus` and `scenario` only, never on the plant, the controller or the recorder.

pub mod cli;
pub mod clock;
mod error;
pub mod exit;
pub mod memory;
pub mod peer_thread;
pub mod peers;
pub mod process;
pub mod sched;
pub mod signals;
pub mod supervise;
pub mod transport;

pub use clock::{Backoff, Clock, MonotonicClock, Pause, SimulatedClock, TickSchedule};
pub use error::RuntimeError;
pub use exit::{exit, is_bad_input};
pub use peer_thread::PeerThread;
pub use peers::{Alone, LostPeer, PeerEvent, Peers, Watch};
pub use process::{Process, ProcessArgs};
pub use transport::{Inbox, Outbox, Publish, Subscribe};
