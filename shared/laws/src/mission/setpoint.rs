//! The setpoint triplet the navigator hands to the position loop (PX4
//! `position_setpoint_triplet`: previous, current and next mission positions).

use crate::math::Vec3;
use serde::{Deserialize, Serialize};

crate::named_enum! {
    /// What the current setpoint asks for (PX4 `position_setpoint.type`).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum SetpointKind: "setpoint kind" as u8 {
        /// No mission setpoint: stay on the ground (or hold, if airborne).
        #[default]
        Idle = 0 => "idle",
        /// Fly to the position.
        Position = 1 => "position",
        /// Fly to the position and stop there (the paper's steps II–III slow-down applies).
        Loiter = 2 => "loiter",
        /// Climb vertically to the altitude.
        Takeoff = 3 => "takeoff",
        /// Descend vertically at the landing speed.
        Land = 4 => "land",
    }
}

/// One mission position in both local and global coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionSetpoint {
    /// The setpoint is in use.
    pub valid: bool,
    /// What to do there.
    pub kind: SetpointKind,
    /// Target in the estimator's local NED frame [m].
    pub position: Vec3,
    /// Target latitude [deg].
    pub lat: f64,
    /// Target longitude [deg].
    pub lon: f64,
    /// Target altitude above mean sea level [m].
    pub alt: f32,
    /// Heading setpoint [rad]; NaN = keep the current heading.
    pub yaw: f32,
    /// Horizontal acceptance radius [m].
    pub acceptance_radius: f32,
    /// Horizontal cruise speed [m/s]; NaN = MPC_XY_CRUISE.
    pub cruise_speed: f32,
}

impl PositionSetpoint {
    /// An unused setpoint.
    pub const INVALID: Self = Self {
        valid: false,
        kind: SetpointKind::Idle,
        position: Vec3::new(f32::NAN, f32::NAN, f32::NAN),
        lat: f64::NAN,
        lon: f64::NAN,
        alt: f32::NAN,
        yaw: f32::NAN,
        acceptance_radius: f32::NAN,
        cruise_speed: f32::NAN,
    };
}

impl Default for PositionSetpoint {
    fn default() -> Self {
        Self::INVALID
    }
}

/// Previous, current and next mission setpoints.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PositionSetpointTriplet {
    /// The setpoint just completed.
    pub previous: PositionSetpoint,
    /// The setpoint being flown to.
    pub current: PositionSetpoint,
    /// The setpoint after the current one.
    pub next: PositionSetpoint,
}
