//! Values exchanged between stages (one per topic of [`crate::schedule::Topic`]) that are not
//! already defined by a law, and the [`Sample`] envelope that carries a value with the step
//! and sensor time it belongs to.

use crate::math::{Quatd, Vec3, Vec3d};
use crate::mission::{LandDetected, MissionProgress};
use crate::model::MAX_ROTORS;
use serde::{Deserialize, Serialize};

/// A value with the physics step and the originating sensor time it was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample<T> {
    /// Physics step of the originating IMU sample.
    pub step: u64,
    /// Time of the originating sensor sample [ns] (PX4 `timestamp_sample`).
    pub timestamp_ns: u64,
    /// The value.
    pub value: T,
}

impl<T> Sample<T> {
    /// Wraps `value` computed for `step` at sensor time `timestamp_ns`.
    pub const fn new(step: u64, timestamp_ns: u64, value: T) -> Self {
        Self {
            step,
            timestamp_ns,
            value,
        }
    }
}

/// The commander's flight mode (a small, table-driven state machine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[repr(u8)]
pub enum FlightMode {
    /// Disarmed.
    #[default]
    Standby = 0,
    /// Armed on the ground, waiting for the mission start.
    Ready = 1,
    /// Flying the mission.
    Mission = 2,
    /// Mission finished (without a landing): holding the last position.
    Hold = 3,
    /// Landing where the vehicle is (commanded or failsafe).
    Land = 4,
}

impl FlightMode {
    /// The mode for a wire value; unknown values map to `Standby`.
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Ready,
            2 => Self::Mission,
            3 => Self::Hold,
            4 => Self::Land,
            _ => Self::Standby,
        }
    }

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Standby => "standby",
            Self::Ready => "ready",
            Self::Mission => "mission",
            Self::Hold => "hold",
            Self::Land => "land",
        }
    }
}

/// Arming, mode, land detection and mission progress (PX4 `vehicle_status`,
/// `vehicle_land_detected`, `mission_result`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VehicleStatus {
    /// Motors may spin. SAFETY-CRITICAL: the actuator outputs disarmed values when false.
    pub armed: bool,
    /// Flight mode.
    pub mode: FlightMode,
    /// A failsafe forced the current mode.
    pub failsafe: bool,
    /// Land detector state.
    pub land: LandDetected,
    /// Mission progress.
    pub mission: MissionProgress,
    /// Mission done: every item reached, and landed and disarmed if it ended with a landing.
    pub mission_completed: bool,
}

/// Torque and thrust setpoints (PX4 `vehicle_torque_setpoint` + `vehicle_thrust_setpoint`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TorqueThrustSetpoint {
    /// Normalised body torque, FRD.
    pub torque: Vec3,
    /// Normalised body thrust, FRD ((0, 0, −T) for a multicopter).
    pub thrust: Vec3,
}

/// Normalised motor commands ∈ [0, 1] (PX4 `actuator_motors`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorCommands {
    /// Per motor; slots ≥ `count` are 0.
    pub control: [f32; MAX_ROTORS],
    /// Number of motors.
    pub count: u8,
}

impl Default for MotorCommands {
    fn default() -> Self {
        Self {
            control: [0.0; MAX_ROTORS],
            count: 0,
        }
    }
}

/// Values sent to the ESCs (PX4 `actuator_outputs`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorOutputs {
    /// ESCs armed.
    pub armed: bool,
    /// The outputs are the disarmed values because an input went stale (failsafe).
    pub failsafe: bool,
    /// Pulse width per channel [µs].
    pub pwm_us: [u16; MAX_ROTORS],
    /// Number of channels.
    pub count: u8,
}

impl Default for ActuatorOutputs {
    fn default() -> Self {
        Self {
            armed: false,
            failsafe: false,
            pwm_us: [0; MAX_ROTORS],
            count: 0,
        }
    }
}

/// A command from the operator (launcher or ground station).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct OperatorCommand {
    /// Increments with every new command; one not above the last applied is ignored.
    pub sequence: u32,
    /// Arm the motors.
    pub arm: bool,
    /// Start the mission (after arming).
    pub start_mission: bool,
    /// Land where the vehicle is.
    pub land: bool,
    /// Disarm (honoured only when landed).
    pub disarm: bool,
}

/// Simulator ground truth of one physics step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// Position, NED from home [m].
    pub position: Vec3d,
    /// Velocity, NED [m/s].
    pub velocity: Vec3d,
    /// Attitude, body FRD → NED.
    pub attitude: Quatd,
    /// Body rates, FRD [rad/s].
    pub angular_velocity: Vec3d,
    /// Acceleration, NED [m/s²].
    pub acceleration: Vec3d,
    /// Resting on the ground.
    pub on_ground: bool,
    /// Normalised motor command applied over the step that ends here, per motor.
    pub motor_command: [f32; MAX_ROTORS],
    /// Number of motors.
    pub motor_count: u8,
}
