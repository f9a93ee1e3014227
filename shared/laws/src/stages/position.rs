//! The position stage (PX4 `MulticopterPositionControl::Run` + the mission flight task, minus
//! I/O): dt from sample times, the velocity-derivative filter, the hover thrust estimate, the
//! takeoff state machine and ramps, the tilt-limit slew, the mission-mode setpoint with the
//! seed paper's velocity limits (steps I–III: cruise speed, then PX4 v1.6.5's linear ramp to
//! 0.01 m/s within MPC_TARGET_THRE of a final or loiter waypoint, px4-reference.md §2.4) —
//! or, as `[position] trajectory` selects, v1.6.5's carrot and velocity slew or today's
//! jerk-limited planner ([`crate::trajectory`]) — the heading slew, then [`PositionControl`]
//! with PX4's last-valid → failsafe ladder.

use super::Stage;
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
use crate::math::{Vec3, all_finite, wrap_pi};
use crate::mission::{PositionSetpointTriplet, SetpointKind};
use crate::trajectory::legacy::{
    SlewLimits, carrot_setpoint, get_vel_close, limit_vel_xy_gradually, slew_velocity,
    vel_along_track_passing, yaw_error_acceleration_limit,
};
use crate::trajectory::{PositionSmoothing, PositionSmoothingParams, emergency_braking};
use serde::{Deserialize, Serialize};

/// Position stage configuration (SI; PX4 names in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionStageParams {
    /// The law's gains and options.
    pub control: PositionControlParams,
    /// Takeoff state machine.
    pub takeoff: TakeoffParams,
    /// Hover thrust estimator; `None` keeps MPC_THR_HOVER.
    pub hover_thrust_estimator: Option<HoverThrustEstimatorParams>,
    /// Tilt limit in flight [rad] (MPC_TILTMAX_AIR).
    pub tilt_max_air: f32,
    /// Tilt limit before takeoff [rad] (MPC_TILTMAX_LND).
    pub tilt_max_land: f32,
    /// Minimum collective thrust in flight (MPC_THR_MIN).
    pub thr_min: f32,
    /// Maximum thrust (MPC_THR_MAX).
    pub thr_max: f32,
    /// Horizontal speed limit [m/s] (MPC_XY_VEL_MAX).
    pub vel_xy_max: f32,
    /// Upward speed limit [m/s] (MPC_Z_VEL_MAX_UP).
    pub vel_up_max: f32,
    /// Downward speed limit [m/s] (MPC_Z_VEL_MAX_DN).
    pub vel_down_max: f32,
    /// Mission cruise speed [m/s] (MPC_XY_CRUISE).
    pub cruise_speed: f32,
    /// Climb speed in missions [m/s] (MPC_Z_V_AUTO_UP).
    pub auto_up_speed: f32,
    /// Descent speed in missions [m/s] (MPC_Z_V_AUTO_DN).
    pub auto_down_speed: f32,
    /// Takeoff climb speed [m/s] (MPC_TKO_SPEED).
    pub takeoff_speed: f32,
    /// Final landing speed [m/s] (MPC_LAND_SPEED).
    pub land_speed: f32,
    /// Below this height descend slower [m] (MPC_LAND_ALT1).
    pub land_alt1: f32,
    /// Below this height descend at the landing speed [m] (MPC_LAND_ALT2).
    pub land_alt2: f32,
    /// Radius of the v1.6.5 slow-down towards the final waypoint [m] (MPC_TARGET_THRE).
    pub target_threshold: f32,
    /// Heading slew rate in missions [rad/s] (MPC_YAWRAUTO_MAX).
    pub yaw_rate_auto_max: f32,
    /// Velocity-derivative low-pass cutoff [Hz] (MPC_VELD_LP).
    pub vel_deriv_cutoff_hz: f32,
    /// How mission position setpoints are generated (`[position] trajectory`).
    pub trajectory: MissionTrajectory,
    /// The jerk-limited planner's limits (the "px4" trajectory; its vertical limits are the
    /// upward ones, swapped for the downward ones while the target is below).
    pub smoothing: PositionSmoothingParams,
    /// Upward acceleration of the planner [m/s²] (MPC_ACC_UP_MAX).
    pub acc_up_max: f32,
    /// Downward acceleration of the planner [m/s²] (MPC_ACC_DOWN_MAX).
    pub acc_down_max: f32,
    /// The "v1.6.5" trajectory's velocity slew (MPC_ACC_HOR_MAX, MPC_DEC_HOR_MAX, and the
    /// vertical limits).
    pub slew: SlewLimits,
    /// The "v1.6.5" trajectory's speed at a 90° corner [m/s] (MPC_CRUISE_90, v1.7).
    pub cruise_90: f32,
    /// Heading error above which the "v1.6.5" trajectory speeds up at only 0.5 m/s² [rad]
    /// (MIS_YAW_ERR).
    pub yaw_error_max: f32,
}

crate::named_enum! {
    /// How the mission flight task turns the setpoint triplet into a trajectory setpoint
    /// (`[position] trajectory`, a mission file's `trajectory`).
    #[derive(Debug, Default, Serialize, Deserialize)]
    pub enum MissionTrajectory: "mission setpoint generation" {
        /// The waypoint itself as the position setpoint, at the speed the seed paper's steps
        /// I–III allow (cruise, then v1.6.5's linear ramp near a final waypoint).
        Step => "step",
        /// PX4 v1.6.5, the seed paper's version: the carrot on the unit sphere along the leg
        /// (with the feed-forward towards the next leg), steps I–III on the velocity setpoint
        /// near a stop and v1.7's corner speed near a waypoint passed, then the slew (held to
        /// 0.5 m/s² while the heading is off); the velocity setpoint feeds the controller.
        V165 => "v1.6.5",
        /// Today's PX4 (FlightTaskAuto + PositionSmoothing): a jerk-limited trajectory through the
        /// waypoints with corner speeds; position, velocity and acceleration feed the controller.
        #[default]
        Px4 => "px4",
    }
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
    /// The law rejected its input and a fallback setpoint was used.
    pub failsafe: bool,
}

/// How long a last valid setpoint may stand in for an invalid one [ns] (PX4: 200 ms).
const LAST_VALID_TIMEOUT_NS: u64 = 200_000_000;
/// A next waypoint closer than this to the current one is a hold there, not a leg [m]
/// ("v1.6.5" trajectory).
const LEG_MIN_LENGTH: f32 = 0.1;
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
    last: Option<(u64, Vec3)>,
    tilt_limit: f32,
    yaw_sp: f32,
    hold_position: Option<Vec3>,
    last_valid: Option<(u64, TrajectorySetpoint)>,
    last_thrust: Vec3,
    /// A cold restart: on the first step, an armed and airborne vehicle is in flight.
    resume_in_flight: bool,
    /// The jerk-limited planner ("px4" trajectory), and whether it is tracking (it restarts
    /// from the vehicle's state whenever a position item follows anything else).
    planner: PositionSmoothing,
    planner_active: bool,
    emergency_braking: bool,
    /// The "v1.6.5" trajectory's last position and velocity setpoints (restart from the
    /// vehicle's state whenever a position item follows anything else).
    legacy_setpoint: Option<Vec3>,
    legacy_velocity: Option<Vec3>,
}

impl PositionStage {
    /// Applies a ground station's gain change between two steps (PX4 `parameter_update`):
    /// the gains only; integrators, setpoints and the hover thrust estimate stay.
    pub fn retune(&mut self, tuning: &crate::stages::types::Tuning) {
        self.params.control.gain_pos_p = tuning.position_p;
        self.params.control.gain_vel_p = tuning.velocity_p;
        self.params.control.gain_vel_i = tuning.velocity_i;
        self.params.control.gain_vel_d = tuning.velocity_d;
        self.control.set_gains(
            tuning.position_p,
            tuning.velocity_p,
            tuning.velocity_i,
            tuning.velocity_d,
        );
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
            last: None,
            tilt_limit: params.tilt_max_land,
            yaw_sp: f32::NAN,
            hold_position: None,
            last_valid: None,
            last_thrust: Vec3::zeros(),
            resume_in_flight: false,
            planner: PositionSmoothing::new(params.smoothing),
            planner_active: false,
            emergency_braking: false,
            legacy_setpoint: None,
            legacy_velocity: None,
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
            vel_horizontal: p.vel_xy_max,
            vel_up: p.vel_up_max,
            vel_down: p.vel_down_max,
            ..limits
        };
        let sp = if lp.v_xy_valid && lp.v_z_valid && all_finite(&lp.velocity) {
            TrajectorySetpoint::velocity(Vec3::new(0.0, 0.0, p.land_speed), f32::NAN)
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

    fn velocity_derivative(&mut self, vel: &Vec3, dt: f32) -> Vec3 {
        match self.last {
            Some((_, v0)) if all_finite(vel) && all_finite(&v0) => {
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

    /// The mission flight task: trajectory setpoint and speed limits for the current item.
    fn mission_setpoint(
        &mut self,
        triplet: &PositionSetpointTriplet,
        lp: &LocalPosition,
        dt: f32,
    ) -> (TrajectorySetpoint, PositionControlLimits) {
        let p = self.params;
        let mut limits = PositionControlLimits {
            vel_horizontal: p.vel_xy_max,
            vel_up: p.auto_up_speed,
            vel_down: p.auto_down_speed.min(p.vel_down_max),
            thr_min: p.thr_min,
            thr_max: p.thr_max,
            tilt: p.tilt_max_air,
        };
        let current = triplet.current;
        let planning = p.trajectory == MissionTrajectory::Px4
            && current.valid
            && matches!(current.kind, SetpointKind::Position | SetpointKind::Loiter);
        if !planning {
            // The planner restarts from the vehicle's state at the next position item.
            self.planner_active = false;
        }
        if !(p.trajectory == MissionTrajectory::V165
            && current.valid
            && matches!(current.kind, SetpointKind::Position | SetpointKind::Loiter))
        {
            self.legacy_setpoint = None;
            self.legacy_velocity = None;
        }
        if !current.valid || current.kind == SetpointKind::Idle {
            let hold = *self.hold_position.get_or_insert(lp.position);
            self.yaw_sp = f32::NAN;
            return (TrajectorySetpoint::position(hold, f32::NAN), limits);
        }
        self.hold_position = None;
        let yaw = self.heading_setpoint(current.yaw, lp.heading, dt);
        let cruise = if current.cruise_speed.is_finite() && current.cruise_speed > 0.1 {
            current.cruise_speed
        } else {
            p.cruise_speed
        };
        let target = current.position;
        let d_xy = (target.xy() - lp.position.xy()).norm();
        let setpoint = match current.kind {
            SetpointKind::Takeoff => {
                limits.vel_up = p.takeoff_speed;
                limits.vel_horizontal = cruise.min(p.vel_xy_max);
                TrajectorySetpoint::position(target, yaw.0)
            }
            SetpointKind::Land => {
                let height = -lp.position.z;
                let speed = land_speed(
                    height,
                    p.land_speed,
                    p.auto_down_speed,
                    p.land_alt1,
                    p.land_alt2,
                );
                limits.vel_down = speed.max(p.land_speed).min(p.vel_down_max);
                let position = Vec3::new(target.x, target.y, f32::NAN);
                TrajectorySetpoint::position_velocity(
                    position,
                    Vec3::new(f32::NAN, f32::NAN, speed),
                    yaw.0,
                )
            }
            SetpointKind::Position | SetpointKind::Loiter
                if p.trajectory == MissionTrajectory::Px4 =>
            {
                limits.vel_horizontal = p.vel_xy_max;
                self.planned_setpoint(triplet, lp, cruise, yaw.0, dt)
            }
            SetpointKind::Position | SetpointKind::Loiter
                if p.trajectory == MissionTrajectory::V165 =>
            {
                limits.vel_horizontal = p.vel_xy_max;
                self.legacy_setpoint(triplet, lp, cruise, d_xy, yaw.0, dt)
            }
            SetpointKind::Position | SetpointKind::Loiter | SetpointKind::Idle => {
                // Paper steps I–III (PX4 v1.6.5 limit_vel_xy_gradually): cruise speed far away;
                // near a waypoint where the vehicle stops, a ramp from cruise at the threshold
                // to 0.01 m/s at the target.
                let stopping = !triplet.next.valid || current.kind == SetpointKind::Loiter;
                let v_lim = if stopping {
                    limit_vel_xy_gradually(cruise, p.target_threshold, d_xy)
                } else {
                    cruise
                };
                limits.vel_horizontal = v_lim.min(p.vel_xy_max);
                TrajectorySetpoint::position(target, yaw.0)
            }
        };
        (
            TrajectorySetpoint {
                yawspeed: yaw.1,
                ..setpoint
            },
            limits,
        )
    }

    /// The "v1.6.5" trajectory (v1.6.5 `control_auto` + `control_position`): the carrot, the
    /// velocity setpoint P·(carrot − position) limited near the waypoint — steps I–III where
    /// the vehicle stops; where it passes on, v1.7's ramp to the corner speed, flown at that
    /// speed towards the carrot (P·distance alone would be slower) — slewed
    /// (MPC_ACC_HOR_MAX, or 0.5 m/s² while the heading is more than MIS_YAW_ERR off;
    /// MPC_DEC_HOR_MAX braking; the vertical limits), and clamped to the speed limits.
    fn legacy_setpoint(
        &mut self,
        triplet: &PositionSetpointTriplet,
        lp: &LocalPosition,
        cruise: f32,
        d_xy: f32,
        yaw: f32,
        dt: f32,
    ) -> TrajectorySetpoint {
        let p = self.params;
        let current = triplet.current;
        let previous = triplet.previous.valid.then_some(triplet.previous.position);
        // The vehicle stops at a loiter, a last waypoint, or one followed by an item at the
        // same place (a hold there): no leg to pass on to.
        let stopping = !triplet.next.valid
            || current.kind == SetpointKind::Loiter
            || (triplet.next.position.xy() - current.position.xy()).norm() < LEG_MIN_LENGTH;
        let next = (!stopping).then_some(triplet.next.position);
        let old = *self.legacy_setpoint.get_or_insert(lp.position);
        // Scaled space: the vertical speed limit of the direction the target lies in.
        let z_speed = if current.position.z < lp.position.z {
            p.vel_up_max
        } else {
            p.vel_down_max
        };
        let gain = p.control.gain_pos_p;
        let carrot = carrot_setpoint(
            lp.position,
            previous,
            current.position,
            next,
            old,
            gain,
            Vec3::new(cruise, cruise, z_speed),
            dt,
        );
        self.legacy_setpoint = Some(carrot);
        let mut v = (carrot - lp.position).component_mul(&gain);
        // Near the waypoint: steps I–III where the vehicle stops; v1.7's ramp to the corner
        // speed where it passes on to the next leg.
        let v_lim = match next {
            None => limit_vel_xy_gradually(cruise, p.target_threshold, d_xy),
            Some(n) => {
                let from = previous.unwrap_or(lp.position);
                let corner = get_vel_close(
                    cruise,
                    p.cruise_90,
                    unit_xy(current.position - from),
                    unit_xy(n - current.position),
                );
                vel_along_track_passing(cruise, corner, d_xy, current.acceptance_radius)
            }
        };
        // Near a waypoint passed on, v1.7 flies the ramp's speed along the track (its position
        // setpoint is placed for it); elsewhere the speed is only capped.
        let passing = next.is_some() && d_xy < 1.5 * cruise;
        let v_xy = v.xy().norm();
        if v_xy > v_lim || (passing && v_xy > 1e-3) {
            v.x *= v_lim / v_xy;
            v.y *= v_lim / v_xy;
        }
        let previous_v = self.legacy_velocity.unwrap_or(if all_finite(&lp.velocity) {
            lp.velocity
        } else {
            Vec3::zeros()
        });
        let yaw_error = if current.yaw.is_finite() && lp.heading.is_finite() {
            wrap_pi(current.yaw - lp.heading)
        } else {
            0.0
        };
        let slew = SlewLimits {
            acc_hor_max: yaw_error_acceleration_limit(
                yaw_error,
                p.yaw_error_max,
                p.slew.acc_hor_max,
            ),
            ..p.slew
        };
        v = slew_velocity(v, previous_v, dt, &slew);
        let v_xy = v.xy().norm();
        if v_xy > p.vel_xy_max {
            v.x *= p.vel_xy_max / v_xy;
            v.y *= p.vel_xy_max / v_xy;
        }
        v.z = v.z.clamp(-p.vel_up_max, p.vel_down_max);
        self.legacy_velocity = Some(v);
        TrajectorySetpoint::velocity(v, yaw)
    }

    /// The "px4" trajectory (FlightTaskAuto `_generateTrajectory`): the planner from the
    /// previous waypoint (or the vehicle) through the target to the next one, the vehicle's
    /// position as feedback; braking at 1 g while the trajectory is far over a speed limit.
    fn planned_setpoint(
        &mut self,
        triplet: &PositionSetpointTriplet,
        lp: &LocalPosition,
        cruise: f32,
        yaw: f32,
        dt: f32,
    ) -> TrajectorySetpoint {
        let p = self.params;
        if !self.planner_active {
            let a = if all_finite(&lp.acceleration) {
                lp.acceleration
            } else {
                Vec3::zeros()
            };
            self.planner.reset(a, lp.velocity, lp.position);
            self.planner_active = true;
            self.emergency_braking = false;
        }
        let current = triplet.current;
        let previous = if triplet.previous.valid {
            triplet.previous.position
        } else {
            lp.position
        };
        let stop_here = !triplet.next.valid || current.kind == SetpointKind::Loiter;
        let next = if stop_here {
            current.position
        } else {
            triplet.next.position
        };
        self.planner.set_cruise_speed(cruise.min(p.vel_xy_max));
        self.emergency_braking = emergency_braking(
            self.emergency_braking,
            self.planner.velocity(),
            p.vel_xy_max,
            p.vel_up_max,
            p.vel_down_max,
        );
        if self.emergency_braking {
            const ONE_G: f32 = 9.81;
            self.planner.set_dynamic_limits(ONE_G, Vec3::repeat(ONE_G));
        } else {
            self.planner
                .set_dynamic_limits(p.smoothing.max_jerk, p.smoothing.max_acceleration);
            // Up or down, as the target lies (NED: down is +z).
            let (v_z, a_z) = if current.position.z > self.planner.position().z {
                (p.auto_down_speed, p.acc_down_max)
            } else {
                (p.auto_up_speed, p.acc_up_max)
            };
            self.planner.set_vertical_limits(v_z, a_z);
        }
        let out = self.planner.generate_setpoints(
            lp.position,
            &[previous, current.position, next],
            Vec3::repeat(f32::NAN),
            dt,
            self.emergency_braking,
        );
        TrajectorySetpoint {
            position: out.position,
            velocity: out.velocity,
            acceleration: out.acceleration,
            yaw,
            yawspeed: f32::NAN,
        }
    }

    /// Slews the heading setpoint towards `target` at MPC_YAWRAUTO_MAX; returns (yaw, rate).
    fn heading_setpoint(&mut self, target: f32, heading: f32, dt: f32) -> (f32, f32) {
        if !self.yaw_sp.is_finite() {
            self.yaw_sp = heading;
        }
        if !target.is_finite() || !self.yaw_sp.is_finite() {
            return (self.yaw_sp, 0.0);
        }
        let max_step = self.params.yaw_rate_auto_max * dt;
        let error = wrap_pi(target - self.yaw_sp);
        let step = error.clamp(-max_step, max_step);
        self.yaw_sp = wrap_pi(self.yaw_sp + step);
        (self.yaw_sp, if dt > 0.0 { step / dt } else { 0.0 })
    }
}

/// The horizontal unit vector of `v` (zero if it has no horizontal length).
fn unit_xy(v: Vec3) -> [f32; 2] {
    let len = v.xy().norm();
    if len > 1e-3 {
        [v.x / len, v.y / len]
    } else {
        [0.0, 0.0]
    }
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

/// Descent speed by height above ground (FlightTaskAutoLand): MPC_Z_V_AUTO_DN above
/// MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2, linear in between.
fn land_speed(height: f32, land: f32, auto_down: f32, alt1: f32, alt2: f32) -> f32 {
    if !height.is_finite() || height <= alt2 {
        land
    } else if height >= alt1 || alt1 <= alt2 {
        auto_down.max(land)
    } else {
        land + (auto_down - land) * (height - alt2) / (alt1 - alt2)
    }
}

impl Stage for PositionStage {
    type Inputs = PositionInputs;
    type Outputs = PositionOutputs;

    /// One position step.
    fn step(&mut self, inputs: &PositionInputs) -> PositionOutputs {
        let p = self.params;
        let lp = inputs.local_position.value;
        let t = inputs.local_position.timestamp_ns;
        // dt from sample times, clamped to [2, 40] ms (MulticopterPositionControl).
        let dt = self.last.map_or(0.01, |(t0, _)| {
            (t.saturating_sub(t0) as f32 * 1e-9).clamp(0.002, 0.04)
        });
        let vel_dot = self.velocity_derivative(&lp.velocity, dt);
        self.last = Some((t, lp.velocity));
        let status = inputs.status.map(|s| s.value).unwrap_or_default();
        let triplet = inputs.setpoint.map(|s| s.value).unwrap_or_default();

        if core::mem::take(&mut self.resume_in_flight)
            && status.armed
            && !status.land.landed
            && !status.land.maybe_landed
        {
            self.takeoff.assume_flight(t);
            self.tilt_limit = p.tilt_max_air;
        }
        let want_takeoff = want_takeoff(&triplet, &lp);
        self.takeoff
            .update_state(status.armed, status.land.landed, want_takeoff, t);
        let flying = self.takeoff.state() >= TakeoffState::Flight;
        let not_taken_off = self.takeoff.state() < TakeoffState::Rampup;

        self.update_hover_thrust(flying && !status.land.landed, &lp, dt);

        let (mut setpoint, mut limits) = self.mission_setpoint(&triplet, &lp, dt);
        limits.vel_up = self
            .takeoff
            .update_ramp(dt, limits.vel_up)
            .min(p.vel_up_max);
        let tilt_target = if flying {
            p.tilt_max_air
        } else {
            p.tilt_max_land
        };
        let step = TILT_SLEW_RATE * dt;
        self.tilt_limit = tilt_target.clamp(self.tilt_limit - step, self.tilt_limit + step);
        limits.tilt = self.tilt_limit;
        limits.thr_min = if flying { p.thr_min } else { 0.0 };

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
            failsafe,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn land_speed_follows_land_alt1_and_alt2() {
        assert_eq!(land_speed(20.0, 0.7, 1.5, 10.0, 5.0), 1.5);
        assert_eq!(land_speed(3.0, 0.7, 1.5, 10.0, 5.0), 0.7);
        assert!((land_speed(7.5, 0.7, 1.5, 10.0, 5.0) - 1.1).abs() < 1e-6);
        assert_eq!(land_speed(f32::NAN, 0.7, 1.5, 10.0, 5.0), 0.7);
    }

    fn v165_params() -> PositionStageParams {
        PositionStageParams {
            trajectory: MissionTrajectory::V165,
            ..crate::stages::checkpoint_tests::survey_params().position
        }
    }

    /// 20 "v1.6.5" mission steps of 10 ms with the vehicle at rest at the origin, heading
    /// north, towards a waypoint 30 m north with the heading setpoint `yaw`; the horizontal
    /// velocity setpoint after them.
    fn v165_velocity_after_200_ms(yaw: f32) -> f32 {
        let mut stage = PositionStage::new(v165_params());
        let lp = LocalPosition {
            position: Vec3::new(0.0, 0.0, -10.0),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            heading: 0.0,
            xy_valid: true,
            z_valid: true,
            v_xy_valid: true,
            v_z_valid: true,
            ..LocalPosition::default()
        };
        let at = |x: f32| crate::mission::PositionSetpoint {
            valid: true,
            kind: SetpointKind::Position,
            position: Vec3::new(x, 0.0, -10.0),
            yaw,
            acceptance_radius: 2.0,
            ..crate::mission::PositionSetpoint::INVALID
        };
        let triplet = PositionSetpointTriplet {
            previous: at(0.0),
            current: at(30.0),
            next: crate::mission::PositionSetpoint::INVALID,
        };
        let mut v = 0.0;
        for _ in 0..20 {
            v = stage
                .mission_setpoint(&triplet, &lp, 0.01)
                .0
                .velocity
                .xy()
                .norm();
        }
        v
    }

    #[test]
    fn the_v1_6_5_trajectory_speeds_up_at_half_a_metre_per_second_squared_while_the_heading_is_off()
    {
        // Heading on the leg: the carrot (cruise · dt a step, times MPC_XY_P) sets the pace,
        // under the slew's MPC_ACC_HOR_MAX = 5 m/s²: 0.95 m/s after 200 ms.
        let aligned = v165_velocity_after_200_ms(0.0);
        assert!((aligned - 0.95).abs() < 1e-4, "{aligned}");
        // 5° off (under MIS_YAW_ERR = 12°): the same.
        assert_eq!(v165_velocity_after_200_ms(5f32.to_radians()), aligned);
        // 90° off: 0.5 m/s² until the vehicle has turned, 0.1 m/s after 200 ms.
        let off = v165_velocity_after_200_ms(90f32.to_radians());
        assert!((off - 0.1).abs() < 1e-5, "{off}");
    }
}
