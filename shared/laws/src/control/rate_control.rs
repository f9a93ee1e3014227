//! Body-rate PID with feed-forward: rate error → normalised torque setpoint
//! (px4-reference.md §4).
//!
//! Mirrors PX4-Autopilot `src/lib/rate_control/rate_control.{hpp,cpp}` @ `02e73e3b`, with the
//! gain pre-processing of `src/modules/mc_rate_control/MulticopterRateControl.cpp`
//! ("ideal → parallel form": P, I, D are multiplied by the `MC_*RATE_K` gain; FF is not).
//!
//! τ = P∘e + I − D∘ω̇ + FF∘ω_sp with e = ω_sp − ω. D acts on the measured angular acceleration
//! ω̇ (no setpoint kick); the output uses the integrator from *before* this step. The integrator
//! then advances per axis, unless landed, with anti-windup by (1) freezing the direction in which
//! the allocator reports saturation, (2) the factor 1 − (e/400°)² that fades integration for large
//! errors, and (3) the clamp to ±`integrator_limit`.
//!
//! Frames and units: body FRD; ω, ω_sp [rad/s], ω̇ [rad/s²], dt [s]; torque normalised to about
//! [−1, 1]. NaN convention (PX4's): a non-finite integrator candidate is discarded, so NaN in the
//! rate, setpoint or dt never reaches the integrator; the returned torque does carry the NaN (the
//! PX4 wrapper replaces NaN rate-setpoint components by the measured rate beforehand and sends
//! non-finite torques as 0).

use crate::math::{Vec3, constrain, px4_max, px4_min};
use serde::{Deserialize, Serialize};

/// Rate-controller tuning, PX4 parameter values (gains are dimensionless in PX4's normalised
/// torque units).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RateControlParams {
    /// `MC_ROLLRATE_P`, `MC_PITCHRATE_P`, `MC_YAWRATE_P` (ideal form, multiplied by `gain_k`).
    pub gain_p: Vec3,
    /// `MC_ROLLRATE_I`, `MC_PITCHRATE_I`, `MC_YAWRATE_I` (ideal form, multiplied by `gain_k`).
    pub gain_i: Vec3,
    /// `MC_ROLLRATE_D`, `MC_PITCHRATE_D`, `MC_YAWRATE_D` (ideal form, multiplied by `gain_k`).
    pub gain_d: Vec3,
    /// `MC_ROLLRATE_FF`, `MC_PITCHRATE_FF`, `MC_YAWRATE_FF` (not multiplied by `gain_k`).
    pub gain_ff: Vec3,
    /// `MC_ROLLRATE_K`, `MC_PITCHRATE_K`, `MC_YAWRATE_K`: overall loop gain.
    pub gain_k: Vec3,
    /// `MC_RR_INT_LIM`, `MC_PR_INT_LIM`, `MC_YR_INT_LIM`: |integrator| bound (torque units).
    pub integrator_limit: Vec3,
}

/// One step's inputs to [`RateControl::update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateControlInput {
    /// Measured body rate ω (filtered gyro) [rad/s].
    pub rate: Vec3,
    /// Body-rate setpoint ω_sp [rad/s]. A NaN component is not replaced here (see module doc).
    pub rate_sp: Vec3,
    /// Measured body angular acceleration ω̇ (D-term filtered) [rad/s²].
    pub angular_accel: Vec3,
    /// Freeze the integrator (PX4 passes `landed || maybe_landed`).
    pub landed: bool,
    /// Per axis: the allocator could not deliver more positive torque (freeze upward integration).
    pub saturation_positive: [bool; 3],
    /// Per axis: the allocator could not deliver more negative torque (freeze downward integration).
    pub saturation_negative: [bool; 3],
}

/// PX4 `RateControl`: effective parallel-form gains and the integrator state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RateControl {
    /// Effective proportional gain K∘P.
    gain_p: Vec3,
    /// Effective integral gain K∘I [1/s].
    gain_i: Vec3,
    /// Effective derivative gain K∘D [s].
    gain_d: Vec3,
    /// Rate feed-forward gain.
    gain_ff: Vec3,
    /// Integrator bound (torque units).
    lim_int: Vec3,
    /// Integrator state (torque units).
    rate_int: Vec3,
}

/// Rate error at which the integration factor reaches zero: radians(400°) [rad/s].
const I_FACTOR_RATE_ERROR: f32 = 400.0 * core::f32::consts::PI / 180.0;

impl RateControl {
    /// Controller with the given tuning and a zero integrator.
    pub fn new(params: &RateControlParams) -> Self {
        let mut ctl = Self {
            gain_p: Vec3::zeros(),
            gain_i: Vec3::zeros(),
            gain_d: Vec3::zeros(),
            gain_ff: Vec3::zeros(),
            lim_int: Vec3::zeros(),
            rate_int: Vec3::zeros(),
        };
        ctl.set_params(params);
        ctl
    }

    /// Replaces the tuning and keeps the integrator (it is re-clamped on the next integration
    /// step, as in PX4).
    pub fn set_params(&mut self, params: &RateControlParams) {
        self.gain_p = params.gain_k.component_mul(&params.gain_p);
        self.gain_i = params.gain_k.component_mul(&params.gain_i);
        self.gain_d = params.gain_k.component_mul(&params.gain_d);
        self.gain_ff = params.gain_ff;
        self.lim_int = params.integrator_limit;
    }

    /// Torque setpoint (normalised) for this step, then the integrator update over `dt` [s].
    pub fn update(&mut self, input: &RateControlInput, dt: f32) -> Vec3 {
        let rate_error = input.rate_sp - input.rate;

        let torque = self.gain_p.component_mul(&rate_error) + self.rate_int
            - self.gain_d.component_mul(&input.angular_accel)
            + self.gain_ff.component_mul(&input.rate_sp);

        if !input.landed {
            self.update_integral(rate_error, input, dt);
        }
        torque
    }

    fn update_integral(&mut self, mut rate_error: Vec3, input: &RateControlInput, dt: f32) {
        for i in 0..3 {
            // Do not integrate further into a saturated direction. PX4 min/max: a NaN error
            // becomes 0 here.
            if input.saturation_positive[i] {
                rate_error[i] = px4_min(rate_error[i], 0.0);
            }
            if input.saturation_negative[i] {
                rate_error[i] = px4_max(rate_error[i], 0.0);
            }

            // Fade the I gain with large errors (avoids integrator build-up during flips and the
            // bounce-back after them): ≈1 up to 100°/s, 0.75 at 200°/s, 0 from 400°/s.
            let f = rate_error[i] / I_FACTOR_RATE_ERROR;
            let i_factor = px4_max(0.0, 1.0 - f * f);

            let rate_i = self.rate_int[i] + i_factor * self.gain_i[i] * rate_error[i] * dt;
            if rate_i.is_finite() {
                self.rate_int[i] = constrain(rate_i, -self.lim_int[i], self.lim_int[i]);
            }
        }
    }

    /// Zeroes the integrator on all axes (PX4 `resetIntegral()`).
    pub fn reset_integral(&mut self) {
        self.rate_int = Vec3::zeros();
    }

    /// Zeroes the integrator of one axis (0 roll, 1 pitch, 2 yaw); other values do nothing.
    pub fn reset_integral_axis(&mut self, axis: usize) {
        if let Some(v) = self.rate_int.get_mut(axis) {
            *v = 0.0;
        }
    }

    /// Integrator state (torque units), PX4 `rate_ctrl_status.*speed_integ`.
    pub fn integral(&self) -> Vec3 {
        self.rate_int
    }
}

#[cfg(test)]
mod tests;
