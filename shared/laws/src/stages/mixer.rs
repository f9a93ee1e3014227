//! The mixer stage (PX4 `control_allocator`, minus I/O): allocates each torque/thrust
//! setpoint to motor commands and reports the allocator status the rate law needs for its
//! anti-windup.

use super::Stage;
use super::types::{MotorCommands, TorqueThrustSetpoint};
use crate::control::allocation::{
    AllocatorParams, AllocatorStatus, ControlAllocator, ControlSetpoint, Geometry, GeometryError,
};
use serde::{Deserialize, Serialize};

/// What the mixer reads at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerInputs {
    /// The rate law's torque and thrust.
    pub setpoint: TorqueThrustSetpoint,
}

/// What the mixer publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerOutputs {
    /// Motor commands.
    pub motors: MotorCommands,
    /// Allocation feedback.
    pub status: AllocatorStatus,
}

/// Mixer stage state (the allocator itself is stateless).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MixerStage {
    allocator: ControlAllocator,
}

impl MixerStage {
    /// Builds the allocator for `geometry`; fails for a geometry that cannot control every axis.
    pub fn new(geometry: &Geometry, params: &AllocatorParams) -> Result<Self, GeometryError> {
        Ok(Self {
            allocator: ControlAllocator::new(geometry, params)?,
        })
    }

    /// Number of motors.
    pub fn motor_count(&self) -> usize {
        self.allocator.motor_count()
    }
}

impl Stage for MixerStage {
    type Inputs = MixerInputs;
    type Outputs = MixerOutputs;

    /// One allocation.
    fn step(&mut self, inputs: &MixerInputs) -> MixerOutputs {
        let out = self.allocator.allocate(&ControlSetpoint {
            torque: inputs.setpoint.torque,
            thrust: inputs.setpoint.thrust,
        });
        MixerOutputs {
            motors: MotorCommands {
                control: out.motors,
                count: out.motor_count as u8,
            },
            status: out.status,
        }
    }
}
