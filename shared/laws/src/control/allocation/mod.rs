//! Multirotor control allocation: normalized torque and thrust → motor commands in [0, 1].
//!
//! Mirrors PX4's dynamic control allocation (px4-reference.md §5.1), the default since v1.14:
//! `src/modules/control_allocator/ControlAllocator.cpp` (allocate, clip, publish
//! `control_allocator_status`), `VehicleActuatorEffectiveness/ActuatorEffectivenessRotors.cpp`
//! ([`effectiveness`]), and `src/lib/control_allocation/control_allocation/`
//! `ControlAllocationPseudoInverse.cpp` ([`pseudo_inverse`]) and
//! `ControlAllocationSequentialDesaturation.cpp` ([`sequential_desaturation`]), at PX4 `main`
//! `02e73e3b`. It is the seed paper's "motor relation" (Eq. 1–2, paper-notes.md "Motor model"):
//! the inverse of the rotor-speed → [F, L, M, N] matrix, generalised to N rotors and made
//! saturation-aware.
//!
//! Frames and units: the control vector is `c = [τx, τy, τz, Fx, Fy, Fz]` in body FRD,
//! torques normalized to about [−1, 1] and thrust normalized to [0, 1] per axis; upward thrust
//! has a negative `Fz`. Motor commands are normalized thrust in [0, 1] (before the
//! `THR_MDL_FAC` curve, see [`crate::control::output_mapping`]).
//!
//! The allocator is immutable after construction: [`ControlAllocator::allocate`] takes `&self`
//! and is a pure function of its argument. PX4's only per-step allocator state is the previous
//! setpoint for the `CA_Ri_SLEW` slew-rate limit, which is off by default for multirotors and
//! not implemented here. Trims and linearization point are zero, as for every PX4 multirotor.
//!
//! NaN convention: a non-finite component of the [`ControlSetpoint`] is replaced by 0 before
//! allocation (as PX4's rate controller sanitises its torque output) and reported in
//! [`AllocatorStatus::control_sanitized`]; motors are therefore always finite and in [0, 1].

pub mod effectiveness;
pub mod pseudo_inverse;
pub mod sequential_desaturation;

pub use effectiveness::{Geometry, GeometryError, RotorField, RotorGeometry, tilted_axis};
pub use pseudo_inverse::PseudoInverse;
pub use sequential_desaturation::{ActuatorLimits, MINIMUM_YAW_MARGIN};

use crate::math::{FLT_EPSILON, Vec3};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Number of control axes `[τx, τy, τz, Fx, Fy, Fz]` (PX4 `NUM_AXES`).
pub const NUM_AXES: usize = 6;
/// Maximum number of rotors / actuator columns (PX4 `ActuatorEffectiveness::NUM_ACTUATORS`).
pub const MAX_ROTORS: usize = 16;

/// Effectiveness matrix E: rows `[τx, τy, τz, Fx, Fy, Fz]`, one column per actuator.
pub type Effectiveness = SMatrix<f32, NUM_AXES, MAX_ROTORS>;
/// Mixing matrix M (normalized pseudo-inverse of E): one row per actuator, one column per axis.
pub type MixMatrix = SMatrix<f32, MAX_ROTORS, NUM_AXES>;
/// Control vector `[τx, τy, τz, Fx, Fy, Fz]` (normalized, body FRD).
pub type ControlVector = SVector<f32, NUM_AXES>;
/// One normalized value per actuator slot.
pub type ActuatorVector = SVector<f32, MAX_ROTORS>;

/// Squared norm of the unallocated torque (thrust) below which the setpoint counts as
/// achieved (`ControlAllocator.cpp`).
pub const SETPOINT_ACHIEVED_TOLERANCE_SQ: f32 = 1e-6;

/// A control axis, in PX4's `ControlAllocation::ControlAxis` order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlAxis {
    /// Roll torque τx.
    Roll,
    /// Pitch torque τy.
    Pitch,
    /// Yaw torque τz.
    Yaw,
    /// Body-x thrust Fx.
    ThrustX,
    /// Body-y thrust Fy.
    ThrustY,
    /// Body-z (collective) thrust Fz.
    ThrustZ,
}

impl ControlAxis {
    /// Row of this axis in E (column in M).
    pub const fn index(self) -> usize {
        match self {
            Self::Roll => 0,
            Self::Pitch => 1,
            Self::Yaw => 2,
            Self::ThrustX => 3,
            Self::ThrustY => 4,
            Self::ThrustZ => 5,
        }
    }

    /// Human-readable name used in error messages ("yaw torque", "collective thrust").
    pub const fn name(self) -> &'static str {
        match self {
            Self::Roll => "roll torque",
            Self::Pitch => "pitch torque",
            Self::Yaw => "yaw torque",
            Self::ThrustX => "x thrust",
            Self::ThrustY => "y thrust",
            Self::ThrustZ => "collective thrust",
        }
    }
}

/// `MC_AIRMODE`: which axes may raise collective thrust to stay controllable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Airmode {
    /// 0: thrust is only ever reduced; roll/pitch, then yaw, give way instead (PX4 default).
    #[default]
    Disabled,
    /// 1: roll/pitch airmode — thrust may rise for roll and pitch, not for yaw.
    RollPitch,
    /// 2: roll/pitch/yaw airmode — yaw is mixed with roll and pitch.
    RollPitchYaw,
}

impl Airmode {
    /// From the `MC_AIRMODE` parameter value; like PX4's `switch` default, any value other
    /// than 1 or 2 means disabled.
    pub const fn from_mc_airmode(value: i32) -> Self {
        match value {
            1 => Self::RollPitch,
            2 => Self::RollPitchYaw,
            _ => Self::Disabled,
        }
    }
}

/// Allocator tuning (changes only on reconfiguration).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AllocatorParams {
    /// `MC_AIRMODE`.
    pub airmode: Airmode,
    /// Normalize the roll/pitch/yaw mix columns (PX4 `getNormalizeRPY()`: **true** for the
    /// Multirotor effectiveness, false is the library default used by PX4's unit tests).
    pub normalize_rpy: bool,
}

/// The allocator input: PX4's `vehicle_torque_setpoint.xyz` and `vehicle_thrust_setpoint.xyz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlSetpoint {
    /// Normalized body torque, FRD, about [−1, 1] per axis.
    pub torque: Vec3,
    /// Normalized body thrust, FRD, [0, 1] per axis; a multicopter sends `(0, 0, −T)`.
    pub thrust: Vec3,
}

impl ControlSetpoint {
    /// The control vector `[τx, τy, τz, Fx, Fy, Fz]`.
    pub fn to_vector(&self) -> ControlVector {
        ControlVector::new(
            self.torque.x,
            self.torque.y,
            self.torque.z,
            self.thrust.x,
            self.thrust.y,
            self.thrust.z,
        )
    }
}

/// Per-actuator saturation (`control_allocator_status.actuator_saturation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ActuatorSaturation {
    /// Strictly inside its limits (also every unused slot).
    #[default]
    Ok,
    /// Within `FLT_EPSILON` of (or above) its maximum (`ACTUATOR_SATURATION_UPPER`).
    Upper,
    /// Within `FLT_EPSILON` of (or below) its minimum (`ACTUATOR_SATURATION_LOWER`).
    Lower,
}

/// What PX4 publishes as `control_allocator_status` (computed every step; PX4 rate-limits the
/// publication to 200 Hz, which is the shell's business).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AllocatorStatus {
    /// Torque the clipped motors produce, `(E·u)∘scale`, normalized FRD.
    pub allocated_torque: Vec3,
    /// Thrust the clipped motors produce, normalized FRD.
    pub allocated_thrust: Vec3,
    /// Demanded − allocated torque.
    pub unallocated_torque: Vec3,
    /// Demanded − allocated thrust.
    pub unallocated_thrust: Vec3,
    /// `|unallocated_torque|² < 1e-6`.
    pub torque_setpoint_achieved: bool,
    /// `|unallocated_thrust|² < 1e-6`.
    pub thrust_setpoint_achieved: bool,
    /// Saturation of each actuator slot; slots ≥ the motor count are `Ok` (PX4 loops over all
    /// 16 slots, so its unused slots can read `LOWER`).
    pub actuator_saturation: [ActuatorSaturation; MAX_ROTORS],
    /// A non-finite control component was replaced by 0 (not a PX4 field).
    pub control_sanitized: bool,
}

/// Per-axis anti-windup flags for the rate controller (px4-reference.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SaturationFlags {
    /// Axis `i` is saturated in the positive direction (unallocated torque > `FLT_EPSILON`).
    pub positive: [bool; 3],
    /// Axis `i` is saturated in the negative direction (unallocated torque < −`FLT_EPSILON`).
    pub negative: [bool; 3],
}

impl AllocatorStatus {
    /// The rate controller's saturation flags, as `MulticopterRateControl.cpp` derives them:
    /// all clear when the torque was achieved, otherwise per axis from the unallocated sign.
    pub fn saturation_flags(&self) -> SaturationFlags {
        let mut flags = SaturationFlags::default();
        if self.torque_setpoint_achieved {
            return flags;
        }
        for i in 0..3 {
            let unallocated = self.unallocated_torque[i];
            if unallocated > FLT_EPSILON {
                flags.positive[i] = true;
            } else if unallocated < -FLT_EPSILON {
                flags.negative[i] = true;
            }
        }
        flags
    }
}

/// One allocation step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocationOutput {
    /// Motor commands, normalized thrust in [0, 1]; slots ≥ `motor_count` are 0.
    pub motors: [f32; MAX_ROTORS],
    /// Number of configured motors (the geometry's rotor count).
    pub motor_count: usize,
    /// Allocation feedback for the rate controller and telemetry.
    pub status: AllocatorStatus,
}

/// PX4's multirotor allocator: effectiveness → normalized pseudo-inverse → sequential
/// desaturation → clip to [0, 1] → status. Built once; [`Self::allocate`] is `&self`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlAllocator {
    effectiveness: Effectiveness,
    pseudo_inverse: PseudoInverse,
    limits: ActuatorLimits,
    airmode: Airmode,
}

impl ControlAllocator {
    /// Builds the allocator; fails if roll, pitch, yaw or collective thrust cannot be
    /// commanded independently by this geometry.
    pub fn new(geometry: &Geometry, params: &AllocatorParams) -> Result<Self, GeometryError> {
        let effectiveness = geometry.effectiveness();
        if let Some(axis) = pseudo_inverse::uncontrollable_axis(&effectiveness) {
            return Err(GeometryError::Singular { axis });
        }
        let motor_count = geometry.rotors().len();
        Ok(Self {
            effectiveness,
            pseudo_inverse: PseudoInverse::new(&effectiveness, motor_count, params.normalize_rpy),
            limits: ActuatorLimits::motors(motor_count),
            airmode: params.airmode,
        })
    }

    /// The effectiveness matrix E.
    pub fn effectiveness(&self) -> &Effectiveness {
        &self.effectiveness
    }

    /// The normalized mixing matrix and control scales.
    pub fn pseudo_inverse(&self) -> &PseudoInverse {
        &self.pseudo_inverse
    }

    /// Number of motors.
    pub fn motor_count(&self) -> usize {
        self.limits.num_actuators
    }

    /// The configured `MC_AIRMODE`.
    pub fn airmode(&self) -> Airmode {
        self.airmode
    }

    /// Allocates one control setpoint (PX4 `allocate()` + `clipActuatorSetpoint()` +
    /// `publish_control_allocator_status()`); no allocation, no panics, no state.
    pub fn allocate(&self, control: &ControlSetpoint) -> AllocationOutput {
        let mut c = control.to_vector();
        let mut control_sanitized = false;
        for value in c.iter_mut() {
            if !value.is_finite() {
                *value = 0.0;
                control_sanitized = true;
            }
        }
        let mut u =
            sequential_desaturation::mix(self.pseudo_inverse.mix(), &c, self.airmode, &self.limits);
        self.limits.clip(&mut u);
        // Only reachable through f32 overflow (|c| ≳ 1e37): PX4 would publish NaN, a stopped
        // motor; we command the lower limit instead so the output stays finite.
        for (i, value) in u.iter_mut().enumerate() {
            if !value.is_finite() {
                *value = self.limits.min[i];
            }
        }

        let allocated = self
            .pseudo_inverse
            .allocated_control(&self.effectiveness, &u);
        let unallocated = c - allocated;
        let unallocated_torque = Vec3::new(unallocated[0], unallocated[1], unallocated[2]);
        let unallocated_thrust = Vec3::new(unallocated[3], unallocated[4], unallocated[5]);
        let mut actuator_saturation = [ActuatorSaturation::Ok; MAX_ROTORS];
        for (i, saturation) in actuator_saturation
            .iter_mut()
            .enumerate()
            .take(self.limits.num_actuators)
        {
            if u[i] > self.limits.max[i] - FLT_EPSILON {
                *saturation = ActuatorSaturation::Upper;
            } else if u[i] < self.limits.min[i] + FLT_EPSILON {
                *saturation = ActuatorSaturation::Lower;
            }
        }
        let mut motors = [0.0; MAX_ROTORS];
        motors.copy_from_slice(u.as_slice());
        AllocationOutput {
            motors,
            motor_count: self.limits.num_actuators,
            status: AllocatorStatus {
                allocated_torque: Vec3::new(allocated[0], allocated[1], allocated[2]),
                allocated_thrust: Vec3::new(allocated[3], allocated[4], allocated[5]),
                unallocated_torque,
                unallocated_thrust,
                torque_setpoint_achieved: unallocated_torque.norm_squared()
                    < SETPOINT_ACHIEVED_TOLERANCE_SQ,
                thrust_setpoint_achieved: unallocated_thrust.norm_squared()
                    < SETPOINT_ACHIEVED_TOLERANCE_SQ,
                actuator_saturation,
                control_sanitized,
            },
        }
    }
}

#[cfg(test)]
mod tests;
