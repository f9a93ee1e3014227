//! Saturation-aware mixing, as PX4's `ControlAllocationSequentialDesaturation`
//! (`src/lib/control_allocation/control_allocation/ControlAllocationSequentialDesaturation.cpp`
//! @ `02e73e3b`, the `MC_AIRMODE` 0/1/2 version; px4-reference.md §5.1), selected for
//! multirotors by `CA_METHOD` = 2 (auto).
//!
//! `gain(δ, u)`: over the actuators with `|δ_i| ≥ 0.2` (weaker ones would need huge gains),
//! each limit violation gives `k = (limit − u_i)/δ_i`; the result is `min(0, k…) + max(0, k…)`.
//! `desaturate(u, δ, increase_only)`: `g = gain`; stop if `increase_only` and `g < 0`;
//! `u += g·δ`; then a second half step `u += ½·gain(δ, u)·δ`, which balances an upper against a
//! lower violation. Because the normalized Fz column is −1 per motor, `increase_only` along
//! it means thrust can only be **reduced**.
//!
//! - `MC_AIRMODE` 0: mix without yaw; desaturate along Fz increase-only (thrust only down);
//!   then along roll, then pitch; then [`mix_yaw`].
//! - 1: mix without yaw; desaturate along Fz both ways (thrust may rise); then [`mix_yaw`].
//! - 2: mix everything; desaturate along Fz, then along yaw.
//!
//! `mix_yaw`: add yaw; desaturate along yaw against an upper limit raised by
//! [`MINIMUM_YAW_MARGIN`] of the range; then along Fz increase-only. Thrust thus gives up to
//! 15 % to keep yaw authority at full thrust, and yaw never raises thrust at the bottom.
//!
//! Units: normalized control in, normalized actuator commands out, not yet clipped (values
//! may lie outside the limits; [`ActuatorLimits::clip`] is PX4's `clipActuatorSetpoint`).
//! NaN: comparisons with NaN are false, so a NaN command passes through unchanged, as in PX4.

use super::{ActuatorVector, Airmode, ControlVector, MAX_ROTORS, MixMatrix};
use serde::{Deserialize, Serialize};

/// `MINIMUM_YAW_MARGIN`: headroom above the maximum granted to yaw (fraction of the range).
pub const MINIMUM_YAW_MARGIN: f32 = 0.15;
/// Actuators with `|δ_i|` below this are ignored when computing a desaturation gain.
pub const WEAK_ACTUATOR_THRESHOLD: f32 = 0.2;

const ROLL: usize = 0;
const PITCH: usize = 1;
const YAW: usize = 2;
const THRUST_X: usize = 3;
const THRUST_Y: usize = 4;
const THRUST_Z: usize = 5;

/// Actuator range and count (`_actuator_min`, `_actuator_max`, `_num_actuators`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorLimits {
    /// Lower limit per slot [normalized].
    pub min: ActuatorVector,
    /// Upper limit per slot [normalized].
    pub max: ActuatorVector,
    /// Number of configured actuators; slots beyond are left untouched.
    pub num_actuators: usize,
}

impl ActuatorLimits {
    /// `n` non-reversible motors: range [0, 1] (PX4 defaults with `CA_R_REV` = 0).
    pub fn motors(num_actuators: usize) -> Self {
        Self {
            min: ActuatorVector::zeros(),
            max: ActuatorVector::repeat(1.0),
            num_actuators: num_actuators.min(MAX_ROTORS),
        }
    }

    /// PX4 `clipActuatorSetpoint`: clamps the first `num_actuators` slots to [min, max]; a slot
    /// with `max < min` is set to the trim (0). NaN stays NaN.
    pub fn clip(&self, u: &mut ActuatorVector) {
        for i in 0..self.num_actuators.min(MAX_ROTORS) {
            if self.max[i] < self.min[i] {
                u[i] = 0.0;
            } else if u[i] < self.min[i] {
                u[i] = self.min[i];
            } else if u[i] > self.max[i] {
                u[i] = self.max[i];
            }
        }
    }
}

/// PX4 `computeDesaturationGain`: the gain along `desaturation` that best removes the limit
/// violations of `u`.
pub fn compute_desaturation_gain(
    desaturation: &ActuatorVector,
    u: &ActuatorVector,
    limits: &ActuatorLimits,
) -> f32 {
    let mut k_min = 0.0_f32;
    let mut k_max = 0.0_f32;
    for i in 0..limits.num_actuators.min(MAX_ROTORS) {
        let d = desaturation[i];
        if d.abs() < WEAK_ACTUATOR_THRESHOLD {
            continue;
        }
        for (violated, limit) in [
            (u[i] < limits.min[i], limits.min[i]),
            (u[i] > limits.max[i], limits.max[i]),
        ] {
            if violated {
                let k = (limit - u[i]) / d;
                if k < k_min {
                    k_min = k;
                }
                if k > k_max {
                    k_max = k;
                }
            }
        }
    }
    k_min + k_max
}

/// PX4 `desaturateActuators`: a full and a half desaturation step along `desaturation`;
/// with `increase_only` nothing happens if the first gain is negative.
pub fn desaturate_actuators(
    u: &mut ActuatorVector,
    desaturation: &ActuatorVector,
    increase_only: bool,
    limits: &ActuatorLimits,
) {
    let n = limits.num_actuators.min(MAX_ROTORS);
    let gain = compute_desaturation_gain(desaturation, u, limits);
    if increase_only && gain < 0.0 {
        return;
    }
    for i in 0..n {
        u[i] += gain * desaturation[i];
    }
    let gain = 0.5 * compute_desaturation_gain(desaturation, u, limits);
    for i in 0..n {
        u[i] += gain * desaturation[i];
    }
}

fn column(mix: &MixMatrix, axis: usize) -> ActuatorVector {
    mix.column(axis).into_owned()
}

/// `u_i = Σ_axes M_i,axis · c_axis` over the first `n` actuators, optionally without yaw, in
/// PX4's summation order (roll, pitch, yaw, Fx, Fy, Fz).
fn mix_sum(mix: &MixMatrix, c: &ControlVector, with_yaw: bool, n: usize) -> ActuatorVector {
    let mut u = ActuatorVector::zeros();
    for i in 0..n {
        let yaw = if with_yaw {
            mix[(i, YAW)] * c[YAW]
        } else {
            0.0
        };
        u[i] = mix[(i, ROLL)] * c[ROLL]
            + mix[(i, PITCH)] * c[PITCH]
            + yaw
            + mix[(i, THRUST_X)] * c[THRUST_X]
            + mix[(i, THRUST_Y)] * c[THRUST_Y]
            + mix[(i, THRUST_Z)] * c[THRUST_Z];
    }
    u
}

/// PX4 `mixYaw`: adds yaw, desaturates it against the margin-raised upper limit, then
/// reduces thrust only.
pub fn mix_yaw(
    u: &mut ActuatorVector,
    mix: &MixMatrix,
    c: &ControlVector,
    limits: &ActuatorLimits,
) {
    let yaw = column(mix, YAW);
    let thrust_z = column(mix, THRUST_Z);
    for i in 0..limits.num_actuators.min(MAX_ROTORS) {
        u[i] += yaw[i] * c[YAW];
    }
    let raised = ActuatorLimits {
        max: limits.max + (limits.max - limits.min) * MINIMUM_YAW_MARGIN,
        ..*limits
    };
    desaturate_actuators(u, &yaw, false, &raised);
    desaturate_actuators(u, &thrust_z, true, limits);
}

/// PX4 `ControlAllocationSequentialDesaturation::allocate` (without the clip): the
/// saturation-aware actuator setpoint for control `c` under `airmode`.
pub fn mix(
    mix: &MixMatrix,
    c: &ControlVector,
    airmode: Airmode,
    limits: &ActuatorLimits,
) -> ActuatorVector {
    let n = limits.num_actuators.min(MAX_ROTORS);
    let thrust_z = column(mix, THRUST_Z);
    match airmode {
        Airmode::Disabled => {
            let mut u = mix_sum(mix, c, false, n);
            desaturate_actuators(&mut u, &thrust_z, true, limits); // only reduce thrust
            desaturate_actuators(&mut u, &column(mix, ROLL), false, limits);
            desaturate_actuators(&mut u, &column(mix, PITCH), false, limits);
            mix_yaw(&mut u, mix, c, limits);
            u
        }
        Airmode::RollPitch => {
            let mut u = mix_sum(mix, c, false, n);
            desaturate_actuators(&mut u, &thrust_z, false, limits);
            mix_yaw(&mut u, mix, c, limits);
            u
        }
        Airmode::RollPitchYaw => {
            let mut u = mix_sum(mix, c, true, n);
            desaturate_actuators(&mut u, &thrust_z, false, limits);
            desaturate_actuators(&mut u, &column(mix, YAW), false, limits);
            u
        }
    }
}

#[cfg(test)]
mod tests;
