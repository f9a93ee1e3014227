//! The attitude stage (PX4 `mc_att_control` + `mc_rate_control`, minus I/O): the attitude
//! law on every attitude estimate (200 Hz), the rate law on every angular-velocity sample
//! (800 Hz) with the allocator's saturation feedback, the landed freeze, the integrator reset
//! when disarmed, the 2 Hz yaw-torque low-pass and the NaN sanitising of the wrapper.

use super::types::{Sample, TorqueThrustSetpoint, VehicleStatus};
use crate::control::allocation::AllocatorStatus;
use crate::control::attitude_control::{AttitudeControl, AttitudeControlParams};
use crate::control::control_math::AttitudeSetpoint;
use crate::control::filters::AlphaFilter;
use crate::control::rate_control::{RateControl, RateControlInput, RateControlParams};
use crate::estimation::{AngularVelocity, AttitudeEstimate};
use crate::math::{Vec3, quat_from_euler321};

/// Attitude stage configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeStageParams {
    /// Attitude law.
    pub attitude: AttitudeControlParams,
    /// Rate law.
    pub rate: RateControlParams,
    /// Yaw torque low-pass cutoff [Hz] (MC_YAW_TQ_CUTOFF).
    pub yaw_torque_cutoff_hz: f32,
}

/// Inputs of one attitude-process step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeInputs {
    /// Angular velocity of this step (the trigger).
    pub angular_velocity: Sample<AngularVelocity>,
    /// Attitude estimate (the attitude law runs when it is of this step).
    pub attitude: Option<Sample<AttitudeEstimate>>,
    /// Latest attitude setpoint.
    pub attitude_setpoint: Option<Sample<AttitudeSetpoint>>,
    /// Latest vehicle status.
    pub status: Option<Sample<VehicleStatus>>,
    /// Allocator feedback of an earlier step.
    pub allocator_status: Option<Sample<AllocatorStatus>>,
}

/// Attitude stage state.
#[derive(Debug, Clone)]
pub struct AttitudeStage {
    attitude: AttitudeControl,
    rate: RateControl,
    yaw_torque: AlphaFilter<f32>,
    rates_sp: Vec3,
    thrust_sp: Vec3,
    last_attitude_step: Option<u64>,
    last_rate_time_ns: Option<u64>,
}

impl AttitudeStage {
    /// A stage with zero setpoints.
    pub fn new(params: AttitudeStageParams) -> Self {
        let mut yaw_torque = AlphaFilter::new();
        yaw_torque.set_time_constant_from_cutoff(params.yaw_torque_cutoff_hz);
        Self {
            attitude: AttitudeControl::new(&params.attitude),
            rate: RateControl::new(&params.rate),
            yaw_torque,
            rates_sp: Vec3::zeros(),
            thrust_sp: Vec3::zeros(),
            last_attitude_step: None,
            last_rate_time_ns: None,
        }
    }

    /// Current body-rate setpoint [rad/s] (telemetry).
    pub fn rates_setpoint(&self) -> Vec3 {
        self.rates_sp
    }

    /// One step: the attitude law if a new attitude estimate arrived, then the rate law.
    pub fn step(&mut self, inputs: &AttitudeInputs) -> TorqueThrustSetpoint {
        if let Some(att) = inputs.attitude
            && self.last_attitude_step.is_none_or(|s| att.step > s)
        {
            self.last_attitude_step = Some(att.step);
            let sp = inputs.attitude_setpoint.map_or(
                AttitudeSetpoint {
                    q_d: att.value.q,
                    thrust_body: Vec3::zeros(),
                    yaw_sp_move_rate: 0.0,
                },
                |s| s.value,
            );
            self.rates_sp = self
                .attitude
                .update(&att.value.q, &sp.q_d, sp.yaw_sp_move_rate);
            self.thrust_sp = sp.thrust_body;
        }
        let av = inputs.angular_velocity;
        let t = av.timestamp_ns;
        // dt from sample times, clamped to [0.125, 20] ms (MulticopterRateControl).
        let dt = self.last_rate_time_ns.map_or(0.00125, |t0| {
            (t.saturating_sub(t0) as f32 * 1e-9).clamp(0.000_125, 0.02)
        });
        self.last_rate_time_ns = Some(t);
        let status = inputs.status.map(|s| s.value).unwrap_or_default();
        if !status.armed {
            self.rate.reset_integral();
        }
        let rate = av.value.xyz;
        // A NaN rate setpoint component means "no error on this axis".
        let rate_sp = Vec3::from_fn(|i, _| {
            if self.rates_sp[i].is_finite() {
                self.rates_sp[i]
            } else {
                rate[i]
            }
        });
        let flags = inputs
            .allocator_status
            .map(|s| s.value.saturation_flags())
            .unwrap_or_default();
        let mut torque = self.rate.update(
            &RateControlInput {
                rate,
                rate_sp,
                angular_accel: av.value.xyz_derivative,
                landed: status.land.landed || status.land.maybe_landed,
                saturation_positive: flags.positive,
                saturation_negative: flags.negative,
            },
            dt,
        );
        torque.z = self.yaw_torque.update_with_dt(torque.z, dt);
        let torque = torque.map(|c| if c.is_finite() { c } else { 0.0 });
        let thrust = self.thrust_sp.map(|c| if c.is_finite() { c } else { 0.0 });
        TorqueThrustSetpoint { torque, thrust }
    }
}

/// A level attitude setpoint at `yaw` with zero thrust (used before any setpoint arrives).
pub fn level_setpoint(yaw: f32) -> AttitudeSetpoint {
    AttitudeSetpoint {
        q_d: quat_from_euler321(0.0, 0.0, yaw),
        thrust_body: Vec3::zeros(),
        yaw_sp_move_rate: 0.0,
    }
}
