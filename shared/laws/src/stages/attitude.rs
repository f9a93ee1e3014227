//! The attitude stage (PX4 `mc_att_control` + `mc_rate_control`, minus I/O): the attitude
//! law on every attitude estimate (200 Hz), the rate law on every angular-velocity sample
//! (800 Hz) with the allocator's saturation feedback, the landed freeze, the integrator reset
//! when disarmed, the 2 Hz yaw-torque low-pass and the NaN sanitising of the wrapper.
//!
//! Failsafes (inputs withheld by the harness when stale): no attitude setpoint after one was
//! received → level at the current heading with `failsafe_thrust` (slow descent); no attitude
//! estimate → the last rate setpoint is kept; no allocator status → no saturation freeze.

use super::Stage;
use super::sample_interval::{DtWindow, SampleInterval};
use super::types::{Sample, TorqueThrustSetpoint, VehicleStatus};
use crate::control::allocation::AllocatorStatus;
use crate::control::attitude_control::{AttitudeControl, AttitudeControlParams};
use crate::control::control_math::AttitudeSetpoint;
use crate::control::filters::AlphaFilter;
use crate::control::rate_control::{RateControl, RateControlInput, RateControlParams};
use crate::estimation::{AngularVelocity, AttitudeEstimate};
use crate::math::{Euler321, Vec3, quat_from_euler321};
use crate::mission::{OffboardControl, OffboardSetpoint};
use crate::stages::types::FlightMode;
use serde::{Deserialize, Serialize};

/// Attitude stage configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeStageParams {
    /// Attitude law.
    pub attitude: AttitudeControlParams,
    /// Rate law.
    pub rate: RateControlParams,
    /// Yaw torque low-pass cutoff [Hz] (MC_YAW_TQ_CUTOFF).
    pub yaw_torque_cutoff_hz: f32,
    /// Collective thrust of the failsafe used when the attitude setpoint stops arriving in
    /// flight (a slow, level descent: 0.9 × MPC_THR_HOVER by default).
    pub failsafe_thrust: f32,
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
    /// Latest offboard setpoint: its body rates are flown in Offboard (PX4
    /// `vehicle_rates_setpoint` from the MAVLink receiver), the attitude loop standing aside.
    pub offboard: Option<Sample<OffboardSetpoint>>,
}

/// Attitude stage state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AttitudeStage {
    attitude: AttitudeControl,
    rate: RateControl,
    yaw_torque: AlphaFilter<f32>,
    rates_sp: Vec3,
    thrust_sp: Vec3,
    last_attitude_step: Option<u64>,
    /// `dt` of the rate law, from the angular velocity samples' times.
    rate_interval: SampleInterval,
    had_setpoint: bool,
    failsafe_thrust: f32,
    failsafe_steps: u64,
    on_failsafe: bool,
}

impl AttitudeStage {
    /// Applies a ground station's gain change between two steps (PX4 `parameter_update`):
    /// the laws' tuning; the rate integrator stays.
    pub fn retune(&mut self, tuning: &crate::stages::types::Tuning) {
        self.attitude.set_params(&tuning.attitude);
        self.rate.set_params(&tuning.rate);
    }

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
            rate_interval: SampleInterval::new(DtWindow::RATE),
            had_setpoint: false,
            failsafe_thrust: params.failsafe_thrust,
            failsafe_steps: 0,
            on_failsafe: false,
        }
    }

    /// `true` while the attitude law flies the failsafe setpoint (level, slow descent).
    pub fn on_failsafe(&self) -> bool {
        self.on_failsafe
    }

    /// Attitude-law steps run on the failsafe setpoint (telemetry).
    pub fn failsafe_steps(&self) -> u64 {
        self.failsafe_steps
    }

    /// Current body-rate setpoint [rad/s] (telemetry).
    pub fn rates_setpoint(&self) -> Vec3 {
        self.rates_sp
    }
}

impl Stage for AttitudeStage {
    type Inputs = AttitudeInputs;
    type Outputs = TorqueThrustSetpoint;

    /// One step: the attitude law if a new attitude estimate arrived, then the rate law.
    fn step(&mut self, inputs: &AttitudeInputs) -> TorqueThrustSetpoint {
        if let Some(att) = inputs.attitude
            && self.last_attitude_step.is_none_or(|s| att.step > s)
        {
            self.last_attitude_step = Some(att.step);
            self.on_failsafe = inputs.attitude_setpoint.is_none() && self.had_setpoint;
            let sp = match inputs.attitude_setpoint {
                Some(s) => {
                    self.had_setpoint = true;
                    s.value
                }
                // Failsafe: the position loop went silent in flight — level at the current
                // heading with slightly less than hover thrust, a slow descent.
                None if self.had_setpoint => {
                    self.failsafe_steps += 1;
                    let yaw = Euler321::from_quat(&att.value.q).yaw;
                    AttitudeSetpoint {
                        q_d: quat_from_euler321(0.0, 0.0, yaw),
                        thrust_body: Vec3::new(0.0, 0.0, -self.failsafe_thrust),
                        yaw_sp_move_rate: 0.0,
                    }
                }
                // No setpoint yet (on the ground): hold the attitude, no thrust.
                None => AttitudeSetpoint {
                    q_d: att.value.q,
                    thrust_body: Vec3::zeros(),
                    yaw_sp_move_rate: 0.0,
                },
            };
            self.rates_sp = self
                .attitude
                .update(&att.value.q, &sp.q_d, sp.yaw_sp_move_rate);
            self.thrust_sp = sp.thrust_body;
        }
        let status = inputs.status.map(|s| s.value).unwrap_or_default();
        if let Some(o) = inputs.offboard.map(|s| s.value).filter(|o| {
            status.mode == FlightMode::Offboard && o.control == OffboardControl::BodyRate
        }) {
            self.rates_sp = o.body_rates;
            self.thrust_sp = if status.armed {
                o.thrust_body
            } else {
                Vec3::zeros()
            };
        }
        let av = inputs.angular_velocity;
        let t = av.timestamp_ns;
        let dt = self.rate_interval.next(t);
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

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;
    use crate::control::attitude_control::AttitudeControlParams;
    use crate::control::rate_control::RateControlParams;
    use crate::stages::types::VehicleStatus;

    fn params() -> AttitudeStageParams {
        AttitudeStageParams {
            attitude: AttitudeControlParams {
                proportional_gain: Vec3::new(4.0, 4.0, 2.8),
                yaw_weight: 0.4,
                rate_limit: Vec3::new(3.8, 3.8, 3.5),
            },
            rate: RateControlParams {
                gain_p: Vec3::new(0.15, 0.15, 0.2),
                gain_i: Vec3::new(0.2, 0.2, 0.1),
                gain_d: Vec3::new(0.003, 0.003, 0.0),
                gain_ff: Vec3::zeros(),
                gain_k: Vec3::repeat(1.0),
                integrator_limit: Vec3::repeat(0.3),
            },
            yaw_torque_cutoff_hz: 2.0,
            failsafe_thrust: 0.54,
        }
    }

    fn stage() -> AttitudeStage {
        AttitudeStage::new(params())
    }

    fn inputs(step: u64, setpoint: Option<AttitudeSetpoint>) -> AttitudeInputs {
        let t = step * 1_250_000;
        let status = VehicleStatus {
            armed: true,
            ..VehicleStatus::default()
        };
        AttitudeInputs {
            angular_velocity: Sample::new(step, t, AngularVelocity::default()),
            attitude: Some(Sample::new(
                step,
                t,
                AttitudeEstimate {
                    q: quat_from_euler321(0.2, 0.0, 1.0),
                },
            )),
            attitude_setpoint: setpoint.map(|sp| Sample::new(step, t, sp)),
            status: Some(Sample::new(step, t, status)),
            allocator_status: None,
            offboard: None,
        }
    }

    #[test]
    fn before_any_setpoint_there_is_no_thrust() {
        let mut s = stage();
        let out = s.step(&inputs(0, None));
        assert_eq!(out.thrust, Vec3::zeros());
        assert_eq!(s.failsafe_steps(), 0);
    }

    #[test]
    fn a_setpoint_that_stops_arriving_gives_a_level_slow_descent() {
        let mut s = stage();
        let sp = AttitudeSetpoint {
            q_d: quat_from_euler321(0.3, 0.1, 1.0),
            thrust_body: Vec3::new(0.0, 0.0, -0.7),
            yaw_sp_move_rate: 0.0,
        };
        let out = s.step(&inputs(0, Some(sp)));
        assert_eq!(out.thrust, Vec3::new(0.0, 0.0, -0.7));
        let out = s.step(&inputs(4, None));
        assert_eq!(out.thrust, Vec3::new(0.0, 0.0, -0.54));
        assert_eq!(s.failsafe_steps(), 1);
        // Level: the rate setpoint rolls the vehicle (roll 0.2) back towards zero roll.
        assert!(s.rates_setpoint().x < 0.0, "{:?}", s.rates_setpoint());
    }

    #[test]
    fn a_retune_changes_the_gains_between_steps_and_keeps_the_integrator() {
        let sp = AttitudeSetpoint {
            q_d: quat_from_euler321(0.3, 0.1, 1.0),
            thrust_body: Vec3::new(0.0, 0.0, -0.7),
            yaw_sp_move_rate: 0.0,
        };
        let (mut a, mut b) = (stage(), stage());
        for k in 0..40 {
            a.step(&inputs(k, Some(sp)));
            b.step(&inputs(k, Some(sp)));
        }
        let same = crate::stages::types::Tuning {
            revision: 1,
            position_p: Vec3::zeros(),
            velocity_p: Vec3::zeros(),
            velocity_i: Vec3::zeros(),
            velocity_d: Vec3::zeros(),
            attitude: params().attitude,
            rate: params().rate,
            vel_xy_max: 12.0,
            cruise_speed: 5.0,
        };
        // The same gains again: nothing is reset (the integrator carries on).
        b.retune(&same);
        assert_eq!(a.step(&inputs(40, Some(sp))), b.step(&inputs(40, Some(sp))));
        // Twice the roll-rate P gain: a different torque from the next step on.
        let mut hot = same;
        hot.rate.gain_p.x *= 2.0;
        b.retune(&hot);
        let (ta, tb) = (a.step(&inputs(41, Some(sp))), b.step(&inputs(41, Some(sp))));
        assert_ne!(ta.torque.x, tb.torque.x);
        assert_eq!(ta.thrust, tb.thrust);
    }
}
