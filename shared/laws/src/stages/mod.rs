//! The per-process logic of the stack, written once: what PX4's module `Run()` functions do
//! around their laws (dt from sample times, filters, state machines, failsafe ladders,
//! sanitising), minus all I/O. The multi-process stack wraps each stage in an iceoryx2 shell;
//! the in-process reference ([`crate::sim`]) calls them directly in schedule order — the same
//! code on the same inputs.

pub mod actuator;
pub mod attitude;
pub mod commander;
pub mod estimator;
pub mod mixer;
pub mod plant;
pub mod position;
pub mod types;

#[cfg(test)]
mod checkpoint_tests;

pub use types::{
    ActuatorOutputs, CommandOutcome, CommandResult, FlightMode, GroundTruth, HomePosition,
    MotorCommands, OperatorCommand, Sample, TorqueThrustSetpoint, Tuning, VehicleStatus,
};
