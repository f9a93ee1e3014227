//! The per-process logic of the stack, written once: what PX4's module `Run()` functions do
//! around their laws (dt from sample times, filters, state machines, failsafe ladders,
//! sanitising), minus all I/O. The multi-process stack wraps each stage in an iceoryx2 shell;
//! the in-process reference ([`crate::sim`]) calls them directly in schedule order — the same
//! code on the same inputs.

/// The one shape of every stage of the loop — PX4's module `Run()` as a pure function: the
/// step's inputs in, the step's outputs out, the stage's state in `self`. Allocation-free and
/// clock-free (the time is in the inputs), so a process shell, the in-process reference and
/// a test call it alike. (The plant is the world, not a stage: it is sampled, then advanced.)
pub trait Stage {
    /// What one step reads.
    type Inputs;
    /// What one step publishes.
    type Outputs;
    /// Runs one step.
    fn step(&mut self, inputs: &Self::Inputs) -> Self::Outputs;
}

pub mod actuator;
pub mod attitude;
pub mod commander;
pub mod estimator;
pub mod mixer;
pub mod plant;
pub mod position;
pub mod sample_interval;
pub mod types;

#[cfg(test)]
pub(crate) mod checkpoint_tests;

pub use types::{
    ActuatorOutputs, ArmingCheck, CommandOutcome, CommandResult, FlightMode, GroundTruth,
    HomePosition, MotorCommands, OperatorCommand, Sample, TorqueThrustSetpoint, Tuning,
    VehicleStatus,
};
