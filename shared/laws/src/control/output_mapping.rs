//! Motor command → PWM pulse width, and back, as PX4's output stage after allocation
//! (px4-reference.md §5.2): `src/lib/mixer_module/functions/FunctionMotors.hpp`
//! (`updateValues`: thrust curve and [0, 1] → [−1, 1]) and `src/lib/mixer_module/mixer_module.cpp`
//! (`output_limit_calc_single`: [−1, 1] → [min, max] µs, round, clamp; disarmed value) @
//! `02e73e3b`.
//!
//! Thrust curve (`THR_MDL_FAC` = f): PX4 assumes relative thrust `u = f·x² + (1−f)·x` of the
//! motor command x and inverts it, `x = −b/(2f) + sqrt(b²/(4f²) + u/f)` with `b = 1 − f`; only
//! for `FLT_EPSILON < f ≤ 1` and `|u| > FLT_EPSILON` (otherwise x = u).
//!
//! NaN convention: a NaN motor command, or one below `−FLT_EPSILON` on a non-reversible motor,
//! means "stopped" and is sent as the disarmed pulse. The 500 ms ESC ramp after arming, output
//! reversal and ESC calibration belong to the actuator shell and are not modelled.

use crate::math::FLT_EPSILON;
use serde::{Deserialize, Serialize};

/// Output parameters in PX4 units (pulse widths in µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutputMappingParams {
    /// `THR_MDL_FAC`: thrust-curve factor f ∈ [0, 1], 0 = linear [-].
    pub thr_mdl_fac: f32,
    /// `PWM_MAIN_MINn`: pulse at zero command [µs].
    pub pwm_min: u16,
    /// `PWM_MAIN_MAXn`: pulse at full command [µs].
    pub pwm_max: u16,
    /// `PWM_MAIN_DISn`: pulse when disarmed or stopped [µs].
    pub pwm_disarmed: u16,
}

impl Default for OutputMappingParams {
    /// PX4 defaults: `THR_MDL_FAC` 0, PWM 1000/2000 µs, disarmed 1000 µs.
    fn default() -> Self {
        Self {
            thr_mdl_fac: 0.0,
            pwm_min: 1000,
            pwm_max: 2000,
            pwm_disarmed: 1000,
        }
    }
}

fn thrust_curve_active(thr_mdl_fac: f32) -> bool {
    thr_mdl_fac > FLT_EPSILON && thr_mdl_fac <= 1.0
}

/// Motor command x [0, 1] for a relative thrust `u` (PX4's inverse thrust curve; identity for
/// `f = 0`, out-of-range or NaN f). Negative u (reversible motors) uses the mirrored curve.
pub fn thrust_to_command(u: f32, thr_mdl_fac: f32) -> f32 {
    if !thrust_curve_active(thr_mdl_fac) || !u.is_finite() {
        return u;
    }
    let a = thr_mdl_fac;
    let b = 1.0 - a;
    let tmp1 = b / (2.0 * a);
    let tmp2 = b * b / (4.0 * a * a);
    if u > FLT_EPSILON {
        -tmp1 + (tmp2 + u / a).sqrt()
    } else if u < -FLT_EPSILON {
        tmp1 - (tmp2 - u / a).sqrt()
    } else {
        u
    }
}

/// Relative thrust of a motor command x: `f·x² + (1−f)·x` (the forward model, sign-mirrored
/// for x < 0); the exact inverse of [`thrust_to_command`].
pub fn command_to_thrust(x: f32, thr_mdl_fac: f32) -> f32 {
    if !thrust_curve_active(thr_mdl_fac) || x.abs() <= FLT_EPSILON {
        return x;
    }
    thr_mdl_fac * x * x.abs() + (1.0 - thr_mdl_fac) * x
}

/// `FunctionMotors::updateValues` for one non-reversible motor: normalized thrust [0, 1] →
/// output value [−1, 1]; `u < −FLT_EPSILON` or NaN → NaN (stopped).
pub fn motor_to_output(u: f32, params: &OutputMappingParams) -> f32 {
    let x = thrust_to_command(u, params.thr_mdl_fac);
    if x.is_nan() || x < -FLT_EPSILON {
        return f32::NAN;
    }
    x * 2.0 - 1.0
}

/// `output_limit_calc_single` while armed: output value [−1, 1] → pulse [µs], linear from
/// `pwm_min` to `pwm_max` (saturating outside [−1, 1]), rounded half away from zero;
/// non-finite → `pwm_disarmed`.
pub fn output_to_pwm(value: f32, params: &OutputMappingParams) -> u16 {
    if !value.is_finite() {
        return params.pwm_disarmed;
    }
    let (lo, hi) = (f32::from(params.pwm_min), f32::from(params.pwm_max));
    let pulse = if value <= -1.0 {
        lo
    } else if value >= 1.0 {
        hi
    } else {
        lo + (value + 1.0) * 0.5 * (hi - lo)
    };
    // In [0, 65535] by construction; `as` saturates in any case.
    pulse.round() as u16
}

/// The full chain for one motor: normalized thrust → pulse [µs]; `pwm_disarmed` when not
/// `armed` or when the motor is stopped (NaN / negative command).
pub fn motor_to_pwm(u: f32, armed: bool, params: &OutputMappingParams) -> u16 {
    if !armed {
        return params.pwm_disarmed;
    }
    output_to_pwm(motor_to_output(u, params), params)
}

/// The inverse a simulator applies: pulse [µs] → motor command x ∈ [0, 1] (the ESC input,
/// before any thrust curve), clamped; `pwm_max == pwm_min` gives 0.
pub fn pwm_to_command(pwm: u16, params: &OutputMappingParams) -> f32 {
    if params.pwm_max == params.pwm_min {
        return 0.0;
    }
    let (lo, hi) = (f32::from(params.pwm_min), f32::from(params.pwm_max));
    let x = (f32::from(pwm) - lo) / (hi - lo);
    x.clamp(0.0, 1.0)
}

/// Pulse [µs] → the allocator's normalized thrust, undoing the `THR_MDL_FAC` curve.
pub fn pwm_to_motor(pwm: u16, params: &OutputMappingParams) -> f32 {
    command_to_thrust(pwm_to_command(pwm, params), params.thr_mdl_fac)
}

#[cfg(test)]
mod tests;
