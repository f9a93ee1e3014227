//! The mission flight task (PX4 `FlightTaskAuto`, and v1.6.5's `control_auto`): the
//! trajectory setpoint and speed limits of the current mission item, from the navigator's
//! setpoint triplet and the position estimate. Takeoff, landing (FlightTaskAutoLand's speed by
//! height) and the heading slew (MPC_YAWRAUTO_MAX) for every generation; between waypoints,
//! as `[position] trajectory` selects ([`MissionTrajectory`]): the seed paper's steps I–III on
//! the waypoint itself (`"step"`, px4-reference.md §2.4), v1.6.5's carrot and velocity slew
//! (`"v1.6.5"`, [`super::legacy`]), or today's jerk-limited planner (`"px4"`,
//! [`PositionSmoothing`]). Pure and allocation-free: the position stage calls
//! [`MissionTask::update`] once per step.

use super::legacy::{
    SlewLimits, carrot_setpoint, get_vel_close, limit_vel_xy_gradually, slew_velocity,
    vel_along_track_passing, yaw_error_acceleration_limit,
};
use super::{PositionSmoothing, PositionSmoothingParams, emergency_braking};
use crate::control::position_control::{PositionControlLimits, TrajectorySetpoint};
use crate::estimation::LocalPosition;
use crate::estimation::estimator::ResetDeltas;
use crate::math::{Vec3, all_finite, wrap_pi};
use crate::mission::{PositionSetpointTriplet, SetpointKind};
use serde::{Deserialize, Serialize};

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

/// A next waypoint closer than this to the current one is a hold there, not a leg [m]
/// ("v1.6.5" trajectory).
const LEG_MIN_LENGTH: f32 = 0.1;

/// The mission flight task's configuration (SI; PX4 names in the config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissionTaskParams {
    /// How setpoints between waypoints are generated (`[position] trajectory`).
    pub trajectory: MissionTrajectory,
    /// Tilt limit in flight [rad] (MPC_TILTMAX_AIR).
    pub tilt_max_air: f32,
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
    /// Landing speed [m/s] (MPC_LAND_SPEED).
    pub land_speed: f32,
    /// Slow-down height 1 for landing [m] (MPC_LAND_ALT1).
    pub land_alt1: f32,
    /// Slow-down height 2 for landing [m] (MPC_LAND_ALT2).
    pub land_alt2: f32,
    /// Slow-down radius around a final waypoint [m] (MPC_TARGET_THRE, PX4 v1.6.5).
    pub target_threshold: f32,
    /// Heading slew rate in missions [rad/s] (MPC_YAWRAUTO_MAX).
    pub yaw_rate_auto_max: f32,
    /// Position gains (MPC_XY_P, MPC_XY_P, MPC_Z_P): the pace of the "v1.6.5" carrot.
    pub position_gain: Vec3,
    /// The "px4" trajectory's planner limits.
    pub smoothing: PositionSmoothingParams,
    /// Upward acceleration of the "px4" trajectory [m/s²] (MPC_ACC_UP_MAX).
    pub acc_up_max: f32,
    /// Downward acceleration of the "px4" trajectory [m/s²] (MPC_ACC_DOWN_MAX).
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

/// The mission flight task's state: the heading slew, the hold point, the jerk-limited
/// planner and the v1.6.5 carrot's last setpoints.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MissionTask {
    params: MissionTaskParams,
    yaw_sp: f32,
    hold_position: Option<Vec3>,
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

impl MissionTask {
    /// A task that has flown nothing yet.
    pub fn new(params: MissionTaskParams) -> Self {
        Self {
            params,
            yaw_sp: f32::NAN,
            hold_position: None,
            planner: PositionSmoothing::new(params.smoothing),
            planner_active: false,
            emergency_braking: false,
            legacy_setpoint: None,
            legacy_velocity: None,
        }
    }

    /// The configuration in use.
    pub fn params(&self) -> &MissionTaskParams {
        &self.params
    }

    /// A ground station's change of MPC_XY_P / MPC_Z_P (the carrot's pace).
    pub fn set_position_gain(&mut self, gain: Vec3) {
        self.params.position_gain = gain;
    }

    /// A ground station's change of MPC_XY_VEL_MAX and MPC_XY_CRUISE (PX4 applies both
    /// without a reboot): the next legs fly at the new speeds.
    pub fn set_speeds(&mut self, vel_xy_max: f32, cruise_speed: f32) {
        self.params.vel_xy_max = vel_xy_max;
        self.params.cruise_speed = cruise_speed;
        self.params.smoothing.cruise_speed = cruise_speed;
        self.params.smoothing.max_velocity.x = vel_xy_max;
        self.params.smoothing.max_velocity.y = vel_xy_max;
        self.planner.set_cruise_speed(cruise_speed);
        self.planner.set_max_velocity_xy(vel_xy_max);
    }

    /// Another flight task flies (offboard): the planner, the carrot and the hold restart
    /// from the vehicle's state when this task flies again.
    pub fn stand_aside(&mut self) {
        self.planner_active = false;
        self.legacy_setpoint = None;
        self.legacy_velocity = None;
        self.hold_position = None;
        self.yaw_sp = f32::NAN;
    }

    /// The estimate was reset by `d` (PX4 FlightTaskAuto's `_ekfResetHandler*`): the hold
    /// point, the planner, the carrot and the heading setpoint move with it, so nothing the
    /// task holds in the estimate's frame turns into a step of the setpoint.
    pub fn follow_reset(&mut self, d: &ResetDeltas) {
        let (dp, dv) = (d.position(), d.velocity());
        if let Some(h) = self.hold_position.as_mut() {
            *h += dp;
        }
        if self.planner_active {
            self.planner.shift(dp, dv);
        }
        if let Some(s) = self.legacy_setpoint.as_mut() {
            *s += dp;
        }
        if let Some(v) = self.legacy_velocity.as_mut() {
            *v += dv;
        }
        self.yaw_sp = crate::math::wrap_pi(self.yaw_sp + d.heading);
    }

    /// The limits of a setpoint from outside the mission (offboard: PX4's position
    /// controller with its default constraints, MPC_XY_VEL_MAX and MPC_Z_VEL_MAX_UP/DN).
    pub fn offboard_limits(&self) -> PositionControlLimits {
        let p = self.params;
        PositionControlLimits {
            vel_horizontal: p.vel_xy_max,
            vel_up: p.vel_up_max,
            vel_down: p.vel_down_max,
            thr_min: p.thr_min,
            thr_max: p.thr_max,
            tilt: p.tilt_max_air,
        }
    }

    /// The trajectory setpoint and speed limits for the current item of `triplet`.
    pub fn update(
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
        let gain = p.position_gain;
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

#[cfg(test)]
mod tests;
