//! The output predictor (PX4 EKF2 `output_predictor.cpp`, `Ekf::calculateOutputStates` and
//! `correctOutputStates`): the filter runs EKF2_DELAY_MAX behind, so the controllers are
//! given a copy of the state integrated forward with every IMU sample, pulled towards the
//! filter's delayed state by a complementary correction: the attitude by the angle error over
//! the delay, velocity and position by PI gains of EKF2_TAU_VEL and EKF2_TAU_POS.

use super::ring::Ring;
use crate::math::{ONE_G, Quat, Vec3, quat_inverse, quat_normalized, rotate_vector};
use serde::{Deserialize, Serialize};

/// Output states kept: one per filter period over EKF2_DELAY_MAX (20), with room.
pub const OUTPUT_BUFFER: usize = 24;

/// One output state, stamped with the time of the IMU delta it ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutputSample {
    /// Time [ns].
    pub time_ns: u64,
    /// Attitude, body FRD → NED.
    pub q: Quat,
    /// Velocity, NED [m/s].
    pub v: Vec3,
    /// Position, NED [m].
    pub p: Vec3,
}

impl Default for OutputSample {
    fn default() -> Self {
        Self {
            time_ns: 0,
            q: Quat::identity(),
            v: Vec3::zeros(),
            p: Vec3::zeros(),
        }
    }
}

/// The rotation of a small rotation vector `θ` (exact: axis θ/|θ|, angle |θ|).
pub fn quat_from_rotation_vector(theta: &Vec3) -> Quat {
    let angle = theta.norm();
    if angle < 1e-7 {
        return quat_normalized(&Quat::new(1.0, 0.5 * theta.x, 0.5 * theta.y, 0.5 * theta.z));
    }
    let (s, c) = (0.5 * angle).sin_cos();
    let axis = theta / angle;
    Quat::new(c, s * axis.x, s * axis.y, s * axis.z)
}

/// The rotation vector, in `from`'s body frame, that turns `from` into `to`:
/// 2 · vec(from⁻¹ ⊗ to), the shorter way round (`to = from ⊗ Exp(θ)`).
pub fn body_rotation_error(from: &Quat, to: &Quat) -> Vec3 {
    let e = quat_inverse(from) * to;
    let sign = if e.w < 0.0 { -1.0 } else { 1.0 };
    Vec3::new(e.i, e.j, e.k) * (2.0 * sign)
}

/// The current state, integrated from the filter's at IMU rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutputPredictor {
    current: OutputSample,
    buffer: Ring<OutputSample, OUTPUT_BUFFER>,
    /// Attitude correction added to each delta angle [rad].
    delta_angle_corr: Vec3,
    vel_err_integ: Vec3,
    pos_err_integ: Vec3,
    /// NED acceleration of the last sample, gravity removed [m/s²].
    acceleration: Vec3,
    /// Bias-corrected body rates of the last sample [rad/s].
    rate: Vec3,
}

impl Default for OutputPredictor {
    fn default() -> Self {
        Self {
            current: OutputSample::default(),
            buffer: Ring::new(),
            delta_angle_corr: Vec3::zeros(),
            vel_err_integ: Vec3::zeros(),
            pos_err_integ: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            rate: Vec3::zeros(),
        }
    }
}

impl OutputPredictor {
    /// Starts over at `q`, `v`, `p`.
    pub fn reset(&mut self, q: Quat, v: Vec3, p: Vec3) {
        *self = Self {
            current: OutputSample {
                time_ns: self.current.time_ns,
                q,
                v,
                p,
            },
            ..Self::default()
        };
    }

    /// Integrates one IMU sample (`gyro`, `accel` over `dt`, biases removed).
    pub fn integrate(
        &mut self,
        dt: f32,
        gyro: &Vec3,
        accel: &Vec3,
        gyro_bias: &Vec3,
        accel_bias: &Vec3,
    ) {
        self.rate = gyro - gyro_bias;
        let dang = self.rate * dt + self.delta_angle_corr;
        let q = self.current.q * quat_from_rotation_vector(&dang);
        self.current.q = quat_normalized(&q);
        let specific = rotate_vector(&self.current.q, &(accel - accel_bias));
        self.acceleration = specific + Vec3::new(0.0, 0.0, ONE_G);
        let v_prev = self.current.v;
        self.current.v += self.acceleration * dt;
        self.current.p += (v_prev + self.current.v) * (0.5 * dt);
    }

    /// Keeps the current state for the filter to compare with once it reaches `time_ns`.
    pub fn record(&mut self, time_ns: u64) {
        self.current.time_ns = time_ns;
        self.buffer.push(self.current);
    }

    /// Pulls the outputs towards the filter's state at `time_ns` (PX4 `correctOutputStates`):
    /// `dt_imu` and `dt_ekf` are the IMU and filter periods [s].
    #[allow(
        clippy::too_many_arguments,
        reason = "PX4's own argument list: the state and its gains"
    )]
    pub fn correct(
        &mut self,
        time_ns: u64,
        q: &Quat,
        v: &Vec3,
        p: &Vec3,
        dt_imu: f32,
        dt_ekf: f32,
        (tau_vel, tau_pos): (f32, f32),
    ) {
        let mut delayed = None;
        while let Some(o) = self.buffer.pop_if(|o| o.time_ns <= time_ns) {
            delayed = Some(o);
        }
        let Some(delayed) = delayed else {
            return;
        };
        let delay = (self.current.time_ns.saturating_sub(time_ns) as f32 * 1e-9).max(dt_imu);
        self.delta_angle_corr = body_rotation_error(&delayed.q, q) * (0.5 * dt_imu / delay);
        let gain = |tau: f32| dt_ekf / tau.clamp(dt_ekf, 10.0);
        let (vel_gain, pos_gain) = (gain(tau_vel), gain(tau_pos));
        let vel_err = v - delayed.v;
        let pos_err = p - delayed.p;
        self.vel_err_integ += vel_err;
        self.pos_err_integ += pos_err;
        let vel_corr = vel_err * vel_gain + self.vel_err_integ * (vel_gain * vel_gain * 0.1);
        let pos_corr = pos_err * pos_gain + self.pos_err_integ * (pos_gain * pos_gain * 0.1);
        self.shift(&vel_corr, &pos_corr);
    }

    /// Moves every output (buffered and current) by `dv` and `dp`: a correction, or a reset of
    /// the filter's velocity or position.
    pub fn shift(&mut self, dv: &Vec3, dp: &Vec3) {
        for o in self.buffer.iter_mut() {
            o.v += dv;
            o.p += dp;
        }
        self.current.v += dv;
        self.current.p += dp;
    }

    /// The current state.
    pub fn current(&self) -> &OutputSample {
        &self.current
    }

    /// NED acceleration of the last sample, gravity removed [m/s²].
    pub fn acceleration(&self) -> Vec3 {
        self.acceleration
    }

    /// Bias-corrected body rates of the last sample [rad/s].
    pub fn rate(&self) -> Vec3 {
        self.rate
    }
}
