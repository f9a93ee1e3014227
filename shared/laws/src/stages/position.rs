//! The position stage (PX4 `MulticopterPositionControl::Run`, minus I/O): `dt` from sample
//! times ([`SampleInterval`]), the velocity-derivative filter, the hover thrust estimate, the
//! takeoff state machine and ramps, the tilt-limit slew, the mission flight task's setpoint
//! ([`MissionTask`], `crate::trajectory::mission_task`), then [`PositionControl`] with PX4's
//! last-valid → failsafe ladder.

use super::Stage;
use super::sample_interval::{DtWindow, SampleInterval};
use super::types::{Sample, VehicleStatus};
use crate::control::control_math::AttitudeSetpoint;
use crate::control::filters::AlphaFilter;
use crate::control::hover_thrust_estimator::{HoverThrustEstimator, HoverThrustEstimatorParams};
use crate::control::position_control::{
    LocalPositionSetpoint, PositionControl, PositionControlError, PositionControlInput,
    PositionControlLimits, PositionControlParams, PositionControlStates, TrajectorySetpoint,
};
use crate::control::takeoff::{Takeoff, TakeoffParams, TakeoffState};
use crate::estimation::LocalPosition;
use crate::estimation::estimator::{ResetDeltas, Resets};
use crate::math::{Vec3, all_finite};
use crate::mission::{OffboardControl, OffboardSetpoint, PositionSetpointTriplet, SetpointKind};
use crate::stages::types::FlightMode;
use crate::trajectory::mission_task::{MissionTask, MissionTaskParams};
use serde::{Deserialize, Serialize};

pub use crate::trajectory::mission_task::MissionTrajectory;

/// Position stage configuration (SI; PX4 names in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionStageParams {
    /// The law's gains and options.
    pub control: PositionControlParams,
    /// Takeoff state machine.
    pub takeoff: TakeoffParams,
    /// Hover thrust estimator; `None` keeps MPC_THR_HOVER.
    pub hover_thrust_estimator: Option<HoverThrustEstimatorParams>,
    /// Tilt limit before takeoff [rad] (MPC_TILTMAX_LND).
    pub tilt_max_land: f32,
    /// Velocity-derivative low-pass cutoff [Hz] (MPC_VELD_LP).
    pub vel_deriv_cutoff_hz: f32,
    /// The mission flight task: speed and tilt limits, the setpoint generation.
    pub mission: MissionTaskParams,
}

/// Inputs of one position step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInputs {
    /// Local position of this step (the trigger).
    pub local_position: Sample<LocalPosition>,
    /// Latest setpoint triplet.
    pub setpoint: Option<Sample<PositionSetpointTriplet>>,
    /// Latest vehicle status.
    pub status: Option<Sample<VehicleStatus>>,
    /// Latest offboard setpoint (flown while the commander is in Offboard).
    pub offboard: Option<Sample<OffboardSetpoint>>,
}

/// What the position stage publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionOutputs {
    /// Attitude setpoint for the attitude loop.
    pub attitude_setpoint: AttitudeSetpoint,
    /// The executed setpoint (telemetry).
    pub local_setpoint: LocalPositionSetpoint,
    /// Takeoff state (telemetry).
    pub takeoff_state: TakeoffState,
    /// Hover thrust in use.
    pub hover_thrust: f32,
    /// The law rejected its input and a fallback setpoint was flown (armed: on the ground
    /// before the first valid estimate nothing flies, and that is no failsafe).
    pub failsafe: bool,
}

/// How long a last valid setpoint may stand in for an invalid one [ns] (PX4: 200 ms).
const LAST_VALID_TIMEOUT_NS: u64 = 200_000_000;
/// Tilt-limit slew rate [rad/s] (PX4 `MulticopterPositionControl`).
const TILT_SLEW_RATE: f32 = 0.2;

/// Position stage state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PositionStage {
    params: PositionStageParams,
    control: PositionControl,
    takeoff: Takeoff,
    hte: Option<HoverThrustEstimator>,
    vel_deriv: AlphaFilter<Vec3>,
    /// `dt` of the law, from the local position samples' times.
    interval: SampleInterval,
    /// The velocity estimate of the last step (its derivative's last sample).
    last_velocity: Option<Vec3>,
    tilt_limit: f32,
    /// The mission flight task: the trajectory setpoint of the current item.
    mission: MissionTask,
    last_valid: Option<(u64, TrajectorySetpoint)>,
    last_thrust: Vec3,
    /// A cold restart: on the first step, an armed and airborne vehicle is in flight.
    resume_in_flight: bool,
    /// The estimate's reset counters at the last step.
    last_resets: Option<Resets>,
}

impl PositionStage {
    /// Applies a ground station's gain change between two steps (PX4 `parameter_update`):
    /// the gains and the horizontal speeds (MPC_XY_VEL_MAX, MPC_XY_CRUISE) only;
    /// integrators, setpoints and the hover thrust estimate stay.
    pub fn retune(&mut self, tuning: &crate::stages::types::Tuning) {
        self.params.control.gain_pos_p = tuning.position_p;
        self.mission.set_position_gain(tuning.position_p);
        self.params.control.gain_vel_p = tuning.velocity_p;
        self.params.control.gain_vel_i = tuning.velocity_i;
        self.params.control.gain_vel_d = tuning.velocity_d;
        self.control.set_gains(
            tuning.position_p,
            tuning.velocity_p,
            tuning.velocity_i,
            tuning.velocity_d,
        );
        self.params.mission.vel_xy_max = tuning.vel_xy_max;
        self.params.mission.cruise_speed = tuning.cruise_speed;
        self.mission
            .set_speeds(tuning.vel_xy_max, tuning.cruise_speed);
    }

    /// The position law's tuning in use.
    pub fn control_params(&self) -> &crate::control::position_control::PositionControlParams {
        self.control.params()
    }

    /// A stage on the ground, disarmed.
    pub fn new(params: PositionStageParams) -> Self {
        Self {
            params,
            control: PositionControl::new(&params.control),
            takeoff: Takeoff::new(params.takeoff),
            hte: params
                .hover_thrust_estimator
                .map(|p| HoverThrustEstimator::new(p, params.control.hover_thrust)),
            vel_deriv: {
                let mut f = AlphaFilter::new();
                f.set_time_constant_from_cutoff(params.vel_deriv_cutoff_hz);
                f
            },
            interval: SampleInterval::new(DtWindow::POSITION),
            last_velocity: None,
            tilt_limit: params.tilt_max_land,
            mission: MissionTask::new(params.mission),
            last_valid: None,
            last_thrust: Vec3::zeros(),
            resume_in_flight: false,
            last_resets: None,
        }
    }

    /// A cold restart (no checkpoint): if the first step finds the vehicle armed and
    /// airborne, it is flying — not spooling up for a takeoff, which would cut its thrust.
    pub fn resume_cold(&mut self) {
        self.resume_in_flight = true;
    }

    /// PX4's ladder: retry with the last valid setpoint if younger than 200 ms, else a
    /// failsafe setpoint — stop horizontally and descend at the landing speed when the
    /// velocity is known, otherwise a gentle downward acceleration.
    fn fallback(
        &mut self,
        t: u64,
        states: &PositionControlStates,
        limits: PositionControlLimits,
        lp: &LocalPosition,
        dt: f32,
    ) -> crate::control::position_control::PositionControlOutput {
        let retry = self
            .last_valid
            .filter(|(t0, _)| t.saturating_sub(*t0) < LAST_VALID_TIMEOUT_NS);
        if let Some((_, sp)) = retry
            && let Ok(out) = self.control.update(
                &PositionControlInput {
                    setpoint: sp,
                    states: *states,
                    limits,
                },
                dt,
            )
        {
            return out;
        }
        let p = self.params;
        let failsafe_limits = PositionControlLimits {
            vel_horizontal: p.mission.vel_xy_max,
            vel_up: p.mission.vel_up_max,
            vel_down: p.mission.vel_down_max,
            ..limits
        };
        let sp = if lp.v_xy_valid && lp.v_z_valid && all_finite(&lp.velocity) {
            TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, p.mission.land_speed), f32::NAN)
        } else {
            TrajectorySetpoint::acceleration(Vec3::new(0.0, 0.0, 0.3), f32::NAN)
        };
        let mut states = *states;
        if !all_finite(&states.acceleration) {
            states.acceleration = Vec3::zeros();
        }
        match self.control.update(
            &PositionControlInput {
                setpoint: sp,
                states,
                limits: failsafe_limits,
            },
            dt,
        ) {
            Ok(out) => out,
            Err(
                PositionControlError::InvalidInput
                | PositionControlError::InvalidDt
                | PositionControlError::NonFiniteOutput,
            ) => {
                // Nothing is computable: level attitude at hover-ish thrust is the least bad.
                let thrust = Vec3::new(0.0, 0.0, -self.control.hover_thrust() * 0.9);
                crate::control::position_control::PositionControlOutput {
                    local_position_setpoint: self.control.local_position_setpoint(),
                    attitude_setpoint: AttitudeSetpoint {
                        q_d: crate::math::quat_from_euler321(
                            0.0,
                            0.0,
                            if lp.heading.is_finite() {
                                lp.heading
                            } else {
                                0.0
                            },
                        ),
                        thrust_body: thrust,
                        yaw_sp_move_rate: 0.0,
                    },
                }
            }
        }
    }

    /// An offboard attitude or body-rate setpoint: the position loop stands aside (its
    /// integrator reset) and hands the attitude and thrust on; a rate setpoint's attitude is
    /// the vehicle's own, the attitude stage flies its rates.
    fn attitude_offboard(
        &mut self,
        o: &OffboardSetpoint,
        armed: bool,
        lp: &LocalPosition,
    ) -> PositionOutputs {
        self.control.reset_integral();
        self.mission.stand_aside();
        self.last_valid = None;
        let q_d = if o.control == OffboardControl::Attitude {
            o.attitude
        } else {
            crate::math::quat_from_euler321(0.0, 0.0, lp.heading)
        };
        let thrust = if armed { o.thrust_body } else { Vec3::zeros() };
        self.last_thrust = thrust;
        PositionOutputs {
            attitude_setpoint: AttitudeSetpoint {
                q_d,
                thrust_body: thrust,
                yaw_sp_move_rate: if o.yawspeed.is_finite() {
                    o.yawspeed
                } else {
                    0.0
                },
            },
            local_setpoint: self.control.local_position_setpoint(),
            takeoff_state: self.takeoff.state(),
            hover_thrust: self.control.hover_thrust(),
            failsafe: false,
        }
    }

    /// The tilt limit, slewed towards MPC_TILTMAX_AIR in flight and MPC_TILTMAX_LND before.
    /// The estimate was reset (PX4 `MulticopterPositionControl` and FlightTaskAuto's
    /// estimator-reset handlers): everything held in the estimate's frame moves with it — the
    /// last velocity (so the D term sees no step), the last valid setpoint and the mission
    /// task's trajectory.
    fn follow_reset(&mut self, d: &ResetDeltas) {
        if let Some(v) = self.last_velocity.as_mut() {
            *v += d.velocity();
        }
        if let Some((_, sp)) = self.last_valid.as_mut() {
            *sp = sp.moved_by(d.position(), d.velocity(), d.heading);
        }
        self.mission.follow_reset(d);
    }

    fn slew_tilt_limit(&mut self, flying: bool, dt: f32) -> f32 {
        let p = self.params;
        let target = if flying {
            p.mission.tilt_max_air
        } else {
            p.tilt_max_land
        };
        let step = TILT_SLEW_RATE * dt;
        self.tilt_limit = target.clamp(self.tilt_limit - step, self.tilt_limit + step);
        self.tilt_limit
    }

    fn velocity_derivative(&mut self, vel: &Vec3, dt: f32) -> Vec3 {
        match self.last_velocity {
            Some(v0) if all_finite(vel) && all_finite(&v0) => {
                self.vel_deriv.update_with_dt((vel - v0) / dt, dt)
            }
            _ => {
                self.vel_deriv.reset(Vec3::zeros());
                Vec3::zeros()
            }
        }
    }

    fn update_hover_thrust(&mut self, in_flight: bool, lp: &LocalPosition, dt: f32) {
        let Some(hte) = self.hte.as_mut() else { return };
        if !in_flight {
            hte.reset(self.params.control.hover_thrust);
            self.control
                .update_hover_thrust(self.params.control.hover_thrust);
            return;
        }
        let thrust = -self.last_thrust.z;
        hte.update(
            thrust,
            lp.acceleration.z,
            lp.velocity.z,
            lp.velocity.xy().norm(),
            dt,
        );
        if hte.valid() {
            self.control.update_hover_thrust(hte.hover_thrust());
        }
    }
}

/// The offboard setpoint the step flies: the latest one while the commander is in Offboard
/// (PX4: the trajectory setpoint goes to the position controller as sent, under its default
/// limits; an attitude or rate setpoint bypasses it).
fn offboard_flown(inputs: &PositionInputs, status: &VehicleStatus) -> Option<OffboardSetpoint> {
    inputs
        .offboard
        .map(|s| s.value)
        .filter(|o| status.mode == FlightMode::Offboard && o.control != OffboardControl::None)
}

/// Takeoff is wanted when the setpoint is more than 0.2 m above the vehicle (PX4
/// `FlightTaskAuto` `_checkTakeoff`).
fn want_takeoff(triplet: &PositionSetpointTriplet, lp: &LocalPosition) -> bool {
    let c = triplet.current;
    c.valid
        && matches!(
            c.kind,
            SetpointKind::Takeoff | SetpointKind::Position | SetpointKind::Loiter
        )
        && c.position.z + 0.2 < lp.position.z
}

impl Stage for PositionStage {
    type Inputs = PositionInputs;
    type Outputs = PositionOutputs;

    /// One position step.
    fn step(&mut self, inputs: &PositionInputs) -> PositionOutputs {
        let p = self.params;
        let lp = inputs.local_position.value;
        let t = inputs.local_position.timestamp_ns;
        let dt = self.interval.next(t);
        if let Some(before) = self.last_resets.replace(lp.resets) {
            let d = lp.resets.since(&before);
            if !d.is_none() {
                self.follow_reset(&d);
            }
        }
        let vel_dot = self.velocity_derivative(&lp.velocity, dt);
        self.last_velocity = Some(lp.velocity);
        let status = inputs.status.map(|s| s.value).unwrap_or_default();
        let triplet = inputs.setpoint.map(|s| s.value).unwrap_or_default();

        if core::mem::take(&mut self.resume_in_flight)
            && status.armed
            && !status.land.landed
            && !status.land.maybe_landed
        {
            self.takeoff.assume_flight(t);
            self.tilt_limit = p.mission.tilt_max_air;
        }
        let offboard = offboard_flown(inputs, &status);
        let want_takeoff = match offboard {
            Some(o) => o.wants_takeoff(lp.position.z),
            None => want_takeoff(&triplet, &lp),
        };
        self.takeoff
            .update_state(status.armed, status.land.landed, want_takeoff, t);
        let flying = self.takeoff.state() >= TakeoffState::Flight;
        let not_taken_off = self.takeoff.state() < TakeoffState::Rampup;

        self.update_hover_thrust(flying && !status.land.landed, &lp, dt);

        if let Some(o) = offboard.filter(|o| !o.control.is_trajectory()) {
            return self.attitude_offboard(&o, status.armed, &lp);
        }
        let (mut setpoint, mut limits) = match offboard {
            Some(o) => {
                self.mission.stand_aside();
                (o.trajectory_setpoint(), self.mission.offboard_limits())
            }
            None => self.mission.update(&triplet, &lp, dt),
        };
        limits.vel_up = self
            .takeoff
            .update_ramp(dt, limits.vel_up)
            .min(p.mission.vel_up_max);
        limits.tilt = self.slew_tilt_limit(flying, dt);
        limits.thr_min = if flying { p.mission.thr_min } else { 0.0 };

        if not_taken_off || (flying && status.land.ground_contact) {
            // High downward acceleration: minimum thrust, and no integrator wind-up.
            setpoint = TrajectorySetpoint::idle();
            self.control.reset_integral();
        }
        let states = PositionControlStates {
            position: lp.position,
            velocity: lp.velocity,
            acceleration: vel_dot,
            yaw: lp.heading,
        };
        let mut failsafe = false;
        let out = match self.control.update(
            &PositionControlInput {
                setpoint,
                states,
                limits,
            },
            dt,
        ) {
            Ok(out) => {
                self.last_valid = Some((t, setpoint));
                out
            }
            Err(_) => {
                failsafe = true;
                self.fallback(t, &states, limits, &lp, dt)
            }
        };
        self.last_thrust = out.local_position_setpoint.thrust;
        PositionOutputs {
            attitude_setpoint: out.attitude_setpoint,
            local_setpoint: out.local_position_setpoint,
            takeoff_state: self.takeoff.state(),
            hover_thrust: self.control.hover_thrust(),
            failsafe: failsafe && status.armed,
        }
    }
}

#[cfg(test)]
#[path = "position/tests.rs"]
mod tests;
