//! Quaternion attitude controller: attitude error → body-rate setpoint, with tilt priority
//! (px4-reference.md §3).
//!
//! Mirrors PX4-Autopilot `src/modules/mc_att_control/AttitudeControl/AttitudeControl.{hpp,cpp}`
//! @ `02e73e3b` (the law *without* the later reference-model feed-forward) and
//! `AttitudeControlMath.hpp` ([`correct_tilt_setpoint_for_yaw_error`]). Algorithm of
//! Brescianini, Hehn and D'Andrea, "Nonlinear Quadrocopter Attitude Control" (ETH Zürich, 2013):
//! the desired attitude is split into a reduced (tilt-only) attitude, reached along the shortest
//! arc between the current and the desired body z axes, and a residual yaw rotation whose angle is
//! scaled by the yaw weight, so roll/pitch errors are corrected first.
//!
//! Frames and units: quaternions are Hamilton, scalar first, body FRD → world NED
//! (px4-reference.md §0.2); rates are body FRD [rad/s]; `yawspeed_ff` is the world-z (down) yaw
//! rate [rad/s]. The law is stateless: the caller owns the attitude setpoint `q_d` (and applies
//! [`adapt_attitude_setpoint`] to it on an estimator heading reset).
//!
//! NaN convention (PX4's): a NaN `yawspeed_ff` means "no feed-forward". `q_d` is normalised, so
//! a zero `q_d` (or any NaN in `q`, `q_d`, gains or yaw weight) yields NaN rates, which the stage
//! shell must sanitise; finite unit inputs never produce NaN.

use crate::math::{
    Quat, Vec3, canonical, constrain, dcm_z, quat_inverse, quat_normalized, shortest_arc,
};
use serde::{Deserialize, Serialize};

/// Attitude-controller tuning, SI units (PX4 `MC_*` parameters, already converted).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AttitudeControlParams {
    /// Proportional gains (`MC_ROLL_P`, `MC_PITCH_P`, `MC_YAW_P`) [1/s].
    pub proportional_gain: Vec3,
    /// Yaw weight `MC_YAW_WEIGHT` ∈ [0, 1]: fraction of the yaw error acted on relative to tilt.
    pub yaw_weight: f32,
    /// Output limits (`MC_ROLLRATE_MAX`, `MC_PITCHRATE_MAX`, `MC_YAWRATE_MAX`) [rad/s].
    pub rate_limit: Vec3,
}

/// PX4 `AttitudeControl`: stateless apart from its (pre-processed) tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeControl {
    /// Gains with the yaw gain divided by the yaw weight (PX4 `setProportionalGain`) [1/s].
    proportional_gain: Vec3,
    /// Yaw weight clamped to [0, 1].
    yaw_w: f32,
    /// Rate setpoint limits [rad/s].
    rate_limit: Vec3,
}

impl AttitudeControl {
    /// Controller with the given tuning (see [`Self::set_params`]).
    pub fn new(params: &AttitudeControlParams) -> Self {
        let mut ctl = Self {
            proportional_gain: Vec3::zeros(),
            yaw_w: 0.0,
            rate_limit: Vec3::zeros(),
        };
        ctl.set_params(params);
        ctl
    }

    /// Applies PX4's `setProportionalGain` and `setRateLimit`: w = clamp(w, 0, 1) and, if
    /// w > 1e-4, K_z ← K_z / w, so that `MC_YAW_P` stays the effective small-error yaw gain.
    pub fn set_params(&mut self, params: &AttitudeControlParams) {
        self.proportional_gain = params.proportional_gain;
        self.yaw_w = constrain(params.yaw_weight, 0.0, 1.0);
        if self.yaw_w > 1e-4 {
            self.proportional_gain.z /= self.yaw_w;
        }
        self.rate_limit = params.rate_limit;
    }

    /// Body-rate setpoint [rad/s] that drives attitude `q` towards `q_d` (normalised here), plus
    /// the world-z yaw-rate feed-forward `yawspeed_ff` [rad/s] if it is finite.
    pub fn update(&self, q: &Quat, q_d: &Quat, yawspeed_ff: f32) -> Vec3 {
        let q_d = quat_normalized(q_d);

        // Reduced desired attitude: rotate the current thrust axis onto the desired one along the
        // shortest arc (a world-frame rotation, hence the left factor of q).
        let e_z = dcm_z(q);
        let e_z_d = dcm_z(&q_d);
        let mut qd_red = shortest_arc(&e_z, &e_z_d);
        if qd_red.i.abs() > 1.0 - 1e-5 || qd_red.j.abs() > 1.0 - 1e-5 {
            // Thrust axes exactly opposite: the tilt arc is not unique. Full attitude control of
            // q_d then needs no yaw input and picks the roll/pitch combination that also yields
            // the desired yaw.
            qd_red = q_d;
        } else {
            qd_red *= q;
        }

        // q_d = qd_red ⊗ qd_dyaw with qd_dyaw = (cos(ψ/2), 0, 0, sin(ψ/2)); the clamps keep
        // acos/asin in their domain against rounding.
        let mut qd_dyaw = canonical(&(quat_inverse(&qd_red) * q_d));
        qd_dyaw.w = constrain(qd_dyaw.w, -1.0, 1.0);
        qd_dyaw.k = constrain(qd_dyaw.k, -1.0, 1.0);

        // Scale the yaw angle by the weight and recombine.
        let qd_weighted = qd_red
            * Quat::new(
                (self.yaw_w * qd_dyaw.w.acos()).cos(),
                0.0,
                0.0,
                (self.yaw_w * qd_dyaw.k.asin()).sin(),
            );

        // Error rotation from q to the weighted setpoint; 2·imag of its canonical form is the
        // sin(α/2)-scaled axis, which also resolves the antipodal ambiguity (no unwinding).
        let qe = quat_inverse(q) * qd_weighted;
        let eq = canonical(&qe).imag() * 2.0;

        let mut rate_setpoint = eq.component_mul(&self.proportional_gain);

        // Yaw feed-forward: the world z axis expressed in the body frame, times the yaw rate.
        if yawspeed_ff.is_finite() {
            rate_setpoint += dcm_z(&quat_inverse(q)) * yawspeed_ff;
        }

        for i in 0..3 {
            rate_setpoint[i] = constrain(rate_setpoint[i], -self.rate_limit[i], self.rate_limit[i]);
        }
        rate_setpoint
    }
}

/// Attitude setpoint after an estimator reset by `delta_q_reset`: normalize(Δq ⊗ q_d)
/// (PX4 `adaptAttitudeSetpoint`, used on EKF heading resets so the setpoint moves with the
/// re-referenced estimate).
pub fn adapt_attitude_setpoint(q_d: &Quat, delta_q_reset: &Quat) -> Quat {
    quat_normalized(&(delta_q_reset * q_d))
}

/// Corrects a pure tilt setpoint `q_sp_tilt` (yaw = 0) so that, rotated by the yaw setpoint
/// `q_sp_yaw`, it gives the same world tilt as the original tilt rotated by the vehicle's current
/// yaw (taken from attitude `q_att`). Returns the corrected pure tilt quaternion.
///
/// PX4 `AttitudeControlMath::correctTiltSetpointForYawError` (used by stabilized VTOL modes):
/// with q_yaw = tilt(q_att)⁻¹ ⊗ q_att, solve q_yaw ⊗ q_sp_tilt = q_sp_yaw ⊗ q_comp and return the
/// shortest arc from (0, 0, 1) to dcm_z(q_comp).
pub fn correct_tilt_setpoint_for_yaw_error(
    q_sp_tilt: &Quat,
    q_att: &Quat,
    q_sp_yaw: &Quat,
) -> Quat {
    let z_unit = Vec3::z();
    let q_tilt = shortest_arc(&z_unit, &dcm_z(q_att));
    // Not an Euler yaw: the rotation left after removing the shortest-arc tilt.
    let q_yaw = quat_inverse(&q_tilt) * q_att;
    let q_sp_rp_compensated = quat_inverse(q_sp_yaw) * q_yaw * q_sp_tilt;
    shortest_arc(&z_unit, &dcm_z(&q_sp_rp_compensated))
}

#[cfg(test)]
mod tests;
