//! `libhilrig`: the rig's controller side for controllers written in C, C++ or Python.
//!
//! A user's law runs in its own program; this library does the rest exactly as
//! `rig-controller` does, through the same code ([`controller::session::Session`]): the start
//! handshake and scenario agreement, heartbeats and liveness, the CiA 402 enable sequence, stop
//! and the end of the run. It also gives the scenario's reference (nominal trajectory, errors,
//! `a_des`) and its rough model's inverse dynamics, so that an external law needs no copy of
//! the model equations and can reproduce a built-in law bit for bit.
//!
//! [`Session`] is the safe Rust interface (the Python package wraps it); [`c_api`] is the C
//! API whose header `include/hilrig.h` cbindgen generates. This crate never implements a loop,
//! a handshake or a law of its own.

// The C API must dereference the pointers its callers pass (checked for NULL first) and export
// unmangled symbols; both need `unsafe`. Only `c_api` uses it, each block with its SAFETY
// reason; the safe core (`session`) has none.
#![allow(unsafe_code)]

pub mod c_api;
mod session;

pub use session::{Event, FfiError, Options, Session};
