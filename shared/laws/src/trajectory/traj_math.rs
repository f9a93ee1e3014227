//! Speeds along a mission path for the jerk-limited planner (PX4
//! `src/lib/mathlib/math/TrajMath.hpp`, px4-reference.md §2.5): how fast the vehicle may be
//! at a distance from where it must have slowed to a final speed, how fast it may take a
//! corner, and the speed at the start of a leg from the legs after it.

use crate::math::Vec3;

/// The vehicle's limits the speeds are computed from (PX4 `VehicleDynamicLimits`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleDynamicLimits {
    /// Vertical acceptance radius [m]: a leg that changes altitude by more has no corner.
    pub z_accept_rad: f32,
    /// Horizontal acceptance radius [m] (NAV_ACC_RAD): the corner's radius.
    pub xy_accept_rad: f32,
    /// Horizontal acceleration [m/s²] (MPC_ACC_HOR).
    pub max_acc_xy: f32,
    /// Jerk [m/s³] (MPC_JERK_AUTO).
    pub max_jerk: f32,
    /// Cruise speed [m/s]: no speed exceeds it.
    pub max_speed_xy: f32,
    /// Share of the acceleration a corner may use sideways (MPC_XY_TRAJ_P).
    pub max_acc_xy_radius_scale: f32,
}

/// The largest speed from which the vehicle still slows to `final_speed` within
/// `braking_distance`, with the acceleration ramped in at `jerk` (`computeMaxSpeedFromDistance`):
/// the positive root of v² + b·v − (2·a·d + v_f²) = 0 with b = 4a²/j; never below `final_speed`.
pub fn max_speed_from_distance(
    jerk: f32,
    accel: f32,
    braking_distance: f32,
    final_speed: f32,
) -> f32 {
    let b = 4.0 * accel * accel / jerk;
    let c = -2.0 * accel * braking_distance - final_speed * final_speed;
    let max_speed = 0.5 * (-b + (b * b - 4.0 * c).sqrt());
    // Not slower than the end speed, even if the conservative acceleration ramp asks for it.
    max_speed.max(final_speed)
}

/// The speed at which a corner of angle `alpha` [rad] (between the incoming leg reversed and
/// the outgoing one: π is straight on) is flown on a circle of radius `d` with lateral
/// acceleration `accel` (`computeMaxSpeedInWaypoint`): sqrt(a·d·tan(α/2)).
pub fn max_speed_in_waypoint(alpha: f32, accel: f32, d: f32) -> f32 {
    (accel * d * (alpha / 2.0).tan()).sqrt()
}

fn xy_unit(v: Vec3) -> [f32; 2] {
    let n = (v.x * v.x + v.y * v.y).sqrt();
    if n > f32::EPSILON {
        [v.x / n, v.y / n]
    } else {
        [0.0, 0.0]
    }
}

fn xy_norm(v: Vec3) -> f32 {
    (v.x * v.x + v.y * v.y).sqrt()
}

/// The horizontal speed allowed at `start` on the leg to `target`, given the leg after it to
/// `next` and the speed allowed at `target`'s exit (`computeStartXYSpeedFromWaypoints`). The
/// corner at `target` is flown at the corner speed only when the legs are distinct, do not
/// overlap within the acceptance radius, and keep the altitude; otherwise the vehicle stops
/// there.
pub fn start_xy_speed_from_waypoints(
    start: Vec3,
    target: Vec3,
    next: Vec3,
    exit_speed: f32,
    config: &VehicleDynamicLimits,
) -> f32 {
    let distance_target_next = xy_norm(target - next);
    let target_next_different = distance_target_next > 0.001;
    let waypoint_overlap = distance_target_next < config.xy_accept_rad;
    let has_reached_altitude = (target.z - start.z).abs() < config.z_accept_rad;
    let altitude_stays_same = (next.z - target.z).abs() < config.z_accept_rad;
    let mut speed_at_target = 0.0;
    if target_next_different && !waypoint_overlap && has_reached_altitude && altitude_stays_same {
        let (u, w) = (xy_unit(target - start), xy_unit(target - next));
        let alpha = (u[0] * w[0] + u[1] * w[1]).clamp(-1.0, 1.0).acos();
        let safe_alpha = alpha.clamp(0.0, core::f32::consts::PI - f32::EPSILON);
        let accel = config.max_acc_xy_radius_scale * config.max_acc_xy;
        let in_turn = max_speed_in_waypoint(safe_alpha, accel, config.xy_accept_rad);
        speed_at_target = in_turn.min(exit_speed).min(config.max_speed_xy);
    }
    let start_to_target = xy_norm(start - target);
    let max_speed = max_speed_from_distance(
        config.max_jerk,
        config.max_acc_xy,
        start_to_target,
        speed_at_target,
    );
    config.max_speed_xy.min(max_speed)
}

/// The horizontal speed allowed at the first of `waypoints`, computed backwards from the last
/// (where the vehicle stops) through every corner (`computeXYSpeedFromWaypoints`).
pub fn xy_speed_from_waypoints(waypoints: &[Vec3], config: &VehicleDynamicLimits) -> f32 {
    let n = waypoints.len();
    if n < 2 {
        return 0.0;
    }
    let mut max_speed = 0.0;
    for i in (0..n - 1).rev() {
        let next = if i == n - 2 {
            waypoints[i + 1]
        } else {
            waypoints[i + 2]
        };
        max_speed =
            start_xy_speed_from_waypoints(waypoints[i], waypoints[i + 1], next, max_speed, config);
    }
    max_speed
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::float_cmp,
        reason = "ports of PX4's EXPECT_EQ, which compares floats exactly, and own cases where the law returns the value exactly (a clamp's bound, a zero, a copy); a tolerance would hide a changed result"
    )]
    use super::*;

    const DEFAULTS: VehicleDynamicLimits = VehicleDynamicLimits {
        z_accept_rad: 0.8,
        xy_accept_rad: 2.0,
        max_acc_xy: 3.0,
        max_jerk: 4.0,
        max_speed_xy: 5.0,
        max_acc_xy_radius_scale: 0.5,
    };

    // px4-reference.md §2.5, derived with j = 4, a = 3, v_f = 0.
    #[test]
    fn the_start_speed_from_distance_table() {
        for (d, v) in [
            (1.0, 0.623475),
            (2.0, 1.178908),
            (5.0, 2.588723),
            (10.0, 4.458236),
            (20.0, 7.342719),
        ] {
            let got = max_speed_from_distance(4.0, 3.0, d, 0.0);
            assert!((got - v).abs() < 1e-4, "d = {d}: {got} vs {v}");
        }
        // Never below the final speed; at zero distance, exactly it.
        assert_eq!(max_speed_from_distance(4.0, 3.0, 0.0, 2.0), 2.0);
        // Over 1 m the jerk ramp would ask for less than 2 m/s: the final speed holds.
        assert_eq!(max_speed_from_distance(4.0, 3.0, 1.0, 2.0), 2.0);
        // Further out a higher final speed allows a higher start: v² + 9v − 64 = 0.
        let v = max_speed_from_distance(4.0, 3.0, 10.0, 2.0);
        assert!((v - 0.5 * (-9.0 + 337.0f32.sqrt())).abs() < 1e-5, "{v}");
    }

    // The corner-speed table: lateral acceleration 1.5 (MPC_XY_TRAJ_P · MPC_ACC_HOR), R = 2.
    #[test]
    fn the_corner_speed_table() {
        for (deg, v) in [(45.0f32, 1.114738), (90.0, 1.732051), (135.0, 2.691215)] {
            let got = max_speed_in_waypoint(deg.to_radians(), 1.5, 2.0);
            assert!((got - v).abs() < 1e-5, "{deg}°: {got} vs {v}");
        }
    }

    #[test]
    fn a_square_corner_is_taken_at_the_corner_speed_and_a_last_waypoint_at_a_stop() {
        let start = Vec3::new(0.0, 0.0, -10.0);
        let target = Vec3::new(20.0, 0.0, -10.0);
        let next = Vec3::new(20.0, 20.0, -10.0);
        // A 90° turn: the vehicle may arrive at 1.73 m/s, so it may start faster than if it
        // had to stop there; far from the target, the cruise speed caps it.
        let near = Vec3::new(19.0, 0.0, -10.0);
        let turning = start_xy_speed_from_waypoints(near, target, next, 5.0, &DEFAULTS);
        let expected = max_speed_from_distance(4.0, 3.0, 1.0, 3.0f32.sqrt());
        assert!((turning - expected).abs() < 1e-5, "{turning} vs {expected}");
        let stopping = start_xy_speed_from_waypoints(near, target, target, 5.0, &DEFAULTS);
        assert!((stopping - 0.623475).abs() < 1e-4, "{stopping}");
        assert_eq!(
            start_xy_speed_from_waypoints(start, target, next, 5.0, &DEFAULTS),
            5.0
        );
        // A climb at the corner: no corner speed, the vehicle stops.
        let up = Vec3::new(20.0, 20.0, -15.0);
        let climbing = start_xy_speed_from_waypoints(near, target, up, 5.0, &DEFAULTS);
        assert!((climbing - stopping).abs() < 1e-6);
        // The next waypoint inside the acceptance radius: no corner either.
        let close = Vec3::new(21.0, 0.5, -10.0);
        let overlap = start_xy_speed_from_waypoints(near, target, close, 5.0, &DEFAULTS);
        assert!((overlap - stopping).abs() < 1e-6);
        // The exit speed of the next leg caps the corner speed.
        let slow_exit = start_xy_speed_from_waypoints(near, target, next, 0.5, &DEFAULTS);
        let expected = max_speed_from_distance(4.0, 3.0, 1.0, 0.5);
        assert!((slow_exit - expected).abs() < 1e-5);
    }

    #[test]
    fn speeds_through_several_waypoints_are_computed_backwards() {
        let wp = [
            Vec3::new(19.0, 0.0, -10.0),
            Vec3::new(20.0, 0.0, -10.0),
            Vec3::new(20.0, 1.5, -10.0),
        ];
        // The second leg is 1.5 m long and ends in a stop: its start (the corner) may be at
        // most max_speed_from_distance(1.5), below the 90° corner speed.
        let exit = max_speed_from_distance(4.0, 3.0, 1.5, 0.0);
        assert!(exit < 3.0f32.sqrt());
        let v = xy_speed_from_waypoints(&wp, &DEFAULTS);
        // 1.5 m < R = 2: the next waypoint overlaps the acceptance circle, so the corner is a
        // stop, and the leg of 1 m gives the start speed.
        assert!(
            (v - max_speed_from_distance(4.0, 3.0, 1.0, 0.0)).abs() < 1e-5,
            "{v}"
        );
        let wp = [
            Vec3::new(19.0, 0.0, -10.0),
            Vec3::new(20.0, 0.0, -10.0),
            Vec3::new(20.0, 3.0, -10.0),
        ];
        let exit = max_speed_from_distance(4.0, 3.0, 3.0, 0.0);
        let corner = 3.0f32.sqrt().min(exit);
        let v = xy_speed_from_waypoints(&wp, &DEFAULTS);
        assert!(
            (v - max_speed_from_distance(4.0, 3.0, 1.0, corner)).abs() < 1e-5,
            "{v}"
        );
        assert_eq!(xy_speed_from_waypoints(&wp[..1], &DEFAULTS), 0.0);
    }
}
