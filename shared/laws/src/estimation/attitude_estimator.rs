//! Attitude from gyro, accelerometer and magnetometer: the nonlinear complementary filter of
//! PX4's `attitude_estimator_q` (Mahony et al. 2008). The accelerometer corrects tilt (after
//! removing the acceleration implied by GPS velocity changes, ATT_ACC_COMP), the magnetometer
//! corrects heading only, and the integral of the correction estimates the gyro bias.

use crate::math::{
    FLT_EPSILON, Mat3, ONE_G, Quat, Vec3, quat_from_dcm, quat_from_euler321, quat_normalized,
    rotate_vector, rotate_vector_inverse, wrap_pi,
};
use serde::{Deserialize, Serialize};

/// Tuning of the attitude filter (ATT_* parameters of `attitude_estimator_q`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeEstimatorParams {
    /// Accelerometer correction weight [1/s] (ATT_W_ACC).
    pub w_accel: f32,
    /// Magnetometer correction weight [1/s] (ATT_W_MAG).
    pub w_mag: f32,
    /// Gyro bias estimation weight [1/s] (ATT_W_GYRO_BIAS).
    pub w_gyro_bias: f32,
    /// Gyro bias limit [rad/s] (ATT_BIAS_MAX).
    pub bias_max: f32,
    /// Magnetic declination [rad] (ATT_MAG_DECL), positive east.
    pub mag_declination: f32,
}

impl Default for AttitudeEstimatorParams {
    fn default() -> Self {
        Self {
            w_accel: 0.2,
            w_mag: 0.1,
            w_gyro_bias: 0.1,
            bias_max: 0.05,
            mag_declination: 0.0,
        }
    }
}

/// Complementary attitude filter state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AttitudeEstimator {
    params: AttitudeEstimatorParams,
    q: Quat,
    gyro_bias: Vec3,
    initialized: bool,
}

impl AttitudeEstimator {
    /// A filter waiting for its first accelerometer and magnetometer samples.
    pub fn new(params: AttitudeEstimatorParams) -> Self {
        Self {
            params,
            q: Quat::identity(),
            gyro_bias: Vec3::zeros(),
            initialized: false,
        }
    }

    /// `true` once initialised from accelerometer and magnetometer.
    pub fn initialized(&self) -> bool {
        self.initialized
    }

    /// Current attitude estimate (body FRD → NED).
    pub fn attitude(&self) -> Quat {
        self.q
    }

    /// Correction added to the gyro (the negated gyro bias estimate) [rad/s].
    pub fn gyro_bias_correction(&self) -> Vec3 {
        self.gyro_bias
    }

    /// Initialises from gravity and the magnetic field: body "down" from the accelerometer,
    /// magnetic north from the horizontal part of the field, then rotated by the declination.
    /// Returns `false` (and stays uninitialised) for degenerate or non-finite vectors.
    pub fn initialize(&mut self, accel: &Vec3, mag: &Vec3) -> bool {
        let down = -accel;
        if down.norm().is_nan() || down.norm() <= FLT_EPSILON || !mag.iter().all(|c| c.is_finite())
        {
            return false;
        }
        let k = down.normalize();
        let i = mag - k * k.dot(mag);
        if i.norm().is_nan() || i.norm() <= FLT_EPSILON {
            return false;
        }
        let i = i.normalize();
        let j = k.cross(&i);
        // Rows are the world axes (magnetic north, east, down) expressed in the body frame.
        let r = Mat3::from_rows(&[i.transpose(), j.transpose(), k.transpose()]);
        let q_mag = quat_from_dcm(&r);
        let q = quat_from_euler321(0.0, 0.0, self.params.mag_declination) * q_mag;
        if !q.coords.iter().all(|c| c.is_finite()) {
            return false;
        }
        self.q = quat_normalized(&q);
        self.initialized = true;
        true
    }

    /// One filter update with raw gyro `gyro` [rad/s], accelerometer `accel` [m/s²], an optional
    /// magnetometer sample [gauss] and the vehicle acceleration `accel_ned` [m/s²] to remove
    /// from the accelerometer (from GPS velocity). `dt` [s].
    pub fn update(
        &mut self,
        gyro: &Vec3,
        accel: &Vec3,
        mag: Option<&Vec3>,
        accel_ned: &Vec3,
        dt: f32,
    ) {
        let p = self.params;
        let mut corr = Vec3::zeros();
        if let Some(mag) = mag {
            let mag_earth = rotate_vector(&self.q, mag);
            let mag_err = wrap_pi(mag_earth.y.atan2(mag_earth.x) - p.mag_declination);
            if mag_err.is_finite() {
                corr += rotate_vector_inverse(&self.q, &Vec3::new(0.0, 0.0, -mag_err)) * p.w_mag;
            }
        }
        // Predicted "down" in the body frame; the compensated accelerometer points "up".
        let k = rotate_vector_inverse(&self.q, &Vec3::z());
        let specific = accel - rotate_vector_inverse(&self.q, accel_ned);
        let norm = specific.norm();
        // Only trust the accelerometer near 1 g (PX4 gates at ±10 %).
        if norm > 0.9 * ONE_G && norm < 1.1 * ONE_G {
            corr += k.cross(&(specific / norm)) * p.w_accel;
        }
        if corr.iter().all(|c| c.is_finite()) {
            self.gyro_bias += corr * (p.w_gyro_bias * dt);
            self.gyro_bias = self.gyro_bias.map(|b| b.clamp(-p.bias_max, p.bias_max));
        }
        let rates = gyro + self.gyro_bias;
        let omega = rates + corr;
        if !omega.iter().all(|c| c.is_finite()) || dt.is_nan() || dt <= 0.0 {
            return;
        }
        // q̇ = ½ q ⊗ (0, ω)
        let dq = self.q * Quat::new(0.0, omega.x, omega.y, omega.z) * 0.5;
        let q = quat_normalized(&(self.q + dq * dt));
        if q.coords.iter().all(|c| c.is_finite()) {
            self.q = q;
        }
    }
}
