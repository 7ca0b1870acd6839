//! The rig's wire samples as bytes, for the socket transports the bench compares iceoryx2 with:
//! what a home-made rig sends over UDP or a Unix socket, a copy of the `#[repr(C)]` struct.
//! The same byte view `rig-bridge` puts on zenoh.

pub use bridge::raw::{bytes_of, from_bytes};
