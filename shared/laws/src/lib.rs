//! rtflight's flight-control core: the seed paper's control law with PX4 semantics, the
//! vehicle model, the estimator and mission logic, as pure functions of their inputs.
//!
//! Nothing in this crate performs I/O, reads a clock, allocates in a step function or touches
//! IPC: every `update`/`step` receives `dt` and its inputs and is deterministic
//! (architecture.md §7). Process shells in `processes/` wrap these laws.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod calibration;
pub mod control;
pub mod estimation;
pub mod faults;
pub mod geo;
pub mod math;
pub mod mission;
pub mod model;
pub mod named;
pub mod schedule;
mod serde_array;
pub mod sim;
pub mod stages;
pub mod trajectory;
