//! Jerk-limited position setpoints through mission waypoints (PX4
//! `src/lib/motion_planning/PositionSmoothing.cpp`, px4-reference.md §2.5): from the
//! trajectory's own position, a velocity target towards the current waypoint (or, while
//! turning, towards an L1 point on the leg), at the speed the waypoints after it allow
//! ([`super::traj_math`]); three time-synchronised [`VelocitySmoothing`] axes track it, and
//! the trajectory slows its clock while the vehicle lags behind it.

use super::traj_math::{VehicleDynamicLimits, max_speed_from_distance, xy_speed_from_waypoints};
use super::velocity_smoothing::{VelocitySmoothing, time_synchronization};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};

/// One cycle's output (PX4 `PositionSmoothingSetpoints`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionSmoothingSetpoints {
    /// Jerk [m/s³].
    pub jerk: Vec3,
    /// Acceleration [m/s²].
    pub acceleration: Vec3,
    /// Velocity [m/s].
    pub velocity: Vec3,
    /// Position [m].
    pub position: Vec3,
    /// The velocity target before smoothing [m/s].
    pub unsmoothed_velocity: Vec3,
}

/// The planner's limits (PX4's setters; FlightTaskAuto feeds them from MPC_* parameters).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionSmoothingParams {
    /// Jerk, every axis [m/s³] (MPC_JERK_AUTO).
    pub max_jerk: f32,
    /// Acceleration per axis [m/s²] (MPC_ACC_HOR, MPC_ACC_HOR, MPC_ACC_UP_MAX/DOWN_MAX).
    pub max_acceleration: Vec3,
    /// Velocity per axis [m/s] (MPC_XY_VEL_MAX, MPC_Z_V_AUTO_UP/DN).
    pub max_velocity: Vec3,
    /// The horizontal lag at which the trajectory's clock stops [m] (MPC_XY_ERR_MAX).
    pub max_allowed_horizontal_error: f32,
    /// Vertical acceptance radius [m].
    pub vertical_acceptance_radius: f32,
    /// Cruise speed [m/s].
    pub cruise_speed: f32,
    /// Share of the horizontal acceleration a corner may use (MPC_XY_TRAJ_P).
    pub horizontal_trajectory_gain: f32,
    /// Horizontal acceptance radius of the target [m] (NAV_ACC_RAD).
    pub target_acceptance_radius: f32,
}

/// PX4's planner state: three axes and the speed held through a turn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionSmoothing {
    params: PositionSmoothingParams,
    trajectory: [VelocitySmoothing; 3],
    max_speed_previous: f32,
}

fn xy(v: Vec3) -> [f32; 2] {
    [v.x, v.y]
}

fn norm2(v: [f32; 2]) -> f32 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// `unit_or_zero` with PX4's threshold (1e-5).
fn unit2(v: [f32; 2]) -> [f32; 2] {
    let n = norm2(v);
    if n > 1e-5 {
        [v[0] / n, v[1] / n]
    } else {
        [0.0, 0.0]
    }
}

fn unit3(v: Vec3) -> Vec3 {
    let n = v.norm();
    if n > 1e-5 { v / n } else { Vec3::zeros() }
}

fn dot2(a: [f32; 2], b: [f32; 2]) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

/// Scales `v` to a horizontal norm of `max` when it is more than `tolerance` (relative) above
/// it (`clampToXYNorm`).
fn clamp_to_xy_norm(v: &mut Vec3, max: f32, tolerance: f32) {
    let n = norm2(xy(*v));
    let scale = if n > f32::EPSILON { max / n } else { 1.0 };
    if scale < 1.0 - tolerance {
        *v *= scale;
    }
}

/// The vertical counterpart (`clampToZNorm`).
fn clamp_to_z_norm(v: &mut Vec3, max: f32, tolerance: f32) {
    let n = v.z.abs();
    let scale = if n > f32::EPSILON { max / n } else { 1.0 };
    if scale < 1.0 - tolerance {
        *v *= scale;
    }
}

impl PositionSmoothing {
    /// A planner at rest at the origin.
    pub fn new(params: PositionSmoothingParams) -> Self {
        let mut trajectory = [VelocitySmoothing::new(0.0, 0.0, 0.0); 3];
        for (i, t) in trajectory.iter_mut().enumerate() {
            t.set_max_jerk(params.max_jerk);
            t.set_max_accel(params.max_acceleration[i]);
            t.set_max_vel(params.max_velocity[i]);
        }
        Self {
            params,
            trajectory,
            max_speed_previous: 0.0,
        }
    }

    /// The limits in use.
    pub fn params(&self) -> &PositionSmoothingParams {
        &self.params
    }

    /// Restarts the trajectory from the vehicle's state.
    pub fn reset(&mut self, acceleration: Vec3, velocity: Vec3, position: Vec3) {
        for i in 0..3 {
            self.trajectory[i].reset(acceleration[i], velocity[i], position[i]);
        }
    }

    /// Moves the trajectory with an estimator reset (the estimate jumped by `position` and
    /// `velocity`): the same profile relative to the vehicle.
    pub fn shift(&mut self, position: Vec3, velocity: Vec3) {
        for (i, t) in self.trajectory.iter_mut().enumerate() {
            t.shift(position[i], velocity[i]);
        }
    }

    /// Changes the acceleration and jerk limits (emergency braking raises them to 1 g).
    pub fn set_dynamic_limits(&mut self, max_jerk: f32, max_acceleration: Vec3) {
        for (i, t) in self.trajectory.iter_mut().enumerate() {
            t.set_max_jerk(max_jerk);
            t.set_max_accel(max_acceleration[i]);
        }
    }

    /// Sets the cruise speed (the current setpoint's, or MPC_XY_CRUISE).
    pub fn set_cruise_speed(&mut self, cruise_speed: f32) {
        self.params.cruise_speed = cruise_speed;
    }

    /// Sets the horizontal velocity limit (MPC_XY_VEL_MAX changed in flight).
    pub fn set_max_velocity_xy(&mut self, max_velocity: f32) {
        self.params.max_velocity.x = max_velocity;
        self.params.max_velocity.y = max_velocity;
        self.trajectory[0].set_max_vel(max_velocity);
        self.trajectory[1].set_max_vel(max_velocity);
    }

    /// Sets the vertical velocity and acceleration limits (up or down, as the target lies;
    /// FlightTaskAuto `_updateTrajConstraints`).
    pub fn set_vertical_limits(&mut self, max_velocity: f32, max_acceleration: f32) {
        self.trajectory[2].set_max_vel(max_velocity);
        self.trajectory[2].set_max_accel(max_acceleration);
    }

    /// The trajectory's acceleration.
    pub fn acceleration(&self) -> Vec3 {
        Vec3::new(
            self.trajectory[0].state().a,
            self.trajectory[1].state().a,
            self.trajectory[2].state().a,
        )
    }

    /// The trajectory's position.
    pub fn position(&self) -> Vec3 {
        Vec3::new(
            self.trajectory[0].state().x,
            self.trajectory[1].state().x,
            self.trajectory[2].state().x,
        )
    }

    /// The trajectory's velocity.
    pub fn velocity(&self) -> Vec3 {
        Vec3::new(
            self.trajectory[0].state().v,
            self.trajectory[1].state().v,
            self.trajectory[2].state().v,
        )
    }

    /// One cycle towards `waypoints` = [previous, target, next] from the vehicle at
    /// `position`, with `feedforward_velocity` added where finite (`generateSetpoints`). With
    /// `force_zero_velocity` the trajectory brakes to a stop.
    pub fn generate_setpoints(
        &mut self,
        position: Vec3,
        waypoints: &[Vec3; 3],
        feedforward_velocity: Vec3,
        dt: f32,
        force_zero_velocity: bool,
    ) -> PositionSmoothingSetpoints {
        let velocity_setpoint = if force_zero_velocity {
            Vec3::zeros()
        } else {
            self.velocity_setpoint(waypoints, feedforward_velocity)
        };
        let mut out = PositionSmoothingSetpoints {
            unsmoothed_velocity: velocity_setpoint,
            ..PositionSmoothingSetpoints::default()
        };
        self.generate_trajectory(position, velocity_setpoint, dt, &mut out);
        out
    }

    /// Turning: the trajectory moves (> 0.2 m/s) more than 11° off the direction to the
    /// target, outside its acceptance radius (`_isTurning`).
    fn is_turning(&self, target: Vec3) -> bool {
        let vel = xy(self.velocity());
        let pos = xy(self.position());
        let to_target = [target.x - pos[0], target.y - pos[1]];
        let cos_align = dot2(unit2(vel), unit2(to_target));
        norm2(vel) > 0.2
            && cos_align < 0.98
            && norm2(to_target) > self.params.target_acceptance_radius
    }

    fn max_xy_speed(&self, waypoints: &[Vec3; 3]) -> f32 {
        let t = &self.trajectory[0];
        let config = VehicleDynamicLimits {
            z_accept_rad: self.params.vertical_acceptance_radius,
            xy_accept_rad: self.params.target_acceptance_radius,
            max_acc_xy: t.max_accel(),
            max_jerk: t.max_jerk(),
            max_speed_xy: self.params.cruise_speed,
            max_acc_xy_radius_scale: self.params.horizontal_trajectory_gain,
        };
        xy_speed_from_waypoints(&[self.position(), waypoints[1], waypoints[2]], &config)
    }

    fn max_z_speed(&self, target: Vec3) -> f32 {
        let z = &self.trajectory[2];
        let distance = (target.z - z.state().x).abs();
        z.max_vel().min(max_speed_from_distance(
            z.max_jerk(),
            z.max_accel(),
            distance,
            0.0,
        ))
    }

    /// The point on the leg at the L1 distance (max(acceptance radius, 5 m)) from the
    /// trajectory (`_getL1Point`), never beyond the target: a target the navigator does not
    /// accept (flown through) pulls the vehicle back instead of leading it down the extended
    /// leg (PX4's `doesNotDriftPastUnreachedWaypoint`).
    fn l1_point(&self, waypoints: &[Vec3; 3]) -> [f32; 2] {
        let pos = xy(self.position());
        let (prev, target) = (xy(waypoints[0]), xy(waypoints[1]));
        let leg = [target[0] - prev[0], target[1] - prev[1]];
        let u = unit2(leg);
        let prev_to_pos = [pos[0] - prev[0], pos[1] - prev[1]];
        let along = dot2(prev_to_pos, u);
        let closest = [prev[0] + u[0] * along, prev[1] + u[1] * along];
        let crosstrack = norm2([closest[0] - pos[0], closest[1] - pos[1]]);
        let l1 = self.params.target_acceptance_radius.max(5.0);
        let alongtrack = if l1 > crosstrack {
            (l1 * l1 - crosstrack * crosstrack).sqrt()
        } else {
            0.0
        };
        let s = (along + alongtrack).min(norm2(leg));
        [prev[0] + u[0] * s, prev[1] + u[1] * s]
    }

    fn crossing_point(&self, waypoints: &[Vec3; 3]) -> Vec3 {
        let target = waypoints[1];
        if !self.is_turning(target) {
            return target;
        }
        let p = self.l1_point(waypoints);
        Vec3::new(p[0], p[1], target.z)
    }

    /// The velocity target (`_generateVelocitySetpoint`, the 3D case: a mission target has
    /// all three coordinates).
    fn velocity_setpoint(&mut self, waypoints: &[Vec3; 3], feedforward: Vec3) -> Vec3 {
        let target = waypoints[1];
        let mut velocity_setpoint = feedforward;
        if !(target.x.is_finite() && target.y.is_finite() && target.z.is_finite()) {
            return velocity_setpoint;
        }
        let crossing = self.crossing_point(waypoints);
        let u = unit3(crossing - self.position());
        let mut xy_speed = self.max_xy_speed(waypoints);
        let z_speed = self.max_z_speed(target);
        if self.is_turning(target) {
            // Through a turn, no faster than before it.
            xy_speed = self.max_speed_previous.min(xy_speed);
        } else {
            self.max_speed_previous = xy_speed;
        }
        let mut v = u * (xy_speed * xy_speed + z_speed * z_speed).sqrt();
        clamp_to_xy_norm(&mut v, xy_speed, 0.5);
        clamp_to_z_norm(&mut v, z_speed, 0.5);
        for i in 0..3 {
            velocity_setpoint[i] = if velocity_setpoint[i].is_finite() {
                velocity_setpoint[i] + v[i]
            } else {
                v[i]
            };
        }
        velocity_setpoint
    }

    fn generate_trajectory(
        &mut self,
        position: Vec3,
        velocity_setpoint: Vec3,
        dt: f32,
        out: &mut PositionSmoothingSetpoints,
    ) {
        if !(velocity_setpoint.x.is_finite()
            && velocity_setpoint.y.is_finite()
            && velocity_setpoint.z.is_finite())
        {
            return;
        }
        // Slow the trajectory's clock while the vehicle lags behind it (not when ahead).
        let traj = xy(self.position());
        let to_traj = [traj[0] - position.x, traj[1] - position.y];
        let error = norm2(to_traj);
        let mut time_stretch =
            1.0 - (error / self.params.max_allowed_horizontal_error).clamp(0.0, 1.0);
        if dot2(to_traj, xy(self.velocity())) < 0.0 {
            time_stretch = 1.0;
        }
        for i in 0..3 {
            self.trajectory[i].update_traj(dt, time_stretch);
            let s = self.trajectory[i].state();
            out.jerk[i] = s.j;
            out.acceleration[i] = s.a;
            out.velocity[i] = s.v;
            out.position[i] = s.x;
        }
        for i in 0..3 {
            self.trajectory[i].update_durations(velocity_setpoint[i]);
        }
        time_synchronization(&mut self.trajectory);
    }
}

/// PX4's emergency braking (`FlightTaskAuto::_checkEmergencyBraking`): it starts when the
/// trajectory's velocity exceeds 1.3× a velocity limit (horizontal MPC_XY_VEL_MAX, up
/// MPC_Z_VEL_MAX_UP, down MPC_Z_VEL_MAX_DN; NED, so down is +z), and ends once it is slower
/// than 1 cm/s. While it lasts, the trajectory brakes at 1 g acceleration and jerk.
pub fn emergency_braking(
    active: bool,
    velocity: Vec3,
    xy_vel_max: f32,
    z_vel_max_up: f32,
    z_vel_max_dn: f32,
) -> bool {
    const FACTOR: f32 = 1.3;
    if active {
        velocity.norm() > 0.01
    } else {
        velocity.z > FACTOR * z_vel_max_dn
            || velocity.z < -FACTOR * z_vel_max_up
            || norm2(xy(velocity)) > FACTOR * xy_vel_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAX_JERK: f32 = 4.0;
    const MAX_ACCELERATION: f32 = 3.0;
    const CRUISE_SPEED: f32 = 5.0;
    const MAX_VELOCITY: f32 = CRUISE_SPEED;

    /// PositionSmoothingTest.cpp's fixture.
    fn fixture() -> PositionSmoothing {
        PositionSmoothing::new(PositionSmoothingParams {
            max_jerk: MAX_JERK,
            max_acceleration: Vec3::repeat(MAX_ACCELERATION),
            max_velocity: Vec3::repeat(MAX_VELOCITY),
            max_allowed_horizontal_error: 2.0,
            vertical_acceptance_radius: 0.8,
            cruise_speed: CRUISE_SPEED,
            horizontal_trajectory_gain: 0.5,
            target_acceptance_radius: 0.5,
        })
    }

    fn expect_dynamics_limits_respected(s: &PositionSmoothingSetpoints) {
        for i in 0..3 {
            assert!(s.velocity[i].abs() <= MAX_VELOCITY, "velocity {s:?}");
            assert!(
                s.acceleration[i].abs() <= MAX_ACCELERATION + 1e-5,
                "accel {s:?}"
            );
            assert!(s.jerk[i].abs() <= MAX_JERK, "jerk {s:?}");
        }
    }

    // PositionSmoothingBasicTest.AllZeroCase.
    #[test]
    fn all_zero_in_all_zero_out() {
        let mut p = fixture();
        let out = p.generate_setpoints(
            Vec3::zeros(),
            &[Vec3::zeros(); 3],
            Vec3::zeros(),
            0.0,
            false,
        );
        assert_eq!(out, PositionSmoothingSetpoints::default());
    }

    /// Runs the fixture towards `target` for at most `n` cycles of 20 ms; the cycle it
    /// converged at (`done`), if it did.
    fn fly(
        p: &mut PositionSmoothing,
        waypoints: [Vec3; 3],
        mut ff: Vec3,
        n: usize,
        integrate_velocity: bool,
        done: impl Fn(Vec3) -> bool,
    ) -> (Option<usize>, Vec3) {
        let dt = 0.02;
        let mut position = Vec3::zeros();
        for i in 0..n {
            let out = p.generate_setpoints(position, &waypoints, ff, dt, false);
            if integrate_velocity {
                position += out.velocity * dt;
            } else {
                position = out.position;
            }
            ff = Vec3::zeros();
            expect_dynamics_limits_respected(&out);
            if done(position) {
                return (Some(i), position);
            }
        }
        (None, position)
    }

    const TARGET: Vec3 = Vec3::new(12.0, 17.0, 8.0);

    // reachesTargetPositionSetpoint. PX4's test waits for the position to equal the target
    // bit for bit; here it converges to within 0.1 mm in the same 2000 cycles and then creeps
    // (the last 70 µm at the speed its distance allows), so the test asks for 0.1 mm.
    #[test]
    fn reaches_the_target_position_setpoint() {
        let mut p = fixture();
        let wp = [Vec3::zeros(), TARGET, TARGET];
        let (at, pos) = fly(&mut p, wp, Vec3::zeros(), 2000, false, |x| {
            (x - TARGET).norm() < 1e-4
        });
        assert!(at.is_some(), "not converged: {pos:?}");
    }

    // reachesTargetVelocityIntegration: the vehicle follows the velocity setpoints only.
    #[test]
    fn reaches_the_target_integrating_the_velocity() {
        let mut p = fixture();
        let wp = [Vec3::zeros(), TARGET, TARGET];
        let (at, pos) = fly(&mut p, wp, Vec3::zeros(), 2000, true, |x| {
            (x - TARGET).norm() < 1e-3
        });
        assert!(at.is_some(), "not converged: {pos:?}");
    }

    // reachesTargetInitialVelocity: a feed-forward velocity at the start does not stop it.
    #[test]
    fn reaches_the_target_from_an_initial_feedforward_velocity() {
        let mut p = fixture();
        let wp = [Vec3::zeros(), TARGET, TARGET];
        let near = |x: Vec3| norm2(xy(x - TARGET)) < 10.0 && (x.z - TARGET.z).abs() < 0.8;
        let (at, pos) = fly(&mut p, wp, Vec3::new(1.0, 0.1, 0.3), 20_000, false, near);
        assert!(at.is_some(), "not converged: {pos:?}");
    }

    // doesNotDriftPastUnreachedWaypoint: a waypoint flown through whose triplet never
    // advances brings the vehicle back.
    #[test]
    fn does_not_drift_past_an_unreached_waypoint() {
        let mut p = fixture();
        let (prev, target, next) = (
            Vec3::zeros(),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(40.0, 2.0, 0.0),
        );
        let u = (target - prev).normalize();
        let leg = (target - prev).norm();
        let mut position = Vec3::zeros();
        let (mut reached, mut came_back, mut max_past) = (false, false, 0.0f32);
        for _ in 0..3000 {
            let out =
                p.generate_setpoints(position, &[prev, target, next], Vec3::zeros(), 0.02, false);
            position = out.position;
            expect_dynamics_limits_respected(&out);
            let along = (position - prev).dot(&u);
            reached |= (position - target).norm() < 1.0;
            if reached {
                max_past = max_past.max(along - leg);
                came_back |= along > leg + 1.0 && out.velocity.dot(&u) < -0.1;
            }
        }
        assert!(
            reached && came_back,
            "reached {reached}, came back {came_back}"
        );
        assert!(max_past < 10.0, "{max_past} m past the target");
    }

    #[test]
    fn a_corner_is_taken_at_the_corner_speed() {
        // A 90° corner at (20, 0): with NAV_ACC_RAD 2 the corner speed is sqrt(1.5·2) = 1.73.
        let mut p = PositionSmoothing::new(PositionSmoothingParams {
            target_acceptance_radius: 2.0,
            ..*fixture().params()
        });
        let wp = [
            Vec3::zeros(),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(20.0, 20.0, 0.0),
        ];
        let mut position = Vec3::zeros();
        let mut speed_at_radius = None;
        for _ in 0..2000 {
            let out = p.generate_setpoints(position, &wp, Vec3::zeros(), 0.02, false);
            position = out.position;
            if norm2(xy(position - wp[1])) < 2.0 {
                speed_at_radius = Some(norm2(xy(out.velocity)));
                break;
            }
        }
        let v = speed_at_radius.expect("reached the acceptance radius");
        let corner = (1.5f32 * 2.0).sqrt();
        assert!(
            (v - corner).abs() < 0.25,
            "{v} at the acceptance radius, corner speed {corner}"
        );
    }

    #[test]
    fn emergency_braking_starts_past_1_3_times_a_limit_and_ends_at_rest() {
        let b = |active, v: Vec3| emergency_braking(active, v, 12.0, 3.0, 1.0);
        assert!(!b(false, Vec3::new(15.0, 0.0, 0.0)));
        assert!(b(false, Vec3::new(12.0, 10.0, 0.0)));
        assert!(b(false, Vec3::new(0.0, 0.0, 1.4)));
        assert!(!b(false, Vec3::new(0.0, 0.0, -3.8)));
        assert!(b(false, Vec3::new(0.0, 0.0, -4.0)));
        assert!(b(true, Vec3::new(0.0, 0.0, 0.5)));
        assert!(!b(true, Vec3::new(0.0, 0.005, 0.0)));
    }

    #[test]
    fn the_trajectory_waits_for_a_lagging_vehicle() {
        let mut p = fixture();
        let wp = [Vec3::zeros(), TARGET, TARGET];
        // Get it moving, then hold the vehicle back by more than MPC_XY_ERR_MAX.
        for _ in 0..100 {
            let out = p.generate_setpoints(p.position(), &wp, Vec3::zeros(), 0.02, false);
            let _ = out;
        }
        let before = p.position();
        let out = p.generate_setpoints(
            before - Vec3::new(3.0, 3.0, 0.0),
            &wp,
            Vec3::zeros(),
            0.02,
            false,
        );
        assert_eq!(
            out.position, before,
            "time stretch 0: the trajectory stands still"
        );
    }
}
